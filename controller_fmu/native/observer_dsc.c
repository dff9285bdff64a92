/* Observer DSC in C; see observer_dsc.h. Each function names the Python code of
 * controller_fmu/observer_dsc.py it mirrors, operation by operation (the clip as its ternaries, the
 * matrix-vector products as its row sums without a leading 0.0). */
#include "fdsc_fp.h"

#include "observer_dsc.h"

#include <math.h>
#include <string.h>

#include "fdsc_message.h"

static const char *const BANDWIDTH_NAMES[2] = {"observer_bandwidth_l", "observer_bandwidth_gamma"};

/* observer_dsc._clip: NaN passes unchanged */
static double clip(double value, double limit) {
    return value > limit ? limit : (value < -limit ? -limit : value);
}

/* observer_dsc._mat_vec: each row summed left to right, from the first product */
static void mat_vec(const double m[4][4], const double v[4], double out[4]) {
    int i;
    for (i = 0; i < 4; i++) {
        out[i] = m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2] + m[i][3] * v[3];
    }
}

/* ObserverGains.__post_init__ */
int fdsc_observer_gains_validate(double observer_bandwidth_l, double observer_bandwidth_gamma, char *message,
                                 size_t message_size) {
    const double values[2] = {observer_bandwidth_l, observer_bandwidth_gamma};
    char repr[FDSC_REPR_SIZE];
    int i;
    for (i = 0; i < 2; i++) {
        if (!isfinite(values[i])) {
            return fdsc_message_format(message, message_size, "%s must be a finite number, got %s",
                                       BANDWIDTH_NAMES[i], fdsc_message_repr(values[i], repr));
        }
        if (values[i] <= 0.0) {
            return fdsc_message_format(message, message_size, "%s must be > 0 1/s, got %s",
                                       BANDWIDTH_NAMES[i], fdsc_message_repr(values[i], repr));
        }
    }
    return 0;
}

/* ObserverDSCController.evaluate */
int fdsc_observer_dsc_evaluate(const FdscDscController *controller, FdscDscState *state,
                               const double q_ref[4], const double dq_ref[4], const double q[4],
                               const double dq[4], FdscDscOutput *out, char *message, size_t message_size) {
    const double k2_eff = fdsc_dsc_k2_effective(&controller->gains);
    const double *bandwidth = controller->bandwidth;
    FdscDscOutput result;
    FdscDscNominal nominal;
    double momentum[4];
    double p[4];
    double z_base[4];
    double bracket[4];
    double m_term[4];
    int i;
    if (fdsc_dsc_start(controller, state, q_ref, dq_ref, q, dq, &result, &nominal, message, message_size) != 0) {
        return 1;
    }
    for (i = 0; i < 4; i++) {
        result.s[i] = dq[i] - result.xbar2[i];
    }
    mat_vec((const double(*)[4])nominal.M, dq, momentum);
    for (i = 0; i < 4; i++) {
        p[i] = bandwidth[i] * momentum[i];
    }
    if (!state->observer) { /* d_hat(0) = 0 */
        memcpy(state->z, p, sizeof state->z);
        state->observer = 1;
    }
    memcpy(z_base, state->z, sizeof z_base);
    for (i = 0; i < 4; i++) {
        const double raw = state->z[i] - p[i];
        result.d_hat[i] = clip(raw, nominal.limits[i]);
        if (result.d_hat[i] != raw) { /* back-calculation: the state follows the clipped estimate */
            z_base[i] = result.d_hat[i] + p[i];
        }
    }
    for (i = 0; i < 4; i++) {
        bracket[i] = result.dx2d[i] - k2_eff * result.s[i];
    }
    mat_vec((const double(*)[4])nominal.M, bracket, m_term);
    for (i = 0; i < 4; i++) {
        result.u_unsaturated[i] = nominal.h[i] + nominal.D[i] + m_term[i] + result.d_hat[i];
        result.u[i] = clip(result.u_unsaturated[i], nominal.limits[i]);
        result.saturated[i] = result.u[i] != result.u_unsaturated[i];
        result.F_ff[i] = 0.0;
    }
    /* observer input: the command the actuators receive (after saturation), so nothing winds up */
    memcpy(state->z_base, z_base, sizeof state->z_base);
    for (i = 0; i < 4; i++) {
        state->z_rate[i] = bandwidth[i] * (result.u[i] - nominal.h[i] - nominal.D[i] - result.d_hat[i]);
    }
    *out = result;
    return 0;
}

/* ObserverDSCController.advance */
int fdsc_observer_dsc_advance(const FdscDscController *controller, FdscDscState *state, double dt,
                              char *message, size_t message_size) {
    const double values[2] = {controller->bandwidth[0], controller->bandwidth[3]};
    char r1[FDSC_REPR_SIZE];
    char r2[FDSC_REPR_SIZE];
    char r3[FDSC_REPR_SIZE];
    int i;
    if (isfinite(dt) && dt > 0.0) {
        for (i = 0; i < 2; i++) {
            if (dt * values[i] >= 2.0) {
                return fdsc_message_format(
                    message, message_size,
                    "communication step dt = %s s is too long for the disturbance observer (explicit Euler "
                    "with %s = %s 1/s is stable only for dt < 2/%s = %s s)",
                    fdsc_message_repr(dt, r1), BANDWIDTH_NAMES[i], fdsc_message_repr(values[i], r2),
                    BANDWIDTH_NAMES[i], fdsc_message_repr(2.0 / values[i], r3));
            }
        }
    }
    if (state->initialized && !state->observer) {
        return fdsc_message_format(
            message, message_size,
            "advance called before any evaluate: the observer state z is not initialized");
    }
    if (fdsc_dsc_filter_advance(controller, state, dt, message, message_size) != 0) {
        return 1;
    }
    for (i = 0; i < 4; i++) {
        state->z[i] = state->z_base[i] + dt * state->z_rate[i];
    }
    return 0;
}
