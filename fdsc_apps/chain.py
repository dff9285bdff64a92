"""The driving-simulator chain vehicle -> cueing -> controller -> plant stepped in-process on the cores.

Same Gauss-Seidel semantics as the co-simulation master (each component reads the others' outputs at the
communication point, then all advance); no FMI layer, so it is quick for tuning and for tests. The result
is a table {"time": [...], "instance.variable": [...]} that :func:`cueing_fmu.metrics.cueing_metrics` and
:func:`cueing_fmu.assessment.assess` read, like a recorded co-simulation result.
"""

from __future__ import annotations

from controller_fmu.dsc import DSCController, DSCGains, reference_to_joint_space
from controller_fmu.fuzzy import default_channels
from cueing_fmu.washout import FLAG_NAMES, OUTPUT_NAMES, CueingCore, CueingSettings
from fmu_support.preview import PREVIEW_POINTS, PREVIEW_SIGNALS, preview_name
from plant_fmu.parameters import PlatformParameters
from plant_fmu.platform import IntegratorSettings, PlatformSimulator
from vehicle_fmu.core import SAMPLE_NAMES, VehicleManoeuvreCore
from vehicle_fmu.parameters import DriverSettings, ManoeuvreSettings, VehicleParameters
from vehicle_fmu.table import SignalTable

PREVIEW_NAMES = tuple(preview_name(name, k) for name in PREVIEW_SIGNALS for k in range(PREVIEW_POINTS))


def run_chain(
    manoeuvre: ManoeuvreSettings,
    cueing: CueingSettings,
    stop_time: float,
    step: float = 1e-3,
    vehicle: VehicleParameters | None = None,
    plant: PlatformParameters | None = None,
    table: SignalTable | None = None,
) -> dict[str, list[float]]:
    """Simulate the four components for stop_time [s]; columns named like the master's (``plant.l1``...)."""
    vehicle_core = VehicleManoeuvreCore(
        vehicle or VehicleParameters(), DriverSettings(), manoeuvre, table=table
    )
    cue = CueingCore(cueing)
    plant = plant or PlatformParameters()
    controller = DSCController(
        plant.without_person(),
        DSCGains(),
        default_channels(),
        use_fuzzy=True,
        F_max=plant.F_max,
        tau_max=plant.tau_max,
    )
    simulator = PlatformSimulator(plant, IntegratorSettings())
    columns: dict[str, list[float]] = {"time": []}
    names = (
        [f"vehicle.{n}" for n in SAMPLE_NAMES]
        + [f"cueing.{n}" for n in OUTPUT_NAMES]
        + [f"cueing.{n}" for n in FLAG_NAMES]
        + [
            f"plant.{n}"
            for n in ("l1", "l2", "l3", "gamma", "dl1", "dl2", "dl3", "dgamma", "pz", "alpha", "beta")
        ]
        + ["plant.end_stop_hits"]
        + [f"controller.{n}" for n in ("F1", "F2", "F3", "tau_gamma")]
    )
    for name in names:
        columns[name] = []
    n_steps = int(round(stop_time / step))
    for k in range(n_steps + 1):
        t = k * step
        signals = vehicle_core.signals()
        preview = vehicle_core.preview()
        references = cue.outputs()
        y = simulator.y
        q_ref, dq_ref = reference_to_joint_space(controller.params, references[:4], references[4:8])
        out = controller.evaluate(q_ref, dq_ref, y[:4], y[4:])
        pose = simulator.pose()
        columns["time"].append(t)
        row = [
            *signals,
            *references,
            *[float(f) for f in cue.flags()],
            *y,
            *pose,
            float(simulator.end_stop_hits),
            *out.u,
        ]
        for name, value in zip(names, row):
            columns[name].append(value)
        if k == n_steps:
            break
        simulator.set_inputs(out.u)
        simulator.step(step)
        controller.advance(step)
        cue.step(signals[:6], preview, step)
        vehicle_core.advance((k + 1) * step)
    return columns
