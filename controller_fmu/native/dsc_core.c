/* What both DSC laws use; see dsc_core.h. */
#include "fdsc_fp.h"

#include "dsc_core.h"

#include <math.h>
#include <string.h>

#include "fdsc_message.h"
#include "kinematics.h"

double fdsc_dsc_k2_effective(const FdscDscGains *gains) {
    return gains->k2 + gains->rho * gains->rho / (2.0 * gains->eps);
}

int fdsc_dsc_check_vector(const char *name, const double v[4], char *message, size_t message_size) {
    char repr[FDSC_REPR_SIZE];
    int i;
    for (i = 0; i < 4; i++) {
        if (!isfinite(v[i])) {
            return fdsc_message_format(message, message_size, "%s[%d] must be finite, got %s", name, i + 1,
                                       fdsc_message_repr(v[i], repr));
        }
    }
    return 0;
}

/* dynamics.model(robot, q, dq): M (full symmetric), h = C dq and the static gravity D_robot + 0 * Z. */
static int exact_model(const FdscDscController *controller, const double q[4], const double dq[4],
                       double M[4][4], double h[4], double D[4], char *message, size_t message_size) {
    double pose[3];
    double t[FDSC_MODEL_TERM_COUNT];
    double w;
    if (fdsc_forward_kinematics(controller->robot.a, controller->robot.l0, q[0], q[1], q[2], pose, message,
                                message_size)
        != 0) {
        return 1;
    }
    fdsc_model_terms(controller->P, pose[1], pose[2], dq[0], dq[1], dq[2], dq[3], t);
    M[0][0] = t[FDSC_TERM_M11];
    M[0][1] = t[FDSC_TERM_M12];
    M[0][2] = t[FDSC_TERM_M13];
    M[0][3] = t[FDSC_TERM_M14];
    M[1][0] = t[FDSC_TERM_M12];
    M[1][1] = t[FDSC_TERM_M22];
    M[1][2] = t[FDSC_TERM_M23];
    M[1][3] = t[FDSC_TERM_M24];
    M[2][0] = t[FDSC_TERM_M13];
    M[2][1] = t[FDSC_TERM_M23];
    M[2][2] = t[FDSC_TERM_M33];
    M[2][3] = t[FDSC_TERM_M34];
    M[3][0] = t[FDSC_TERM_M14];
    M[3][1] = t[FDSC_TERM_M24];
    M[3][2] = t[FDSC_TERM_M34];
    M[3][3] = t[FDSC_TERM_M44];
    h[0] = t[FDSC_TERM_H1];
    h[1] = t[FDSC_TERM_H2];
    h[2] = t[FDSC_TERM_H3];
    h[3] = t[FDSC_TERM_H4];
    w = controller->P[FDSC_PARAM_M_H]
        * controller->P[FDSC_PARAM_G]; /* m_h g of the robot without person: 0 */
    D[0] = t[FDSC_TERM_D1] + w * t[FDSC_TERM_Z1];
    D[1] = t[FDSC_TERM_D2] + w * t[FDSC_TERM_Z2];
    D[2] = t[FDSC_TERM_D3] + w * t[FDSC_TERM_Z3];
    D[3] = t[FDSC_TERM_D4] + w * t[FDSC_TERM_Z4];
    return 0;
}

int fdsc_dsc_nominal(const FdscDscController *controller, const double q[4], const double dq[4],
                     double M[4][4], double h[4], double D[4], char *message, size_t message_size) {
    int i;
    if (controller->nominal_model == FDSC_NOMINAL_EXACT) {
        return exact_model(controller, q, dq, M, h, D, message, message_size);
    }
    memcpy(M, controller->M0, sizeof controller->M0);
    memcpy(D, controller->D0, sizeof controller->D0);
    for (i = 0; i < 4; i++) {
        h[i] = 0.0;
    }
    return 0;
}

/* DSCController._surfaces */
int fdsc_dsc_surfaces(const FdscDscController *controller, FdscDscState *state, const double q_ref[4],
                      const double dq_ref[4], const double q[4], const double dq[4], FdscDscOutput *out,
                      char *message, size_t message_size) {
    const double k1 = controller->gains.k1;
    const double tau = controller->gains.tau;
    FdscDscOutput *result = out;
    int i;
    if (fdsc_dsc_check_vector("q_ref", q_ref, message, message_size) != 0
        || fdsc_dsc_check_vector("dq_ref", dq_ref, message, message_size) != 0
        || fdsc_dsc_check_vector("q", q, message, message_size) != 0
        || fdsc_dsc_check_vector("dq", dq, message, message_size) != 0) {
        return 1;
    }
    for (i = 0; i < 4; i++) {
        result->e1[i] = q[i] - q_ref[i];
    }
    for (i = 0; i < 4; i++) {
        result->xbar2[i] = dq_ref[i] - k1 * result->e1[i];
    }
    if (!state->initialized) {
        memcpy(state->x2d, result->xbar2, sizeof state->x2d);
        state->initialized = 1;
    }
    memcpy(result->x2d, state->x2d, sizeof result->x2d);
    memcpy(state->xbar2, result->xbar2, sizeof state->xbar2);
    for (i = 0; i < 4; i++) {
        result->dx2d[i] = (result->xbar2[i] - result->x2d[i]) / tau;
    }
    for (i = 0; i < 4; i++) {
        result->e2[i] = dq[i] - result->x2d[i];
    }
    return 0;
}

/* DSCController.advance */
int fdsc_dsc_filter_advance(const FdscDscController *controller, FdscDscState *state, double dt, char *message,
                            size_t message_size) {
    const double tau = controller->gains.tau;
    char r1[FDSC_REPR_SIZE];
    char r2[FDSC_REPR_SIZE];
    char r3[FDSC_REPR_SIZE];
    double x2d[4];
    int i;
    if (!isfinite(dt) || dt <= 0.0) {
        return fdsc_message_format(message, message_size, "dt must be finite and > 0 s, got %s",
                                   fdsc_message_repr(dt, r1));
    }
    if (!state->initialized) {
        return fdsc_message_format(
            message, message_size,
            "advance called before any evaluate: the filter state x2d is not initialized");
    }
    if (dt >= 2.0 * tau) { /* |1 - dt/tau| >= 1: the explicit-Euler filter would grow without bound */
        return fdsc_message_format(
            message, message_size,
            "communication step dt = %s s is too long for the DSC filter (explicit Euler "
            "with tau = %s s is stable only for dt < 2 tau = %s s)",
            fdsc_message_repr(dt, r1), fdsc_message_repr(tau, r2), fdsc_message_repr(2.0 * tau, r3));
    }
    for (i = 0; i < 4; i++) {
        x2d[i] = state->x2d[i] + dt * (state->xbar2[i] - state->x2d[i]) / tau;
    }
    memcpy(state->x2d, x2d, sizeof x2d);
    return 0;
}

int fdsc_dsc_start(const FdscDscController *controller, FdscDscState *state, const double q_ref[4],
                   const double dq_ref[4], const double q[4], const double dq[4], FdscDscOutput *out,
                   FdscDscNominal *nominal, char *message, size_t message_size) {
    if (fdsc_dsc_surfaces(controller, state, q_ref, dq_ref, q, dq, out, message, message_size) != 0
        || fdsc_dsc_nominal(controller, q, dq, nominal->M, nominal->h, nominal->D, message, message_size) != 0) {
        return 1;
    }
    nominal->limits[0] = controller->F_max;
    nominal->limits[1] = controller->F_max;
    nominal->limits[2] = controller->F_max;
    nominal->limits[3] = controller->tau_max;
    return 0;
}
