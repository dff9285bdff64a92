/* The platform simulator in C; see platform.h. Each function names the Python code it mirrors; the
 * arithmetic is written in the same order (Python evaluates a + b + c as (a + b) + c, as C does), min/max
 * are written as Python evaluates them (min(a, b) = b if b < a else a), sums start from 0.0 as Python
 * 3.11's sum() does, and ** is pow(). */
#ifndef _POSIX_C_SOURCE
#define _POSIX_C_SOURCE 200809L /* uselocale, for messages in the C locale (fdsc_c_locale.h) */
#endif
#include "fdsc_fp.h"

#include "platform.h"

#include "dynamics_generated.h"
#include "fdsc_repr.h"
#include "plant_defaults.h"
#include "kinematics.h"
#include "fdsc_c_locale.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define PI              3.141592653589793 /* math.pi */
#define TWO_PI          (2.0 * PI)        /* platform.TWO_PI */
#define STOP_RAMP       1e-3  /* platform.STOP_RAMP: penetration over which the damping fades in [m] */
#define PIVOT_TOLERANCE 1e-12 /* dynamics._PIVOT_TOLERANCE */
#define STATE_SIZE      8

/* Python's max(a, b) and min(a, b) for floats: the first argument unless the second compares greater
 * (smaller); this differs from fmax/fmin on ties of signed zeros and on NaN. */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

/* ------------------------------------------------------------------ parameters (parameters.py) */

static const char *const PARAMETER_NAMES[FDSC_PLATFORM_PARAMETER_COUNT] = FDSC_PLATFORM_PARAMETER_NAMES;
static const char *const PARAMETER_UNITS[FDSC_PLATFORM_PARAMETER_COUNT] = FDSC_PLATFORM_PARAMETER_UNITS;
static const size_t PARAMETER_OFFSETS[FDSC_PLATFORM_PARAMETER_COUNT] = FDSC_PLATFORM_PARAMETER_OFFSETS;

/* parameters._POSITIVE and _NON_NEGATIVE, as indices, in their order */
static const int POSITIVE[] = FDSC_PLATFORM_POSITIVE;
static const int NON_NEGATIVE[] = FDSC_PLATFORM_NON_NEGATIVE;
static const int BOUNDED[] = FDSC_PLATFORM_BOUNDED;

/* the packed vector of dynamics_generated.h has the generated header's length */
typedef char fdsc_packed_parameter_count_check[FDSC_PACKED_PARAMETER_COUNT == FDSC_MODEL_PARAMETER_COUNT ? 1
                                                                                                     : -1];

const char *fdsc_platform_parameter_name(int index) {
    return index >= 0 && index < FDSC_PLATFORM_PARAMETER_COUNT ? PARAMETER_NAMES[index] : NULL;
}

double *fdsc_platform_parameter(FdscPlatformParameters *params, int index) {
    if (index < 0 || index >= FDSC_PLATFORM_PARAMETER_COUNT) {
        return NULL;
    }
    return (double *)((char *)params + PARAMETER_OFFSETS[index]);
}

static double parameter_value(const FdscPlatformParameters *params, int index) {
    return *(const double *)((const char *)params + PARAMETER_OFFSETS[index]);
}

void fdsc_platform_parameters_default(FdscPlatformParameters *p) {
    static const FdscPlatformParameters DEFAULTS = FDSC_PLATFORM_PARAMETER_DEFAULTS;
    *p = DEFAULTS;
}

