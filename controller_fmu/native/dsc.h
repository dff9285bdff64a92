/* Dynamic surface control (DSC) law with the optional fuzzy feed-forward: the C core of
 * controller_fmu/dsc.py (and of the FuzzyDSCController slave's initialize/refresh/step logic), bit-identical
 * to it on glibc without FP contraction (MODEL.md section 5). The controller's control_law selects, as
 * controller_fmu.observer_dsc.make_controller does, between this paper law (0) and the observer DSC (1) of
 * observer_dsc.{c,h} (controller_fmu/observer_dsc.py, docs/model.md section 9): fdsc_dsc_evaluate,
 * fdsc_dsc_advance and fdsc_dsc_step call the law the controller was built with.
 *
 *     e1 = q - q_d,  xbar2 = dq_d - k1 e1,  tau dx2d + x2d = xbar2 with x2d(0) = xbar2(0),  e2 = dq - x2d
 *     u = h_hat + D_hat + M_hat [dx2d - (k2 + rho^2/(2 eps)) e2] + F_fuzzy(e1),  then saturated
 *
 * The nominal model knows the robot only, never the person: nominal_model 0 = the reduced model (constant
 * M0, h = 0, D0 of plant_fmu/reduced_model.py), 1 = the exact robot model (the generated model terms of
 * plant_fmu/native/dynamics_generated.h at the measured q, dq, as plant_fmu.dynamics.model does for
 * PlatformParameters.without_person()). q = (l1, l2, l3, gamma) [m, m, m, rad], dq [m/s, rad/s], commands
 * u = (F1, F2, F3, tau_gamma) [N, N, N, N.m].
 *
 * Errors: functions returning int give 0 on success and 1 on failure, with the text of the Python
 * exception (str(exception), char for char) in message[message_size] (NULL/0: no text); 512 bytes hold
 * every message of this module.
 *
 * Typical use by an adapter (FuzzyDSCController):
 *   initialization:  fdsc_dsc_parameters_defaults(&p); set its fields from the parameter values;
 *                    fdsc_dsc_init(&controller, &p, ...)      (initialize_model: all checks, in its order)
 *                    fdsc_dsc_reset(&state)
 *   outputs:         fdsc_dsc_evaluate_inputs(&controller, &state, inputs16, &out, ...)   (refresh_outputs)
 *                    fdsc_dsc_output_values_all(&out, outputs20)   (the 16 outputs, then d_hat1..d_hat4)
 *   fmi2DoStep(dt):  re-evaluate when inputs changed, then fdsc_dsc_step(&controller, &state, dt, ...)
 *                    (fails, state kept, for a bad dt or a filter state that would not be finite)
 *   FMU state:       FdscDscState is plain data (memcpy); the controller is immutable after init
 */
#ifndef FDSC_DSC_H
#define FDSC_DSC_H

#include <stddef.h>

#include "dsc_core.h"

/* Outputs of the FMU in value-reference order: the 16 of fdsc_dsc_output_values, then d_hat1..d_hat4. */
#define FDSC_DSC_OUTPUT_COUNT 20

/* The DSCGains defaults (k1 4, tau 0.09, k2 50, rho 7, eps 0.5). */
void fdsc_dsc_gains_defaults(FdscDscGains *gains);

/* DSCGains.__post_init__: all finite ("tau must be a finite number, got nan"), k1, tau, eps > 0
 * ("k1 must be > 0 1/s, got 0.0"), k2, rho >= 0 ("rho must be >= 0 (robust bound), got -1.0"). */
int fdsc_dsc_gains_validate(const FdscDscGains *gains, char *message, size_t message_size);

/* Every parameter of the FuzzyDSCController FMU, grouped as its variable table lists them. */
typedef struct FdscDscParameters {
    int use_fuzzy;                                /* nonzero: Fuzzy-DSC, 0: pure DSC */
    FdscDscGains gains;                           /* k1, tau, k2, rho, eps */
    double delta_l;                               /* membership breakpoint of F1..F3 [m] */
    double delta_gamma;                           /* membership breakpoint of F4 [rad] */
    double coefficients[FDSC_FUZZY_COEFFICIENTS]; /* ff1_N_offset .. ff4_P_slope (fuzzy.h order) */
    int nominal_model;                            /* FDSC_NOMINAL_REDUCED or FDSC_NOMINAL_EXACT */
    FdscRobot robot;                              /* the nominal robot: a .. g (robot.h) */
    double F_max;                                 /* saturation of each piston command [N] */
    double tau_max;                               /* saturation of the yaw command [N.m] */
    int control_law;                              /* FDSC_LAW_PAPER or FDSC_LAW_OBSERVER */
    double observer_bandwidth_l;                  /* observer bandwidth L of the legs [1/s] */
    double observer_bandwidth_gamma;              /* observer bandwidth L of yaw [1/s] */
} FdscDscParameters;

/* The FMU's start values (every default of the variable table). */
void fdsc_dsc_parameters_defaults(FdscDscParameters *parameters);

