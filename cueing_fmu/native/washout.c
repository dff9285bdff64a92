#include "fdsc_fp.h"

#define _POSIX_C_SOURCE 200809L

#include "washout.h"

#include <math.h>
#include <string.h>

#include "cueing_defaults.h"
#include "fdsc_message.h"
#include "kinematics.h"
#include "linear.h"
#include "perception.h"

#define FDSC_PI 3.141592653589793

/* ------------------------------------------------------------------------------------------ settings */

static const char *const SETTING_NAMES[FDSC_CUEING_REAL_SETTINGS] = {
    "g",
    "head_height",
    "scale_force",
    "force_limit",
    "scale_heave",
    "heave_limit",
    "scale_rate",
    "rate_limit",
    "heave_frequency",
    "heave_damping",
    "heave_break",
    "rotation_frequency",
    "rotation_damping",
    "yaw_frequency",
    "yaw_damping",
    "tilt_frequency",
    "tilt_damping",
    "tilt_max",
    "tilt_rate_max",
    "tilt_acceleration_max",
    "tilt_gain",
    "mpc_w_force",
    "mpc_w_rate",
    "mpc_w_angle",
    "rotation_acceleration_max",
    "a",
    "l0",
    "l_min",
    "l_max",
    "stroke_reserve",
    "gamma_max",
};
static const char *const SETTING_UNITS[FDSC_CUEING_REAL_SETTINGS] = {
    "m/s2", "m",   "1",     "m/s2",   "1",   "m/s2", "1", "rad/s", "1/s", "1", "1/s",
    "1/s",  "1",   "1/s",   "1",      "1/s", "1",    "rad", "rad/s", "rad/s2", "1/s", "1",
    "1",    "1",   "rad/s2", "m",     "m",   "m",    "m", "1",     "rad"};

/* _POSITIVE and _NON_NEGATIVE of washout.py, in their order (indices into SETTING_NAMES) */
static const int POSITIVE[] = {0, 3, 5, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 25, 30, 24};
static const int NON_NEGATIVE[] = {1, 2, 4, 6, 21, 22, 23, 27, 29};

void fdsc_cueing_settings_defaults(FdscCueingSettings *s) {
    static const FdscCueingSettings DEFAULTS = FDSC_CUEING_SETTINGS_DEFAULTS;
    *s = DEFAULTS;
}

const char *fdsc_cueing_setting_name(int index) {
    return index >= 0 && index < FDSC_CUEING_REAL_SETTINGS ? SETTING_NAMES[index] : NULL;
}

double *fdsc_cueing_setting(FdscCueingSettings *s, int index) {
    /* the Real fields are consecutive doubles from g on (static check below) */
    return index >= 0 && index < FDSC_CUEING_REAL_SETTINGS ? &s->g + index : NULL;
}

/* the Real fields from g to gamma_max are laid out as an array */
typedef char fdsc_cueing_layout_check[(offsetof(FdscCueingSettings, gamma_max) - offsetof(FdscCueingSettings, g)
                                       == (FDSC_CUEING_REAL_SETTINGS - 1) * sizeof(double))
                                          ? 1
                                          : -1];