/* parameters.validate_parameters */
int fdsc_platform_parameters_validate(const FdscPlatformParameters *p, char *message, size_t message_size) {
    char r1[FDSC_REPR_SIZE], r2[FDSC_REPR_SIZE], r3[FDSC_REPR_SIZE];
    size_t k;
    int i;
    for (i = 0; i < FDSC_PLATFORM_PARAMETER_COUNT; i++) {
        const double value = parameter_value(p, i);
        if (!isfinite(value)) {
            FDSC_FAIL(message, message_size, "%s must be finite, got %s", PARAMETER_NAMES[i],
                      fdsc_repr(value, r1));
        }
        if (BOUNDED[i] && fabs(value) > FDSC_PLATFORM_MAX_MAGNITUDE) { /* parameters.MAX_MAGNITUDE, BOUNDED */
            FDSC_FAIL(message, message_size, "%s must be at most 1e+12 in magnitude, got %s", PARAMETER_NAMES[i],
                      fdsc_repr(value, r1));
        }
    }
    for (k = 0; k < sizeof POSITIVE / sizeof POSITIVE[0]; k++) {
        const int index = POSITIVE[k];
        const double value = parameter_value(p, index);
        if (value <= 0.0) {
            FDSC_FAIL(message, message_size, "%s must be > 0 %s, got %s", PARAMETER_NAMES[index],
                      PARAMETER_UNITS[index], fdsc_repr(value, r1));
        }
    }
    for (k = 0; k < sizeof NON_NEGATIVE / sizeof NON_NEGATIVE[0]; k++) {
        const int index = NON_NEGATIVE[k];
        const double value = parameter_value(p, index);
        if (value < 0.0) {
            FDSC_FAIL(message, message_size, "%s must be >= 0 %s, got %s", PARAMETER_NAMES[index],
                      PARAMETER_UNITS[index], fdsc_repr(value, r1));
        }
    }
    if (p->l_min >= p->l_max) {
        FDSC_FAIL(message, message_size, "l_min must be < l_max, got l_min=%s m, l_max=%s m",
                  fdsc_repr(p->l_min, r1), fdsc_repr(p->l_max, r2));
    }
    if (!(p->l_min <= p->l0 && p->l0 <= p->l_max)) {
        FDSC_FAIL(message, message_size, "l0 must lie in [l_min, l_max] = [%s, %s] m, got %s",
                  fdsc_repr(p->l_min, r1), fdsc_repr(p->l_max, r2), fdsc_repr(p->l0, r3));
    }
    if (p->l_max - p->l_min >= 2.0 * sqrt(3.0) * p->a) {
        FDSC_FAIL(message, message_size,
                  "a = %s m is too small for the stroke l_max - l_min = %s m "
                  "(needs l_max - l_min < 2*sqrt(3)*a)",
                  fdsc_repr(p->a, r1), fdsc_repr(p->l_max - p->l_min, r2));
    }
    if (p->h_h < -1.0 || p->h_h > 3.0 || fabs(p->x_h) > 3.0 * p->a || fabs(p->y_h) > 3.0 * p->a) {
        FDSC_FAIL(message, message_size,
                  "person centre of mass (%s, %s, %s) m lies outside the platform",
                  fdsc_repr(p->x_h, r1), fdsc_repr(p->y_h, r2), fdsc_repr(p->h_h, r3));
    }
    if (p->m_h > 0.0 && p->weight_amplitude > p->m_h * p->g) {
        FDSC_FAIL(message, message_size,
                  "weight_amplitude must not exceed the person's weight m_h*g = %.6g N, got %s",
                  p->m_h * p->g, fdsc_repr(p->weight_amplitude, r1));
    }
    return 0;
}

/* dynamics.pack_parameters: P in PARAMETER_ORDER */
void fdsc_platform_pack_parameters(const FdscPlatformParameters *p, double P[FDSC_MODEL_PARAMETER_COUNT]) {
    fdsc_platform_pack(p, P);
}

/* ------------------------------------------------------------------ integrator settings (platform.py) */

void fdsc_integrator_settings_default(FdscIntegratorSettings *s) {
    static const FdscIntegratorSettings DEFAULTS = FDSC_INTEGRATOR_SETTINGS_DEFAULTS;
    *s = DEFAULTS;
}

/* IntegratorSettings.__post_init__ */
int fdsc_integrator_settings_validate(const FdscIntegratorSettings *s, char *message, size_t message_size) {
    char r[FDSC_REPR_SIZE];
    if (!(isfinite(s->rtol) && s->rtol > 0.0)) {
        FDSC_FAIL(message, message_size, "rtol must be > 0 and finite, got %s", fdsc_repr(s->rtol, r));
    }
    if (!(isfinite(s->atol) && s->atol > 0.0)) {
        FDSC_FAIL(message, message_size, "atol must be > 0 and finite, got %s", fdsc_repr(s->atol, r));
    }
    if (s->rtol >= 1.0) {
        FDSC_FAIL(message, message_size, "rtol must be < 1, got %s", fdsc_repr(s->rtol, r));
    }
    if (s->integrator != FDSC_INTEGRATOR_BS32 && s->integrator != FDSC_INTEGRATOR_DP54) {
        FDSC_FAIL(message, message_size, "integrator must be one of [0, 1], got %d", s->integrator);
    }
    if (s->max_steps < 1) {
        FDSC_FAIL(message, message_size, "max_steps must be >= 1, got %d", s->max_steps);
    }
    return 0;
}

