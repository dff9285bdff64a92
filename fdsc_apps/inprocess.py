"""The closed loop stepped in-process on the same cores, without FMI: the speed limit and the 1e-9 check.

It follows the master's Gauss-Seidel semantics exactly: at every communication point the reference, then
the controller (direct feedthrough) are evaluated on the plant's current outputs; then all advance.
"""

from __future__ import annotations

import math
import time
from dataclasses import fields

import numpy as np

from controller_fmu.dsc import DSCGains, reference_to_joint_space
from controller_fmu.fuzzy import default_channels
from controller_fmu.observer_dsc import LAW_PAPER, ObserverGains, make_controller
from controller_fmu.reference import ReferenceSettings, reference_pose
from cosim.results import SimulationResult
from plant_fmu.parameters import PlatformParameters
from plant_fmu.platform import IntegratorSettings, PlatformSimulator

MEASURED = (
    "plant.l1",
    "plant.l2",
    "plant.l3",
    "plant.gamma",
    "plant.dl1",
    "plant.dl2",
    "plant.dl3",
    "plant.dgamma",
)
"""The plant's measured state: leg lengths, yaw and their rates."""
COLUMNS = (
    "reference.pz_ref",
    "reference.alpha_ref",
    "reference.beta_ref",
    "reference.gamma_ref",
    "controller.F1",
    "controller.F2",
    "controller.F3",
    "controller.tau_gamma",
    "controller.e_l1",
    "controller.e_l2",
    "controller.e_l3",
    "controller.e_gamma",
    *MEASURED,
    "plant.pz",
    "plant.alpha",
    "plant.beta",
)


def run_in_process(
    use_fuzzy: bool = True,
    stop_time: float = 10.0,
    step: float = 1e-3,
    plant: PlatformParameters | None = None,
    gains: DSCGains | None = None,
    reference: ReferenceSettings | None = None,
    integrator: IntegratorSettings | None = None,
    control_law: int = LAW_PAPER,
    observer: ObserverGains | None = None,
) -> SimulationResult:
    """Simulate reference -> controller -> plant at a fixed communication step [s] with no FMI layer;
    ``control_law`` 1 with ``use_fuzzy`` false is observer DSC (``observer``: its bandwidths)."""
    plant = plant or PlatformParameters()
    reference = reference or ReferenceSettings()
    robot = PlatformParameters(**{f.name: getattr(plant, f.name) for f in fields(PlatformParameters)})
    controller = make_controller(
        robot.without_person(),
        gains or DSCGains(),
        default_channels(),
        use_fuzzy=use_fuzzy,
        F_max=plant.F_max,
        tau_max=plant.tau_max,
        control_law=control_law,
        observer=observer,
    )
    simulator = PlatformSimulator(plant, integrator or IntegratorSettings())
    n_steps = int(round(stop_time / step))
    rows = np.empty((n_steps + 1, len(COLUMNS) + 1))
    t = 0.0
    started = time.perf_counter()
    pose = reference_pose(reference, t)
    for k in range(n_steps + 1):
        y = simulator.y
        q_ref, dq_ref = reference_to_joint_space(controller.params, pose[:4], pose[4:])
        out = controller.evaluate(q_ref, dq_ref, y[:4], y[4:])
        pz, alpha, beta = simulator.pose()
        rows[k, 0] = t
        rows[k, 1:] = (*pose[:4], *out.u, *out.e1, *y, pz, alpha, beta)
        if k == n_steps:
            break
        simulator.set_inputs(out.u)
        simulator.step(step)
        controller.advance(step)
        pose = reference_pose(reference, t + step)
        t = (k + 1) * step
    wall = time.perf_counter() - started
    stats = {
        "wall_time_s": wall,
        "real_time_factor": stop_time / wall if wall > 0 else math.inf,
        "model_evaluations": simulator.model_evaluations,
        "integrator_steps": simulator.stats.steps,
        "rejected_steps": simulator.stats.rejected,
    }
    return SimulationResult(
        ["time", *COLUMNS],
        rows,
        {
            "system": "in-process",
            "coupling": "gauss-seidel",
            "step_s": step,
            "use_fuzzy": use_fuzzy,
            "control_law": control_law,
        },
        stats,
    )