int fdsc_cueing_settings_validate(const FdscCueingSettings *settings, char *message, size_t message_size) {
    FdscCueingSettings copy = *settings;
    char r1[FDSC_REPR_SIZE];
    char r2[FDSC_REPR_SIZE];
    char r3[FDSC_REPR_SIZE];
    int i;
    if (settings->algorithm < 0 || settings->algorithm > 2) {
        return fdsc_message_format(message, message_size,
                                   "algorithm must be 0 (classical washout), 1 (improved) or 2 (none), got %d",
                                   settings->algorithm);
    }
    if (settings->mpc_iterations < 1 || settings->mpc_iterations > 1000) {
        return fdsc_message_format(message, message_size, "mpc_iterations must be an integer in [1, 1000], got %d",
                                   settings->mpc_iterations);
    }
    for (i = 0; i < FDSC_CUEING_REAL_SETTINGS; i++) {
        const double value = *fdsc_cueing_setting(&copy, i);
        if (!isfinite(value)) {
            return fdsc_message_format(message, message_size, "%s must be a finite number, got %s",
                                       SETTING_NAMES[i], fdsc_message_repr(value, r1));
        }
    }
    for (i = 0; i < (int)(sizeof POSITIVE / sizeof POSITIVE[0]); i++) {
        const double value = *fdsc_cueing_setting(&copy, POSITIVE[i]);
        if (value <= 0.0) {
            return fdsc_message_format(message, message_size, "%s must be > 0 %s, got %s", SETTING_NAMES[POSITIVE[i]],
                                       SETTING_UNITS[POSITIVE[i]], fdsc_message_repr(value, r1));
        }
    }
    for (i = 0; i < (int)(sizeof NON_NEGATIVE / sizeof NON_NEGATIVE[0]); i++) {
        const double value = *fdsc_cueing_setting(&copy, NON_NEGATIVE[i]);
        if (value < 0.0) {
            return fdsc_message_format(message, message_size, "%s must be >= 0 %s, got %s",
                                       SETTING_NAMES[NON_NEGATIVE[i]], SETTING_UNITS[NON_NEGATIVE[i]],
                                       fdsc_message_repr(value, r1));
        }
    }
    if (settings->l_min >= settings->l_max) {
        return fdsc_message_format(message, message_size, "l_min must be < l_max, got l_min=%s m, l_max=%s m",
                                   fdsc_message_repr(settings->l_min, r1), fdsc_message_repr(settings->l_max, r2));
    }
    if (!(settings->l_min < settings->l0 && settings->l0 < settings->l_max)) {
        return fdsc_message_format(message, message_size, "l0 must lie in (%s, %s) m, got %s",
                                   fdsc_message_repr(settings->l_min, r1), fdsc_message_repr(settings->l_max, r2),
                                   fdsc_message_repr(settings->l0, r3));
    }
    if (settings->stroke_reserve >= 0.5) {
        return fdsc_message_format(message, message_size, "stroke_reserve must be < 0.5, got %s",
                                   fdsc_message_repr(settings->stroke_reserve, r1));
    }
    if (settings->tilt_max >= 0.5 * FDSC_PI) {
        return fdsc_message_format(message, message_size, "tilt_max must be < pi/2 rad, got %s",
                                   fdsc_message_repr(settings->tilt_max, r1));
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------ blocks */

static double clip(double value, double limit) {
    return value > limit ? limit : (value < -limit ? -limit : value);
}

/* heave_filter(s): states [q, p_z, dp_z]. */
static void heave_filter(const FdscCueingSettings *s, double a[9], double b[3]) {
    const double w = s->heave_frequency;
    const double z = s->heave_damping;
    const double wb = s->heave_break;
    const double c2 = 2.0 * z * w + wb;
    const double c1 = w * w + 2.0 * z * w * wb;
    const double c0 = w * w * wb;
    const double values[9] = {0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -c0, -c1, -c2};
    memcpy(a, values, sizeof values);
    b[0] = 0.0;
    b[1] = 0.0;
    b[2] = 1.0;
}

/* rate_filter(frequency, damping): states [q, angle]. */
static void rate_filter(double frequency, double damping, double a[4], double b[2]) {
    a[0] = 0.0;
    a[1] = 1.0;
    a[2] = -frequency * frequency;
    a[3] = -2.0 * damping * frequency;
    b[0] = 0.0;
    b[1] = 1.0;
}

/* low_pass(frequency, damping): states [y, dy]. */
static void low_pass(double frequency, double damping, double a[4], double b[2]) {
    const double w2 = frequency * frequency;
    a[0] = 0.0;
    a[1] = 1.0;
    a[2] = -w2;
    a[3] = -2.0 * damping * frequency;
    b[0] = 0.0;
    b[1] = w2;
}

/* filter_step(discrete, x, u) in place, for an n-state single-input model. */
static void filter_step(const double *ad, const double *bd, int n, double *x, double u) {
    double out[3];
    int i;
    fdsc_mat_vec(ad, n, n, x, out);
    for (i = 0; i < n; i++) {
        x[i] = out[i] + bd[i] * u;
    }
}

void fdsc_tilt_step(FdscPythonError *error, FdscTiltState *state, double rate_command, double dt,
                    const FdscCueingSettings *s) {
    const double limit = s->tilt_rate_max;
    const double command = clip(rate_command, limit);
    double acceleration;
    double bounded;
    double new_rate;
    state->rate_limited = command != rate_command;
    acceleration = fdsc_python_div(error, command - state->rate, dt);
    bounded = clip(acceleration, s->tilt_acceleration_max);
    state->acceleration_limited = bounded != acceleration;
    new_rate = clip(state->rate + bounded * dt, limit);
    state->angle = state->angle + 0.5 * (state->rate + new_rate) * dt;
    state->rate = new_rate;
}

double fdsc_tilt_rate_command(FdscPythonError *error, const FdscTiltState *state, double target,
                              const FdscCueingSettings *s) {
    const double difference = target - state->angle;
    double magnitude = s->tilt_gain * fabs(difference);
    const double stopping = fdsc_python_sqrt(error, 2.0 * s->tilt_acceleration_max * fabs(difference));
    if (stopping < magnitude) {
        magnitude = stopping;
    }
    return difference >= 0.0 ? magnitude : -magnitude;
}

int fdsc_legs_within(FdscPythonError *error, const FdscCueingSettings *s, double pz, double alpha, double beta) {
    const double reserve = s->stroke_reserve * (s->l_max - s->l_min);
    const double low = s->l_min + reserve;
    const double high = s->l_max - reserve;
    double legs[3];
    int i;
    if (isinf(alpha) || isinf(beta)) { /* math.cos(alpha), math.sin(beta) of inverse_kinematics */
        fdsc_python_raise(error, "math domain error");
        return 0;
    }
    fdsc_inverse_kinematics(s->a, s->l0, pz, alpha, beta, legs);
    for (i = 0; i < 3; i++) {
        if (legs[i] < low || legs[i] > high) {
            return 0;
        }
    }
    return 1;
}

double fdsc_guard_scale(FdscPythonError *error, const FdscCueingSettings *s, double pz, double alpha,
                        double beta) {
    double low = 0.0;
    double high = 1.0;
    int i;
    if (fdsc_legs_within(error, s, pz, alpha, beta) || error->text != NULL) {
        return 1.0;
    }
    for (i = 0; i < 40; i++) {
        const double middle = 0.5 * (low + high);
        if (fdsc_legs_within(error, s, middle * pz, middle * alpha, middle * beta)) {
            low = middle;
        } else {
            high = middle;
        }
    }
    return low;
}

/* ------------------------------------------------------------------------------------------ core */

int fdsc_cueing_init(FdscCueing *core, const FdscCueingSettings *settings, char *message, size_t message_size) {
    FdscPythonError error = {NULL};
    memset(core, 0, sizeof *core);
    core->settings = *settings;
    if (settings->algorithm == FDSC_CUEING_IMPROVED) {
        FdscMpcWeights weights;
        fdsc_mpc_weights_defaults(&weights);
        weights.iterations = settings->mpc_iterations;
        weights.w_force = settings->mpc_w_force;
        weights.w_rate = settings->mpc_w_rate;
        weights.w_angle = settings->mpc_w_angle;
        weights.tilt_rate_max = settings->tilt_rate_max;
        weights.rotation_acceleration_max = settings->rotation_acceleration_max;
        fdsc_axis_planner_init(&error, &core->planner, &weights, settings->g, settings->head_height);
        core->has_planner = 1;
        if (error.text != NULL) {
            return fdsc_message_format(message, message_size, "%s", error.text);
        }
    }
    return 0;
}

void fdsc_cueing_reset(FdscCueingState *state) {
    memset(state, 0, sizeof *state); /* every list of zeros, tilt states at rest, flags False */
    state->scale = 1.0;
}

/* _matrices(dt): the cache, recomputed when dt differs (in the order Python computes them). */
static const FdscCueingDiscrete *matrices(FdscCueing *core, double dt, FdscPythonError *error) {
    const FdscCueingSettings *s = &core->settings;
    FdscCueingDiscrete *m = &core->cache;
    FdscStateSpace model;
    double a[9];
    double b[3];
    if (m->valid && m->dt == dt) {
        return m;
    }
    m->valid = 0;
    heave_filter(s, a, b);
    fdsc_discretize(error, a, b, 3, 1, dt, m->heave_ad, m->heave_bd);
    if (error->text == NULL) {
        rate_filter(s->rotation_frequency, s->rotation_damping, a, b);
        fdsc_discretize(error, a, b, 2, 1, dt, m->rot_ad, m->rot_bd);
    }
    if (error->text == NULL) {
        rate_filter(s->yaw_frequency, s->yaw_damping, a, b);
        fdsc_discretize(error, a, b, 2, 1, dt, m->yaw_ad, m->yaw_bd);
    }
    if (error->text == NULL) {
        low_pass(s->tilt_frequency, s->tilt_damping, a, b);
        fdsc_discretize(error, a, b, 2, 1, dt, m->lp_ad, m->lp_bd);
    }
    if (error->text == NULL) {
        fdsc_otolith_model(&model);
        fdsc_discretize(error, model.A, model.B, 2, 1, dt, m->oto_ad, m->oto_bd);
    }
    if (error->text == NULL) {
        fdsc_canal_model(&model);
        fdsc_discretize(error, model.A, model.B, 3, 1, dt, m->canal_ad, m->canal_bd);
    }
    if (error->text == NULL && core->has_planner) {
        double axis_a[FDSC_MPC_STATE_SIZE * FDSC_MPC_STATE_SIZE];
        double axis_b[FDSC_MPC_STATE_SIZE * 2];
        fdsc_axis_model(s->g, s->head_height, axis_a, axis_b);
        fdsc_discretize(error, axis_a, axis_b, FDSC_MPC_STATE_SIZE, 2, dt, m->axis_ad, m->axis_bd);
    }
    if (error->text != NULL) {
        return NULL;
    }
    m->dt = dt;
    m->valid = 1;
    return m;
}

/* _replan(forces, rates, preview) */
static void replan(FdscPythonError *error, FdscCueing *core, FdscCueingState *state, const double forces[2],
                   const double rates[2], const double preview[FDSC_CUEING_PREVIEW_SIZE]) {
    const FdscCueingSettings *s = &core->settings;
    const FdscAxisPlanner *planner = &core->planner;
    const double period = planner->weights.period;
    int axis;
    for (axis = 0; axis < 2; axis++) {
        double force_points[FDSC_CUEING_PREVIEW_POINTS + 1];
        double rate_points[FDSC_CUEING_PREVIEW_POINTS + 1];
        double held_f[FDSC_MPC_STEPS];
        double held_w[FDSC_MPC_STEPS];
        double ref_f[FDSC_MPC_STEPS];
        double ref_w[FDSC_MPC_STEPS];
        double x0[FDSC_MPC_STATE_SIZE] = {0.0};
        double warm[FDSC_CUEING_PLAN];
        double plan[FDSC_CUEING_PLAN];
        const int last = FDSC_CUEING_PREVIEW_POINTS;
        int k;
        force_points[0] = forces[axis];
        rate_points[0] = rates[axis];
        for (k = 0; k < FDSC_CUEING_PREVIEW_POINTS; k++) {
            if (s->use_preview) {
                const double f = s->scale_force * preview[(axis == 0 ? 0 : 1) * FDSC_CUEING_PREVIEW_POINTS + k];
                const double w = s->scale_rate * preview[(axis == 0 ? 3 : 2) * FDSC_CUEING_PREVIEW_POINTS + k];
                force_points[k + 1] = clip(f, s->force_limit);
                rate_points[k + 1] = clip(axis == 0 ? -w : w, s->rate_limit);
            } else {
                force_points[k + 1] = forces[axis];
                rate_points[k + 1] = rates[axis];
            }
        }
        for (k = 0; k < FDSC_MPC_STEPS; k++) {
            const double position = ((double)k + 0.5) * period / FDSC_CUEING_PREVIEW_SPACING;
            const int64_t i = fdsc_python_int(error, trunc(position));
            double w8;
            if (error->text != NULL) {
                return;
            }
            if (i >= FDSC_CUEING_PREVIEW_POINTS) {
                held_f[k] = force_points[last];
                held_w[k] = rate_points[last];
                continue;
            }
            w8 = position - (double)i;
            held_f[k] = force_points[i] + (force_points[i + 1] - force_points[i]) * w8;
            held_w[k] = rate_points[i] + (rate_points[i + 1] - rate_points[i]) * w8;
        }
        fdsc_axis_planner_references(planner, state->veh_oto[axis], state->veh_canal[axis], held_f, held_w, ref_f,
                                     ref_w);
        x0[3] = state->veh_oto[axis][0];
        x0[4] = state->veh_oto[axis][1];
        x0[5] = state->veh_canal[axis][0];
        x0[6] = state->veh_canal[axis][1];
        x0[7] = state->veh_canal[axis][2];
        x0[0] = state->tilt[axis].angle;
        x0[1] = state->rotation[axis][0];
        x0[2] = state->rotation[axis][1];
        memcpy(warm, state->plan[axis] + 2, (FDSC_CUEING_PLAN - 2) * sizeof(double)); /* plan[2:] + plan[-2:] */
        warm[FDSC_CUEING_PLAN - 2] = state->plan[axis][FDSC_CUEING_PLAN - 2];
        warm[FDSC_CUEING_PLAN - 1] = state->plan[axis][FDSC_CUEING_PLAN - 1];
        fdsc_axis_planner_plan(error, planner, x0, ref_f, ref_w, state->tilt_command[axis], warm, plan);
        if (error->text != NULL) {
            return;
        }
        memcpy(state->plan[axis], plan, sizeof plan);
        state->tilt_command[axis] = plan[0];
        state->rotation[axis][2] = plan[1];
    }
}

/* _advance_axis(axis, m, force, rate, dt) */
static void advance_axis(FdscPythonError *error, const FdscCueing *core, const FdscCueingDiscrete *m,
                         FdscCueingState *state, int axis, double force, double rate, double dt) {
    const FdscCueingSettings *s = &core->settings;
    FdscTiltState *tilt = &state->tilt[axis];
    const double before = tilt->angle;
    const double angle = state->rotation[axis][0];
    const double velocity = state->rotation[axis][1];
    const double acceleration = state->rotation[axis][2];
    const double limit = 2.0 * s->tilt_max;
    double applied_rate;
    double new_velocity;
    double new_angle;
    double x[FDSC_MPC_STATE_SIZE];
    int i;
    fdsc_tilt_step(error, tilt, state->tilt_command[axis], dt, s);
    applied_rate = fdsc_python_div(error, tilt->angle - before, dt);
    new_velocity = velocity + acceleration * dt;
    new_angle = angle + 0.5 * (velocity + new_velocity) * dt;
    if (fabs(new_angle) > limit) { /* the rotation part never exceeds twice the tilt limit */
        new_angle = clip(new_angle, limit);
        new_velocity = 0.0;
    }
    state->rotation[axis][0] = new_angle;
    state->rotation[axis][1] = new_velocity;
    state->rotation[axis][2] = acceleration;
    fdsc_mat_vec(m->axis_ad, FDSC_MPC_STATE_SIZE, FDSC_MPC_STATE_SIZE, state->sim_state[axis], x);
    for (i = 0; i < FDSC_MPC_STATE_SIZE; i++) { /* filter_step_2 */
        x[i] = x[i] + m->axis_bd[i * 2 + 0] * applied_rate + m->axis_bd[i * 2 + 1] * acceleration;
    }
    x[0] = tilt->angle;
    x[1] = new_angle;
    x[2] = new_velocity;
    memcpy(state->sim_state[axis], x, sizeof x);
    filter_step(m->oto_ad, m->oto_bd, 2, state->veh_oto[axis], force);
    filter_step(m->canal_ad, m->canal_bd, 3, state->veh_canal[axis], rate);
}

/* _compose(dt, limited) */
static void compose(FdscPythonError *error, const FdscCueing *core, FdscCueingState *state, double dt,
                    int limited) {
    const FdscCueingSettings *s = &core->settings;
    double rot_angle[2];
    double rot_rate[2];
    double phi[2];
    double dphi[2];
    double pz;
    double dpz;
    double alpha;
    double beta;
    double dalpha;
    double dbeta;
    double scale;
    double scale_rate;
    double gamma;
    double dgamma;
    double w;
    int yaw_limited;
    int i;
    if (s->algorithm == FDSC_CUEING_CLASSICAL) {
        const double wr = s->rotation_frequency;
        const double z = s->rotation_damping;
        const double rates_in[2] = {-state->last_inputs[4], state->last_inputs[3]};
        rot_angle[0] = state->rot[0][1];
        rot_angle[1] = state->rot[1][1];
        for (i = 0; i < 2; i++) {
            rot_rate[i] = rates_in[i] - 2.0 * z * wr * state->rot[i][1] - wr * wr * state->rot[i][0];
        }
    } else {
        rot_angle[0] = state->rotation[0][0];
        rot_angle[1] = state->rotation[1][0];
        rot_rate[0] = state->rotation[0][1];
        rot_rate[1] = state->rotation[1][1];
    }
    for (i = 0; i < 2; i++) {
        phi[i] = state->tilt[i].angle + rot_angle[i];
        dphi[i] = state->tilt[i].rate + rot_rate[i];
    }
    pz = state->heave[1];
    dpz = state->heave[2];
    alpha = phi[1];
    beta = -phi[0];
    dalpha = dphi[1];
    dbeta = -dphi[0];
    scale = fdsc_guard_scale(error, s, pz, alpha, beta);
    if (error->text != NULL) {
        return;
    }
    scale_rate = fdsc_python_div(error, scale - state->scale, dt);
    state->scale = scale;
    gamma = state->yaw[1];
    w = s->yaw_frequency;
    dgamma = state->last_inputs[5] - 2.0 * s->yaw_damping * w * state->yaw[1] - w * w * state->yaw[0];
    yaw_limited = fabs(gamma) > s->gamma_max;
    if (yaw_limited) {
        gamma = clip(gamma, s->gamma_max);
        dgamma = 0.0;
    }
    state->outputs[0] = scale * pz;
    state->outputs[1] = scale * alpha;
    state->outputs[2] = scale * beta;
    state->outputs[3] = gamma;
    state->outputs[4] = scale * dpz + scale_rate * pz;
    state->outputs[5] = scale * dalpha + scale_rate * alpha;
    state->outputs[6] = scale * dbeta + scale_rate * beta;
    state->outputs[7] = dgamma;
    state->outputs[8] = -state->tilt[0].angle;
    state->outputs[9] = state->tilt[1].angle;
    state->outputs[10] = -state->tilt[0].rate;
    state->outputs[11] = state->tilt[1].rate;
    state->flags[0] = limited;
    state->flags[1] = state->tilt[0].rate_limited || state->tilt[1].rate_limited;
    state->flags[2] = state->tilt[0].acceleration_limited || state->tilt[1].acceleration_limited;
    state->flags[3] = scale < 1.0;
    state->flags[4] = yaw_limited;
}

int fdsc_cueing_step(FdscCueing *core, FdscCueingState *state, const double inputs[6],
                     const double preview[FDSC_CUEING_PREVIEW_SIZE], double dt, char *message, size_t message_size) {
    const FdscCueingSettings *s = &core->settings;
    FdscPythonError error = {NULL};
    const FdscCueingDiscrete *m;
    double raw[6];
    const double limits[6] = {s->force_limit, s->force_limit, s->heave_limit,
                              s->rate_limit,  s->rate_limit,  s->rate_limit};
    double u[6];
    double forces[2];
    double rates[2];
    int limited = 0;
    int axis;
    int i;
    if (s->algorithm == FDSC_CUEING_NONE) {
        state->time = state->time + dt;
        return 0;
    }
    m = matrices(core, dt, &error);
    if (m == NULL) {
        return fdsc_message_format(message, message_size, "%s", error.text);
    }
    /* scaled_inputs: a clipped value is never equal to its input, and an unclipped one is the same object
     * in Python (so a NaN compares equal): "limited" is whether a limit acted */
    raw[0] = s->scale_force * inputs[0];
    raw[1] = s->scale_force * inputs[1];
    raw[2] = s->scale_heave * (inputs[2] - s->g);
    raw[3] = s->scale_rate * inputs[3];
    raw[4] = s->scale_rate * inputs[4];
    raw[5] = s->scale_rate * inputs[5];
    for (i = 0; i < 6; i++) {
        u[i] = clip(raw[i], limits[i]);
        if (raw[i] > limits[i] || raw[i] < -limits[i]) {
            limited = 1;
        }
    }
    filter_step(m->heave_ad, m->heave_bd, 3, state->heave, u[2]);
    filter_step(m->yaw_ad, m->yaw_bd, 2, state->yaw, u[5]);
    forces[0] = u[0];
    forces[1] = u[1];
    rates[0] = -u[4];
    rates[1] = u[3];
    if (s->algorithm == FDSC_CUEING_CLASSICAL) {
        const double sin_max = sin(s->tilt_max);
        for (axis = 0; axis < 2; axis++) {
            double ratio;
            double target;
            double command;
            filter_step(m->rot_ad, m->rot_bd, 2, state->rot[axis], rates[axis]);
            filter_step(m->lp_ad, m->lp_bd, 2, state->lp[axis], forces[axis]);
            ratio = clip(fdsc_python_div(&error, state->lp[axis][0], s->g), sin_max);
            target = fdsc_python_asin(&error, ratio);
            command = fdsc_tilt_rate_command(&error, &state->tilt[axis], target, s);
            fdsc_tilt_step(&error, &state->tilt[axis], command, dt, s);
            if (error.text != NULL) {
                return fdsc_message_format(message, message_size, "%s", error.text);
            }
        }
    } else {
        if (state->time >= state->next_plan - 1e-9 * fdsc_python_max(1.0, state->time)) {
            replan(&error, core, state, forces, rates, preview);
            if (error.text != NULL) {
                return fdsc_message_format(message, message_size, "%s", error.text);
            }
            state->next_plan = state->next_plan + core->planner.weights.period;
        }
        for (axis = 0; axis < 2; axis++) {
            advance_axis(&error, core, m, state, axis, forces[axis], rates[axis], dt);
            if (error.text != NULL) {
                return fdsc_message_format(message, message_size, "%s", error.text);
            }
        }
    }
    memcpy(state->last_inputs, u, sizeof u);
    state->time = state->time + dt;
    compose(&error, core, state, dt, limited);
    if (error.text != NULL) {
        return fdsc_message_format(message, message_size, "%s", error.text);
    }
    return 0;
}