/* ------------------------------------------------------------------ LDL^T solve (dynamics.py) */

/* dynamics._solve_ldl */
int fdsc_solve_spd4(const double m[10], const double rhs[4], double x[4], char *message,
                    size_t message_size) {
    char r1[FDSC_REPR_SIZE], r2[FDSC_REPR_SIZE];
    const double m11 = m[0], m12 = m[1], m13 = m[2], m14 = m[3], m22 = m[4];
    const double m23 = m[5], m24 = m[6], m33 = m[7], m34 = m[8], m44 = m[9];
    const double b1 = rhs[0], b2 = rhs[1], b3 = rhs[2], b4 = rhs[3];
    double d1, d2, d3, d4, l21, l31, l41, u32, u42, l32, l42, u43, l43, y2, y3, y4, x1, x2, x3, x4;
    d1 = m11;
    if (!(d1 > PIVOT_TOLERANCE * fabs(m11)) || !(d1 < INFINITY)) {
        FDSC_FAIL(message, message_size, "matrix is not positive definite: pivot d1 = M11 = %s",
                  fdsc_repr(d1, r1));
    }
    l21 = m12 / d1;
    l31 = m13 / d1;
    l41 = m14 / d1;
    d2 = m22 - l21 * m12;
    if (!(d2 > PIVOT_TOLERANCE * fabs(m22))) {
        FDSC_FAIL(message, message_size, "matrix is not positive definite: pivot d2 = %s (M22 = %s)",
                  fdsc_repr(d2, r1), fdsc_repr(m22, r2));
    }
    u32 = m23 - l31 * m12;
    u42 = m24 - l41 * m12;
    l32 = u32 / d2;
    l42 = u42 / d2;
    d3 = m33 - l31 * m13 - l32 * u32;
    if (!(d3 > PIVOT_TOLERANCE * fabs(m33))) {
        FDSC_FAIL(message, message_size, "matrix is not positive definite: pivot d3 = %s (M33 = %s)",
                  fdsc_repr(d3, r1), fdsc_repr(m33, r2));
    }
    u43 = m34 - l41 * m13 - l42 * u32;
    l43 = u43 / d3;
    d4 = m44 - l41 * m14 - l42 * u42 - l43 * u43;
    if (!(d4 > PIVOT_TOLERANCE * fabs(m44))) {
        FDSC_FAIL(message, message_size, "matrix is not positive definite: pivot d4 = %s (M44 = %s)",
                  fdsc_repr(d4, r1), fdsc_repr(m44, r2));
    }
    y2 = b2 - l21 * b1;
    y3 = b3 - l31 * b1 - l32 * y2;
    y4 = b4 - l41 * b1 - l42 * y2 - l43 * y3;
    x4 = y4 / d4;
    x3 = y3 / d3 - l43 * x4;
    x2 = y2 / d2 - l32 * x3 - l42 * x4;
    x1 = b1 / d1 - l21 * x2 - l31 * x3 - l41 * x4;
    x[0] = x1;
    x[1] = x2;
    x[2] = x3;
    x[3] = x4;
    return 0;
}

/* platform.saturate */
double fdsc_saturate(double value, double limit) {
    return value > limit ? limit : (value < -limit ? -limit : value);
}

/* ------------------------------------------------------------------ model (PlatformSimulator) */

static int contact(const FdscPlatformParameters *p, double length) {
    return length < p->l_min || length > p->l_max;
}

/* PlatformSimulator.terms: the key is the whole state, compared with == entry by entry (Python compares
 * tuple(y) with the key tuple; it also treats the very same NaN object as equal, which cannot matter here:
 * a state with a NaN rate makes the step fail before it is stored, and set_state drops the cache). */