/* The slave's initialize_model: PlatformParameters of the robot fields (fdsc_robot_validate), DSCGains,
 * channels_from_values(coefficients, delta_l, delta_gamma), ObserverGains (whatever the law:
 * "observer_bandwidth_l must be > 0 1/s, got 0.0"), then make_controller's checks ("control_law must be 0
 * (paper DSC / Fuzzy-DSC) or 1 (observer DSC), got 2", for control_law 1 with use_fuzzy "control_law = 1
 * (observer DSC) needs use_fuzzy = false, got use_fuzzy = True: ...") and DSCController's own
 * ("nominal_model must be 0 (reduced) or 1 (exact), got 2", "F_max must be > 0 N, got 0.0",
 * "tau_max must be > 0 N.m, got inf"). controller is written only on success. */
int fdsc_dsc_init(FdscDscController *controller, const FdscDscParameters *parameters, char *message,
                  size_t message_size);

/* DSCController.reset (and ObserverDSCController.reset): forget filter and observer (all zero). */
void fdsc_dsc_reset(FdscDscState *state);

/* controller.evaluate(q_ref, dq_ref, q, dq) for the controller's law: fdsc_dsc_paper_evaluate or
 * fdsc_observer_dsc_evaluate (observer_dsc.h). */
int fdsc_dsc_evaluate(const FdscDscController *controller, FdscDscState *state, const double q_ref[4],
                      const double dq_ref[4], const double q[4], const double dq[4], FdscDscOutput *out,
                      char *message, size_t message_size);

/* DSCController.evaluate(q_ref, dq_ref, q, dq). Checks the inputs ("q_ref[2] must be finite, got nan";
 * dq_ref, q, dq), then, as Python does, starts the filter (first call after reset) and stores xbar2 before
 * the nominal model is evaluated: that bookkeeping stays when the exact model then fails for legs that
 * describe no pose ("legs l2=0.9 m, l3=0.1 m describe no roll angle for a=0.5 m"). out is written only on
 * success (s and d_hat zeros). */
int fdsc_dsc_paper_evaluate(const FdscDscController *controller, FdscDscState *state, const double q_ref[4],
                            const double dq_ref[4], const double q[4], const double dq[4], FdscDscOutput *out,
                            char *message, size_t message_size);

/* reference_to_joint_space(robot, pose_ref, dpose_ref): q_ref = (IK legs, gamma), dq_ref = (IK rates,
 * dgamma) from (pz, alpha, beta, gamma) [m, rad] and its rates; fails with "pose_ref[1] must be finite,
 * got inf" (dpose_ref). */
int fdsc_dsc_reference_to_joint_space(const FdscRobot *robot, const double pose_ref[4],
                                      const double dpose_ref[4], double q_ref[4], double dq_ref[4],
                                      char *message, size_t message_size);

/* The slave's refresh_outputs: inputs in value-reference order (pz_ref, alpha_ref, beta_ref, gamma_ref,
 * dpz_ref, dalpha_ref, dbeta_ref, dgamma_ref, l1, l2, l3, gamma, dl1, dl2, dl3, dgamma):
 * reference_to_joint_space(inputs[0..3], inputs[4..7]), then evaluate with q = inputs[8..11] and
 * dq = inputs[12..15]. */
int fdsc_dsc_evaluate_inputs(const FdscDscController *controller, FdscDscState *state,
                             const double inputs[16], FdscDscOutput *out, char *message, size_t message_size);

/* The 16 outputs in value-reference order: F1, F2, F3, tau_gamma, the four *_unsaturated, e_l1, e_l2, e_l3,
 * e_gamma, F_ff1..F_ff4 (u, u_unsaturated, e1, F_ff). */
void fdsc_dsc_output_values(const FdscDscOutput *out, double values[16]);

/* The FMU's FDSC_DSC_OUTPUT_COUNT outputs (the slave's publish): the 16 above, then d_hat1..d_hat4. */
void fdsc_dsc_output_values_all(const FdscDscOutput *out, double values[FDSC_DSC_OUTPUT_COUNT]);

/* controller.advance(dt) for the controller's law: fdsc_dsc_filter_advance (dsc_core.h) or
 * fdsc_observer_dsc_advance. */
int fdsc_dsc_advance(const FdscDscController *controller, FdscDscState *state, double dt, char *message,
                     size_t message_size);

/* The slave's step_model after its re-evaluation: advance(dt), and refuse (restoring the state) a filter
 * or observer state that is not finite: "the controller state x2d would be [inf, 0.0, 0.0, 0.0]; the step
 * is refused" (then, for the observer DSC, the same for z). As in Python, where the restore is
 * core.set_state(before): a saved state that holds a value that is not finite (z_base or z_rate made
 * infinite by an evaluation at extreme inputs) is refused by that restore, so the step fails with its
 * message ("state['z_base'][1] must be finite, got inf") and the state stays advanced. */
int fdsc_dsc_step(const FdscDscController *controller, FdscDscState *state, double dt, char *message,
                  size_t message_size);

#endif
