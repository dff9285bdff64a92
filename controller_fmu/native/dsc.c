#include "fdsc_fp.h"

#include "dsc.h"

#include <math.h>
#include <string.h>

#include "fdsc_message.h"
#include "controller_defaults.h"
#include "kinematics.h"
#include "observer_dsc.h"

/* ------------------------------------------------------------------------------------------ gains */

static const char *const GAIN_NAMES[5] = {"k1", "tau", "k2", "rho", "eps"};
static const char *const GAIN_UNITS[5] = {"1/s", "s", "1/s", "(robust bound)", "(Young's constant)"};

static double gain(const FdscDscGains *gains, int i) {
    switch (i) {
    case 0:
        return gains->k1;
    case 1:
        return gains->tau;
    case 2:
        return gains->k2;
    case 3:
        return gains->rho;
    default:
        return gains->eps;
    }
}

void fdsc_dsc_gains_defaults(FdscDscGains *gains) {
    static const FdscDscGains DEFAULTS = FDSC_DSC_GAINS_DEFAULTS;
    *gains = DEFAULTS;
}

int fdsc_dsc_gains_validate(const FdscDscGains *gains, char *message, size_t message_size) {
    static const int positive[3] = {0, 1, 4};  /* k1, tau, eps */
    static const int non_negative[2] = {2, 3}; /* k2, rho */
    char repr[FDSC_REPR_SIZE];
    int i;
    for (i = 0; i < 5; i++) {
        if (!isfinite(gain(gains, i))) {
            return fdsc_message_format(message, message_size, "%s must be a finite number, got %s",
                                       GAIN_NAMES[i], fdsc_message_repr(gain(gains, i), repr));
        }
    }
    for (i = 0; i < 3; i++) {
        const int k = positive[i];
        if (gain(gains, k) <= 0.0) {
            return fdsc_message_format(message, message_size, "%s must be > 0 %s, got %s", GAIN_NAMES[k],
                                       GAIN_UNITS[k], fdsc_message_repr(gain(gains, k), repr));
        }
    }
    for (i = 0; i < 2; i++) {
        const int k = non_negative[i];
        if (gain(gains, k) < 0.0) {
            return fdsc_message_format(message, message_size, "%s must be >= 0 %s, got %s", GAIN_NAMES[k],
                                       GAIN_UNITS[k], fdsc_message_repr(gain(gains, k), repr));
        }
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------ set-up */

void fdsc_dsc_parameters_defaults(FdscDscParameters *parameters) {
    parameters->use_fuzzy = 1;
    fdsc_dsc_gains_defaults(&parameters->gains);
    parameters->delta_l = FDSC_FUZZY_DELTA_L_DEFAULT;
    parameters->delta_gamma = FDSC_FUZZY_DELTA_GAMMA_DEFAULT;
    fdsc_fuzzy_default_coefficients(parameters->coefficients);
    parameters->nominal_model = FDSC_NOMINAL_REDUCED;
    fdsc_robot_defaults(&parameters->robot);
    parameters->F_max = 2000.0;
    parameters->tau_max = 300.0;
    parameters->control_law = FDSC_LAW_PAPER;
    parameters->observer_bandwidth_l = FDSC_OBSERVER_BANDWIDTH_DEFAULT;
    parameters->observer_bandwidth_gamma = FDSC_OBSERVER_BANDWIDTH_DEFAULT;
}

/* reduced_mass_matrix and reduced_gravity of plant_fmu/reduced_model.py. */
static void reduced_model(const FdscRobot *p, double M0[4][4], double D0[4]) {
    const double a2 = p->a * p->a;
    const double base = p->m_2 + p->m_dc + p->m_p / 9.0;
    const double m11 = base + p->I_py / (9.0 * a2);
    const double m22 = base + p->I_px / (12.0 * a2) + p->I_py / (36.0 * a2);
    const double m12 = p->m_p / 9.0 - p->I_py / (18.0 * a2);
    const double m23 = p->m_p / 9.0 - p->I_px / (12.0 * a2) + p->I_py / (36.0 * a2);
    const double m44 = p->I_gamma0 + p->I_pz;
    const double d = (p->m_2 + p->m_p / 3.0) * p->g;
    const double M[4][4] = {
        {m11, m12, m12, 0.0}, {m12, m22, m23, 0.0}, {m12, m23, m22, 0.0}, {0.0, 0.0, 0.0, m44}};
    memcpy(M0, M, sizeof M);
    D0[0] = d;
    D0[1] = d;
    D0[2] = d;
    D0[3] = 0.0;
}

/* pack_parameters(params.without_person()): PARAMETER_ORDER with the person's entries 0.0. */
static void pack_robot(const FdscRobot *p, double P[FDSC_MODEL_PARAMETER_COUNT]) {
    int i;
    for (i = 0; i < FDSC_MODEL_PARAMETER_COUNT; i++) {
        P[i] = 0.0;
    }
    fdsc_robot_pack(p, P);
}

int fdsc_dsc_init(FdscDscController *controller, const FdscDscParameters *parameters, char *message,
                  size_t message_size) {
    FdscDscController built;
    char repr[FDSC_REPR_SIZE];
    memset(&built, 0, sizeof built);
    if (fdsc_robot_validate(&parameters->robot, message, message_size) != 0) {
        return 1;
    }
    if (fdsc_dsc_gains_validate(&parameters->gains, message, message_size) != 0) {
        return 1;
    }
    if (fdsc_fuzzy_channels_from_values(parameters->coefficients, parameters->delta_l,
                                        parameters->delta_gamma, built.channels, message, message_size)
        != 0) {
        return 1;
    }
    /* ObserverGains(observer_bandwidth_l, observer_bandwidth_gamma), then make_controller */
    if (fdsc_observer_gains_validate(parameters->observer_bandwidth_l, parameters->observer_bandwidth_gamma,
                                     message, message_size)
        != 0) {
        return 1;
    }
    if (parameters->control_law != FDSC_LAW_PAPER && parameters->control_law != FDSC_LAW_OBSERVER) {
        return fdsc_message_format(message, message_size,
                                   "control_law must be 0 (paper DSC / Fuzzy-DSC) or 1 (observer DSC), "
                                   "got %d",
                                   parameters->control_law);
    }
    if (parameters->control_law == FDSC_LAW_OBSERVER && parameters->use_fuzzy) {
        return fdsc_message_format(message, message_size,
                                   "control_law = %d (observer DSC) needs use_fuzzy = false, got use_fuzzy = "
                                   "True: the fuzzy feed-forward and the observer would both carry the load",
                                   FDSC_LAW_OBSERVER);
    }
    if (parameters->nominal_model != FDSC_NOMINAL_REDUCED
        && parameters->nominal_model != FDSC_NOMINAL_EXACT) {
        return fdsc_message_format(message, message_size,
                                   "nominal_model must be 0 (reduced) or 1 (exact), got %d",
                                   parameters->nominal_model);
    }
    if (!isfinite(parameters->F_max) || parameters->F_max <= 0.0) {
        return fdsc_message_format(message, message_size, "F_max must be > 0 N, got %s",
                                   fdsc_message_repr(parameters->F_max, repr));
    }
    if (!isfinite(parameters->tau_max) || parameters->tau_max <= 0.0) {
        return fdsc_message_format(message, message_size, "tau_max must be > 0 N.m, got %s",
                                   fdsc_message_repr(parameters->tau_max, repr));
    }
    built.robot = parameters->robot;
    built.gains = parameters->gains;
    built.use_fuzzy = parameters->use_fuzzy != 0;
    built.nominal_model = parameters->nominal_model;
    built.F_max = parameters->F_max;
    built.tau_max = parameters->tau_max;
    built.control_law = parameters->control_law;
    built.bandwidth[0] = parameters->observer_bandwidth_l; /* ObserverGains.bandwidths() */
    built.bandwidth[1] = parameters->observer_bandwidth_l;
    built.bandwidth[2] = parameters->observer_bandwidth_l;
    built.bandwidth[3] = parameters->observer_bandwidth_gamma;
    reduced_model(&built.robot, built.M0, built.D0);
    pack_robot(&built.robot, built.P);
    *controller = built;
    return 0;
}

void fdsc_dsc_reset(FdscDscState *state) {
    memset(state, 0, sizeof *state);
    state->initialized = 0;
}

/* ------------------------------------------------------------------------------------------ the law */

int fdsc_dsc_evaluate(const FdscDscController *controller, FdscDscState *state, const double q_ref[4],
                      const double dq_ref[4], const double q[4], const double dq[4], FdscDscOutput *out,
                      char *message, size_t message_size) {
    if (controller->control_law == FDSC_LAW_OBSERVER) {
        return fdsc_observer_dsc_evaluate(controller, state, q_ref, dq_ref, q, dq, out, message,
                                          message_size);
    }
    return fdsc_dsc_paper_evaluate(controller, state, q_ref, dq_ref, q, dq, out, message, message_size);
}

int fdsc_dsc_paper_evaluate(const FdscDscController *controller, FdscDscState *state, const double q_ref[4],
                            const double dq_ref[4], const double q[4], const double dq[4], FdscDscOutput *out,
                            char *message, size_t message_size) {
    const double k2_eff = fdsc_dsc_k2_effective(&controller->gains);
    FdscDscOutput result;
    FdscDscNominal nominal;
    double bracket[4];
    double m_term[4];
    int i;
    if (fdsc_dsc_start(controller, state, q_ref, dq_ref, q, dq, &result, &nominal, message, message_size) != 0) {
        return 1;
    }
    for (i = 0; i < 4; i++) {
        bracket[i] = result.dx2d[i] - k2_eff * result.e2[i];
    }
    for (i = 0; i < 4; i++) { /* _mat_vec: left to right from 0.0 */
        const double *row = nominal.M[i];
        m_term[i] = 0.0 + row[0] * bracket[0] + row[1] * bracket[1] + row[2] * bracket[2] + row[3] * bracket[3];
    }
    for (i = 0; i < 4; i++) {
        if (controller->use_fuzzy) {
            if (fdsc_fuzzy_output(&controller->channels[i], result.e1[i], &result.F_ff[i], message,
                                  message_size)
                != 0) {
                return 1;
            }
        } else {
            result.F_ff[i] = 0.0;
        }
    }
    for (i = 0; i < 4; i++) {
        const double u_raw = nominal.h[i] + nominal.D[i] + m_term[i] + result.F_ff[i];
        const double limit = nominal.limits[i];
        const double upper = u_raw < limit ? u_raw : limit; /* min(limit, u_raw): NaN gives limit */
        const double lower = -limit;
        result.u_unsaturated[i] = u_raw;
        result.u[i] = upper > lower ? upper : lower; /* max(-limit, ...) */
        result.saturated[i] = result.u[i] != u_raw;
        result.s[i] = 0.0;
        result.d_hat[i] = 0.0;
    }
    *out = result;
    return 0;
}

int fdsc_dsc_reference_to_joint_space(const FdscRobot *robot, const double pose_ref[4],
                                      const double dpose_ref[4], double q_ref[4], double dq_ref[4],
                                      char *message, size_t message_size) {
    double legs[3];
    double rates[3];
    if (fdsc_dsc_check_vector("pose_ref", pose_ref, message, message_size) != 0
        || fdsc_dsc_check_vector("dpose_ref", dpose_ref, message, message_size) != 0) {
        return 1;
    }
    fdsc_inverse_kinematics(robot->a, robot->l0, pose_ref[0], pose_ref[1], pose_ref[2], legs);
    fdsc_inverse_rates(robot->a, pose_ref[1], pose_ref[2], dpose_ref[0], dpose_ref[1], dpose_ref[2], rates);
    memcpy(q_ref, legs, sizeof legs); /* the legs, then the turntable's gamma */
    q_ref[3] = pose_ref[3];
    memcpy(dq_ref, rates, sizeof rates);
    dq_ref[3] = dpose_ref[3];
    return 0;
}

int fdsc_dsc_evaluate_inputs(const FdscDscController *controller, FdscDscState *state,
                             const double inputs[16], FdscDscOutput *out, char *message,
                             size_t message_size) {
    double q_ref[4];
    double dq_ref[4];
    if (fdsc_dsc_reference_to_joint_space(&controller->robot, inputs, inputs + 4, q_ref, dq_ref, message,
                                          message_size)
        != 0) {
        return 1;
    }
    return fdsc_dsc_evaluate(controller, state, q_ref, dq_ref, inputs + 8, inputs + 12, out, message,
                             message_size);
}

void fdsc_dsc_output_values(const FdscDscOutput *out, double values[16]) {
    memcpy(values, out->u, 4 * sizeof(double));
    memcpy(values + 4, out->u_unsaturated, 4 * sizeof(double));
    memcpy(values + 8, out->e1, 4 * sizeof(double));
    memcpy(values + 12, out->F_ff, 4 * sizeof(double));
}

void fdsc_dsc_output_values_all(const FdscDscOutput *out, double values[FDSC_DSC_OUTPUT_COUNT]) {
    fdsc_dsc_output_values(out, values);
    memcpy(values + 16, out->d_hat, 4 * sizeof(double));
}

/* ------------------------------------------------------------------------------------------ the filter */

int fdsc_dsc_advance(const FdscDscController *controller, FdscDscState *state, double dt, char *message,
                     size_t message_size) {
    if (controller->control_law == FDSC_LAW_OBSERVER) {
        return fdsc_observer_dsc_advance(controller, state, dt, message, message_size);
    }
    return fdsc_dsc_filter_advance(controller, state, dt, message, message_size);
}

/* the list of a state entry that is not finite (all finite: 0) */
static int refuse_non_finite(const char *key, const double v[4], char *message, size_t message_size) {
    char r[4][FDSC_REPR_SIZE];
    int i;
    if (isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]) && isfinite(v[3])) {
        return 0;
    }
    for (i = 0; i < 4; i++) {
        fdsc_message_repr(v[i], r[i]);
    }
    return fdsc_message_format(message, message_size,
                               "the controller state %s would be [%s, %s, %s, %s]; the step is refused", key,
                               r[0], r[1], r[2], r[3]);
}

int fdsc_dsc_step(const FdscDscController *controller, FdscDscState *state, double dt, char *message,
                  size_t message_size) {
    const FdscDscState before = *state;
    if (fdsc_dsc_advance(controller, state, dt, message, message_size) != 0) {
        return 1;
    }
    /* the slave checks get_state()["x2d"], then ["z"] (observer DSC only; a successful advance leaves the
     * filter and, for the observer DSC, the observer initialized) */
    if (refuse_non_finite("x2d", state->x2d, message, message_size) != 0
        || (controller->control_law == FDSC_LAW_OBSERVER
            && refuse_non_finite("z", state->z, message, message_size) != 0)) {
        *state = before; /* the refused step leaves the state as it was (the slave's do_step restores it) */
        return 1;
    }
    return 0;
}