int fdsc_platform_terms(FdscPlatform *platform, const double y[8], double terms[FDSC_MODEL_TERM_COUNT],
                        char *message, size_t message_size) {
    const FdscPlatformParameters *p = &platform->params;
    double pose[3];
    int i;
    int hit = platform->terms_valid;
    for (i = 0; hit && i < STATE_SIZE; i++) {
        hit = y[i] == platform->terms_key[i];
    }
    if (!hit) {
        if (fdsc_forward_kinematics(p->a, p->l0, y[0], y[1], y[2], pose, message, message_size)) {
            return 1;
        }
        fdsc_model_terms(platform->packed, pose[1], pose[2], y[4], y[5], y[6], y[7], platform->terms);
        memcpy(platform->terms_key, y, sizeof platform->terms_key);
        platform->terms_valid = 1;
        platform->state.model_evaluations += 1;
    }
    if (terms != platform->terms) {
        memcpy(terms, platform->terms, sizeof platform->terms);
    }
    return 0;
}

/* PlatformSimulator.person_weight */
int fdsc_platform_person_weight(const FdscPlatform *platform, double t, double *weight, char *message,
                                size_t message_size) {
    const FdscPlatformParameters *p = &platform->params;
    double w = p->m_h * p->g + platform->state.extra_weight;
    if (p->weight_amplitude != 0.0) {
        const double angle = TWO_PI * p->weight_frequency * t;
        if (isinf(angle)) {
            FDSC_FAIL(message, message_size, "math domain error"); /* math.sin(inf) raises */
  }
  w += p->weight_amplitude * sin(angle);
    }
    *weight = w;
    return 0;
}

/* PlatformSimulator.end_stop_forces */
void fdsc_platform_end_stop_forces(const FdscPlatform *platform, const double y[8], double forces[3]) {
    const FdscPlatformParameters *p = &platform->params;
    int i;
    for (i = 0; i < 3; i++) {
        const double length = y[i];
        const double rate = y[4 + i];
        forces[i] = 0.0;
        if (length < p->l_min) {
            const double depth = p->l_min - length;
            forces[i] = py_max(0.0, p->k_stop * depth - p->c_stop * rate * py_min(1.0, depth / STOP_RAMP));
        } else if (length > p->l_max) {
            const double depth = length - p->l_max;
            forces[i] = py_min(0.0, -p->k_stop * depth - p->c_stop * rate * py_min(1.0, depth / STOP_RAMP));
        }
    }
}

/* PlatformSimulator.derivative */
int fdsc_platform_derivative(FdscPlatform *platform, double t, const double y[8], double dy[8], char *message,
                             size_t message_size) {
    const double *m = platform->terms;
    const double *f = platform->state.force;
    double weight;
    double stop[3];
    double rhs[4];
    double ddq[4];
    if (fdsc_platform_terms(platform, y, platform->terms, message, message_size)) {
        return 1;
    }
    if (fdsc_platform_person_weight(platform, t, &weight, message, message_size)) {
        return 1;
    }
    fdsc_platform_end_stop_forces(platform, y, stop);
    rhs[0] = f[0] + stop[0] - m[10] - m[14] - weight * m[18];
    rhs[1] = f[1] + stop[1] - m[11] - m[15] - weight * m[19];
    rhs[2] = f[2] + stop[2] - m[12] - m[16] - weight * m[20];
    rhs[3] = f[3] - m[13] - m[17] - weight * m[21];
    if (fdsc_solve_spd4(m, rhs, ddq, message, message_size)) {
        return 1;
    }
    memcpy(dy, y + 4, 4 * sizeof(double)); /* dy = (dq, ddq) */
    memcpy(dy + 4, ddq, 4 * sizeof(double));
    return 0;
}

/* ------------------------------------------------------------------ integrator (integrator.py) */

/* BOGACKI_SHAMPINE_32.b[:3] and .e, computed as Python computes them */
static const double B1 = 2.0 / 9.0, B2 = 1.0 / 3.0, B3 = 4.0 / 9.0;
static const double E1 = 2.0 / 9.0 - 7.0 / 24.0, E2 = 1.0 / 3.0 - 0.25;
static const double E3 = 4.0 / 9.0 - 1.0 / 3.0, E4 = -0.125;

/* DORMAND_PRINCE_54 */
#define DP_STAGES 7
static const double DP_C[DP_STAGES] = {0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0};
static const double DP_A[DP_STAGES][DP_STAGES - 1] = {
    {0.0},
    {0.2},
    {3.0 / 40.0, 9.0 / 40.0},
    {44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0},
    {19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0},
    {9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0},
    {35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0},
};
static const double DP_E[DP_STAGES] = {
    71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0,
};

/* PlatformSimulator._count_contacts, the on_step hook */
static void count_contacts(FdscPlatform *platform, const double y[8]) {
    int i;
    for (i = 0; i < 3; i++) {
        const int now = contact(&platform->params, y[i]);
        if (now && !platform->state.in_contact[i]) {
            platform->state.end_stop_hits += 1;
        }
        platform->state.in_contact[i] = now;
    }
}

/* integrator.integrate with f = derivative, stats = the state's counters, on_step = count_contacts;
 * returns y(t1) in y_out and the next trial step in h_out. */
static int integrate(FdscPlatform *platform, double t0, const double y0[8], const double k0[8], double t1,
                     double h, double y_out[8], double *h_out, char *message, size_t message_size) {
    char r1[FDSC_REPR_SIZE], r2[FDSC_REPR_SIZE];
    const FdscIntegratorSettings *s = &platform->settings;
    const int bs32 = s->integrator == FDSC_INTEGRATOR_BS32;
    const int stages = bs32 ? 4 : DP_STAGES;
    const double exponent = -1.0 / (bs32 ? 3.0 : 5.0); /* -1.0 / tableau.order */
    const double rtol = s->rtol;
    const double atol = s->atol;
    const double span = t1 - t0;
    const double h_min = 1e-12 * py_max(1.0, fabs(t1));
    double t = t0;
    double y[STATE_SIZE];
    double y_new[STATE_SIZE];
    double stage_state[STATE_SIZE];
    double k[DP_STAGES][STATE_SIZE]; /* k[0] is k_first; BS32 uses k[0..3] */
    int steps = 0;
    int i, j, n;
    memcpy(y, y0, sizeof y);
    memcpy(k[0], k0, sizeof k[0]);
    h = py_min(h, span);
    while (t1 - t > 1e-15 * py_max(1.0, fabs(t1))) {
        const double remaining = t1 - t;
        const double h_trial = h;
        int last;
        double err_sq = 0.0;
        double err;
        if (steps >= s->max_steps) {
            FDSC_FAIL(message, message_size, "more than %d integrator steps in [%s, %s] s",
                      s->max_steps, fdsc_repr(t0, r1), fdsc_repr(t1, r2));
        }
        steps += 1;
        last = h >= remaining * (1.0 - 1e-12);
        if (last) {
            h = remaining;
        }
        if (bs32) {
            /* the unrolled Bogacki-Shampine 3(2) of integrate() */
            for (j = 0; j < STATE_SIZE; j++) {
                stage_state[j] = y[j] + h * (0.5 * k[0][j]);
            }
            if (fdsc_platform_derivative(platform, t + 0.5 * h, stage_state, k[1], message, message_size)) {
                return 1;
            }
            for (j = 0; j < STATE_SIZE; j++) {
                stage_state[j] = y[j] + h * (0.75 * k[1][j]);
            }
            if (fdsc_platform_derivative(platform, t + 0.75 * h, stage_state, k[2], message, message_size)) {
                return 1;
            }
            for (j = 0; j < STATE_SIZE; j++) {
                y_new[j] = y[j] + h * (B1 * k[0][j] + B2 * k[1][j] + B3 * k[2][j]);
            }
            if (fdsc_platform_derivative(platform, last ? t1 : t + h, y_new, k[3], message, message_size)) {
                return 1;
            }
            for (j = 0; j < STATE_SIZE; j++) {
                const double ratio = h * (E1 * k[0][j] + E2 * k[1][j] + E3 * k[2][j] + E4 * k[3][j]) /
                                     (atol + rtol * py_max(fabs(y[j]), fabs(y_new[j])));
                err_sq += ratio * ratio;
            }
        } else {
            /* the generic loop: sums from 0.0 over the non-zero coefficients, left to right */
            for (i = 1; i < stages; i++) {
                double t_stage;
                for (j = 0; j < STATE_SIZE; j++) {
                    double acc = 0.0;
                    for (n = 0; n < i; n++) {
                        if (DP_A[i][n] != 0.0) {
                            acc += DP_A[i][n] * k[n][j];
                        }
                    }
                    stage_state[j] = y[j] + h * acc;
                }
                t_stage = (last && DP_C[i] == 1.0) ? t1 : t + DP_C[i] * h;
                if (fdsc_platform_derivative(platform, t_stage, stage_state, k[i], message, message_size)) {
                    return 1;
                }
            }
            memcpy(y_new, stage_state, sizeof y_new); /* FSAL: the last stage state is the solution */
            for (j = 0; j < STATE_SIZE; j++) {
                double acc = 0.0;
                double err_j, scale, ratio;
                for (n = 0; n < stages; n++) {
                    if (DP_E[n] != 0.0) {
                        acc += DP_E[n] * k[n][j];
                    }
                }
                err_j = h * acc;
                scale = atol + rtol * py_max(fabs(y[j]), fabs(y_new[j]));
                ratio = err_j / scale;
                err_sq += ratio * ratio;
            }
        }
        err = sqrt(err_sq / 8.0); /* err_sq / n */
        if (!isfinite(err)) {
            FDSC_FAIL(message, message_size, "the state stopped being finite at t = %s s",
                      fdsc_repr(t, r1));
        }
        if (err <= 1.0) {
            double factor;
            t = last ? t1 : t + h;
            memcpy(y, y_new, sizeof y);
            memcpy(k[0], k[stages - 1], sizeof k[0]);
            platform->state.steps += 1;
            count_contacts(platform, y);
            factor = err == 0.0 ? 5.0 : py_min(5.0, py_max(0.2, 0.9 * pow(err, exponent)));
            /* a step shortened to hit t1 keeps the controller's trial step unless the error asks for less */
            h = (last && h < h_trial && factor >= 1.0) ? h_trial : h * factor;
        } else {
            platform->state.rejected += 1;
            h *= py_max(0.1, 0.9 * pow(err, exponent));
            if (h < h_min) {
                FDSC_FAIL(message, message_size, "step size fell below %.3g s at t = %s s", h_min,
                          fdsc_repr(t, r1));
            }
        }
    }
    memcpy(y_out, y, sizeof y);
    *h_out = h;
    return 0;
}

/* ------------------------------------------------------------------ simulator (PlatformSimulator) */

int fdsc_platform_initialize(FdscPlatform *platform, const FdscPlatformParameters *params,
                             const FdscIntegratorSettings *settings, const double q0[4], const double dq0[4],
                             double t0, char *message, size_t message_size) {
    return fdsc_platform_initialize_with_noise(platform, params, settings, NULL, q0, dq0, t0, message,
                                               message_size);
}

/* PlatformSimulator.__init__ (the MeasurementNoise validated where the Python call builds it: after the
 * parameters and the settings) */
int fdsc_platform_initialize_with_noise(FdscPlatform *platform, const FdscPlatformParameters *params,
                                        const FdscIntegratorSettings *settings,
                                        const FdscMeasurementNoise *noise, const double q0[4],
                                        const double dq0[4], double t0, char *message, size_t message_size) {
    char list[9 * FDSC_REPR_SIZE + 32];
    char r[FDSC_REPR_SIZE];
    FdscMeasurementNoise none;
    double state[STATE_SIZE];
    double pose[3];
    int i;
    fdsc_measurement_noise_default(&none);
    if (noise == NULL) {
        noise = &none;
    }
    if (fdsc_platform_parameters_validate(params, message, message_size) ||
        fdsc_integrator_settings_validate(settings, message, message_size) ||
        fdsc_measurement_noise_validate(noise, message, message_size)) {
        return 1;
    }
    for (i = 0; i < 4; i++) {
        state[i] = q0 != NULL ? q0[i] : (i < 3 ? params->l0 : 0.0);
        state[4 + i] = dq0 != NULL ? dq0[i] : 0.0;
    }
    for (i = 0; i < STATE_SIZE; i++) {
        if (!isfinite(state[i])) {
            FdscCLocale scope;
            size_t used = 0;
            int k;
            fdsc_c_locale_enter(&scope);
            for (k = 0; k < STATE_SIZE; k++) { /* repr of the Python list */
                used += (size_t)snprintf(list + used, sizeof list - used, "%s%s", k ? ", " : "[",
                                         fdsc_repr(state[k], r));
            }
            fdsc_c_locale_leave(&scope);
            FDSC_FAIL(message, message_size,
                      "initial state must be 4 finite positions and 4 finite rates, got %s]", list);
        }
    }
    if (fdsc_forward_kinematics(params->a, params->l0, state[0], state[1], state[2], pose, message,
                                message_size)) {
        return 1;
    }
    memset(platform, 0, sizeof *platform);
    platform->params = *params;
    platform->settings = *settings;
    fdsc_platform_pack_parameters(params, platform->packed);
    platform->state.t = t0;
    memcpy(platform->state.y, state, sizeof state);
    platform->state.h = 1e-3;
    for (i = 0; i < 3; i++) {
        platform->state.in_contact[i] = contact(params, state[i]);
    }
    platform->terms_valid = 0;
    platform->noise = *noise;
    fdsc_measurement_noise_deviations(noise, platform->noise_deviations);
    platform->noise_enabled = fdsc_measurement_noise_enabled(noise);
    fdsc_gaussian_seed(&platform->state.noise, noise->noise_seed);
    return 0;
}

/* Platform4DOF.initialize_model's stroke check */
int fdsc_platform_check_initial_stroke(const FdscPlatformParameters *params, const double q0[4],
                                       char *message, size_t message_size) {
    char r1[FDSC_REPR_SIZE], r2[FDSC_REPR_SIZE], r3[FDSC_REPR_SIZE];
    int i;
    for (i = 0; i < 3; i++) {
        const double length = q0[i];
        if (!(params->l_min <= length && length <= params->l_max)) {
            FDSC_FAIL(message, message_size, "l%d_0 = %s m lies outside the stroke [%s, %s] m", i + 1,
                      fdsc_repr(length, r1), fdsc_repr(params->l_min, r2),
                      fdsc_repr(params->l_max, r3));
        }
    }
    return 0;
}

int fdsc_platform_setup(FdscPlatform *platform, const FdscPlatformParameters *params,
                        const FdscIntegratorSettings *settings, const double q0[4], const double dq0[4],
                        double t0, char *message, size_t message_size) {
    return fdsc_platform_setup_with_noise(platform, params, settings, NULL, q0, dq0, t0, message,
                                          message_size);
}

/* Platform4DOF.initialize_model */
int fdsc_platform_setup_with_noise(FdscPlatform *platform, const FdscPlatformParameters *params,
                                   const FdscIntegratorSettings *settings, const FdscMeasurementNoise *noise,
                                   const double q0[4], const double dq0[4], double t0, char *message,
                                   size_t message_size) {
    const double home[4] = {params->l0, params->l0, params->l0, 0.0};
    if (fdsc_platform_parameters_validate(params, message, message_size) ||
        fdsc_integrator_settings_validate(settings, message, message_size) ||
        fdsc_platform_check_initial_stroke(params, q0 != NULL ? q0 : home, message, message_size) ||
        (noise != NULL && fdsc_measurement_noise_validate(noise, message, message_size))) {
        return 1;
    }
    return fdsc_platform_initialize_with_noise(platform, params, settings, noise, q0, dq0, t0, message,
                                               message_size);
}

/* PlatformSimulator.set_inputs */
void fdsc_platform_set_inputs(FdscPlatform *platform, const double forces[4], double F_dist) {
    const FdscPlatformParameters *p = &platform->params;
    platform->state.force[0] = fdsc_saturate(forces[0], p->F_max);
    platform->state.force[1] = fdsc_saturate(forces[1], p->F_max);
    platform->state.force[2] = fdsc_saturate(forces[2], p->F_max);
    platform->state.force[3] = fdsc_saturate(forces[3], p->tau_max);
    platform->state.extra_weight = F_dist;
}

/* PlatformSimulator.step */
int fdsc_platform_step(FdscPlatform *platform, double dt, char *message, size_t message_size) {
    char inner[FDSC_PLATFORM_MESSAGE_SIZE];
    char r[FDSC_REPR_SIZE];
    FdscPlatformState *state = &platform->state;
    int contacts[3];
    long long hits;
    double k0[STATE_SIZE];
    double y[STATE_SIZE];
    double h = state->h;
    int i;
    if (!(isfinite(dt) && dt > 0.0)) {
        FDSC_FAIL(message, message_size, "step size must be > 0 s and finite, got %s",
                  fdsc_repr(dt, r));
    }
    memcpy(contacts, state->in_contact, sizeof contacts);
    hits = state->end_stop_hits;
    inner[0] = '\0';
    if (fdsc_platform_derivative(platform, state->t, state->y, k0, inner, sizeof inner) ||
        integrate(platform, state->t, state->y, k0, state->t + dt, state->h, y, &h, inner, sizeof inner)) {
        memcpy(state->in_contact, contacts, sizeof contacts);
        state->end_stop_hits = hits;
        FDSC_FAIL(message, message_size, "plant integration failed at t = %s s: %s",
                  fdsc_repr(state->t, r), inner);
    }
    for (i = 0; i < STATE_SIZE; i++) {
        if (!isfinite(y[i])) {
            memcpy(state->in_contact, contacts, sizeof contacts);
            state->end_stop_hits = hits;
            FDSC_FAIL(message, message_size, "plant state is not finite after t = %s s",
                      fdsc_repr(state->t, r));
        }
    }
    memcpy(state->y, y, sizeof y);
    state->h = h;
    state->t += dt;
    return 0;
}

/* PlatformSimulator.pose */
int fdsc_platform_pose(const FdscPlatform *platform, double pose[3], char *message, size_t message_size) {
    const double *y = platform->state.y;
    return fdsc_forward_kinematics(platform->params.a, platform->params.l0, y[0], y[1], y[2], pose, message,
                                   message_size);
}

/* PlatformSimulator.pose_rates */
int fdsc_platform_pose_rates(const FdscPlatform *platform, double rates[3], char *message,
                             size_t message_size) {
    const double *y = platform->state.y;
    double pose[3];
    if (fdsc_platform_pose(platform, pose, message, message_size)) {
        return 1;
    }
    fdsc_forward_rates(platform->params.a, pose[1], pose[2], y[4], y[5], y[6], rates);
    return 0;
}

/* Platform4DOF._publish: y, pose, applied forces */
int fdsc_platform_outputs(const FdscPlatform *platform, double outputs[15], char *message,
                          size_t message_size) {
    double pose[3];
    if (fdsc_platform_pose(platform, pose, message, message_size)) {
        return 1;
    }
    memcpy(outputs, platform->state.y, sizeof platform->state.y);
    memcpy(outputs + 8, pose, sizeof pose);
    memcpy(outputs + 11, platform->state.force, sizeof platform->state.force);
    return 0;
}

/* PlatformSimulator.measure */
void fdsc_platform_measure(FdscPlatform *platform, double measured[FDSC_NOISE_CHANNELS]) {
    if (!platform->noise_enabled) {
        memcpy(measured, platform->state.y, sizeof platform->state.y);
        return;
    }
    fdsc_add_noise(&platform->state.noise, platform->noise_deviations, platform->state.y, measured,
                   FDSC_NOISE_CHANNELS);
}

/* Platform4DOF._publish: core.pose() first, then core.measure() */
int fdsc_platform_publish(FdscPlatform *platform, double outputs[15], char *message, size_t message_size) {
    double pose[3];
    if (fdsc_platform_pose(platform, pose, message, message_size)) {
        return 1;
    }
    fdsc_platform_measure(platform, outputs);
    memcpy(outputs + 8, pose, sizeof pose);
    memcpy(outputs + 11, platform->state.force, sizeof platform->state.force);
    return 0;
}

/* PlatformSimulator.kinetic_energy */
int fdsc_platform_kinetic_energy(FdscPlatform *platform, double *energy, char *message, size_t message_size) {
    const double *m = platform->terms;
    const double *d = platform->state.y + 4;
    double full[4][4];
    double total = 0.0;
    int i, j;
    if (fdsc_platform_terms(platform, platform->state.y, platform->terms, message, message_size)) {
        return 1;
    }
    full[0][0] = m[0], full[0][1] = m[1], full[0][2] = m[2], full[0][3] = m[3];
    full[1][0] = m[1], full[1][1] = m[4], full[1][2] = m[5], full[1][3] = m[6];
    full[2][0] = m[2], full[2][1] = m[5], full[2][2] = m[7], full[2][3] = m[8];
    full[3][0] = m[3], full[3][1] = m[6], full[3][2] = m[8], full[3][3] = m[9];
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++) {
            total += d[i] * full[i][j] * d[j];
        }
    }
    *energy = 0.5 * total;
    return 0;
}

void fdsc_platform_get_state(const FdscPlatform *platform, FdscPlatformState *state) {
    *state = platform->state;
}

void fdsc_platform_set_state(FdscPlatform *platform, const FdscPlatformState *state) {
    platform->state = *state;
    platform->terms_valid = 0; /* set_state: self._terms_key = None */
}
