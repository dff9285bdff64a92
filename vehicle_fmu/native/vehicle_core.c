#include "fdsc_fp.h"

#define _POSIX_C_SOURCE 200809L

#include "vehicle_core.h"

#include <math.h>
#include <string.h>

#include "fdsc_message.h"

#define GRID_TOLERANCE 1e-9
#define LOW_SPEED_SIDESLIP 0.5 /* mv_low_speed(): below it the sideslip diagnostic reads 0 [m/s] */

/* PREVIEW_HORIZON = PREVIEW_POINTS * PREVIEW_SPACING, as Python computes it */
static double preview_horizon(void) {
    return (double)FDSC_VEHICLE_PREVIEW_POINTS * FDSC_VEHICLE_PREVIEW_SPACING;
}

/* the sample indices of PREVIEW_SIGNALS */
static const int PREVIEW_INDEX[FDSC_VEHICLE_PREVIEW_SIGNALS] = {FDSC_SAMPLE_F_X, FDSC_SAMPLE_F_Y,
                                                                FDSC_SAMPLE_OMEGA_X, FDSC_SAMPLE_OMEGA_Y};

static int fail_with(const FdscPythonError *error, char *message, size_t message_size) {
    return fdsc_message_format(message, message_size, "%s", error->text);
}

/* ------------------------------------------------------------------------------------------ model */

int fdsc_vehicle_model_init(FdscVehicleModel *model, const FdscVehicleParameters *vehicle,
                            const FdscDriverSettings *driver, const FdscManoeuvreSettings *settings,
                            double internal_step, const FdscSignalTable *table, char *message,
                            size_t message_size) {
    FdscPythonError error = {NULL};
    if (settings->manoeuvre == FDSC_MANOEUVRE_TABLE && table == NULL) {
        return fdsc_message_format(message, message_size, "manoeuvre 3 needs the loaded vehicle table");
    }
    if (fdsc_integration_validate(internal_step, message, message_size) != 0) {
        return 1;
    }
    if (floor(preview_horizon() / internal_step) + 5.0 > (double)FDSC_VEHICLE_BUFFER) {
        return fdsc_message_format(message, message_size,
                                   "internal_step = %g s needs more than the %d samples of the preview buffer",
                                   internal_step, FDSC_VEHICLE_BUFFER);
    }
    memset(model, 0, sizeof *model);
    model->vehicle = *vehicle;
    model->driver = *driver;
    model->settings = *settings;
    model->h = internal_step;
    fdsc_lane_change_course(vehicle->width, settings->speed * settings->start_time, settings->lane_offset,
                            &model->course);
    fdsc_lane_change_path(&model->course, vehicle->width, driver->lane_margin, model->targets);
    model->understeer = fdsc_understeer_gradient(&error, vehicle);
    model->end_time =
        fdsc_manoeuvre_end_time(&error, settings, table != NULL ? table->times[table->rows - 1] : 0.0);
    if (error.text != NULL) {
        return fail_with(&error, message, message_size);
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------ dynamics */

/* _controls(t, y): road-wheel angle command [rad] and longitudinal acceleration demand [m/s2]. */
static void controls(FdscPythonError *error, const FdscVehicleModel *model, double t,
                     const double y[FDSC_VEHICLE_STATE_SIZE], double *delta_command, double *demand) {
    const FdscManoeuvreSettings *s = &model->settings;
    const double keep = model->driver.speed_gain * (s->speed - y[3]);
    double ahead[3] = {0.0, 0.0, 0.0};
    double here[3] = {0.0, 0.0, 0.0};
    if (s->manoeuvre == FDSC_MANOEUVRE_SINE_STEER) {
        *delta_command = fdsc_sine_steer(error, s, t);
        *demand = keep;
        return;
    }
    if (s->manoeuvre == FDSC_MANOEUVRE_LANE_CHANGE) {
        const double lead = model->driver.feedforward_lead * (y[3] > 0.0 ? y[3] : 0.0);
        fdsc_path_point(error, &model->course, model->targets, y[0] + lead, ahead);
        fdsc_path_point(error, &model->course, model->targets, y[0], here);
        *demand = keep;
    } else {
        double braking = 0.0;
        *demand = fdsc_braking_demand(error, s, t, &braking) ? braking : keep;
    }
    *delta_command = fdsc_path_steering(error, &model->vehicle, &model->driver, y, model->understeer, ahead, here);
}

static void rhs(FdscPythonError *error, const FdscVehicleModel *model, double t,
                const double y[FDSC_VEHICLE_STATE_SIZE], double dy[FDSC_VEHICLE_STATE_SIZE]) {
    double delta_command = 0.0;
    double demand = 0.0;
    controls(error, model, t, y, &delta_command, &demand);
    fdsc_vehicle_derivative(error, &model->vehicle, y, delta_command, demand, model->driver.steering_lag, dy);
}

/* _rk4(t, y, h) */
static void rk4(FdscPythonError *error, const FdscVehicleModel *model, double t,
                const double y[FDSC_VEHICLE_STATE_SIZE], double h, double out[FDSC_VEHICLE_STATE_SIZE]) {
    double k1[FDSC_VEHICLE_STATE_SIZE];
    double k2[FDSC_VEHICLE_STATE_SIZE];
    double k3[FDSC_VEHICLE_STATE_SIZE];
    double k4[FDSC_VEHICLE_STATE_SIZE];
    double stage[FDSC_VEHICLE_STATE_SIZE];
    const double sixth = h / 6.0;
    int i;
    rhs(error, model, t, y, k1);
    for (i = 0; i < FDSC_VEHICLE_STATE_SIZE; i++) {
        stage[i] = y[i] + 0.5 * h * k1[i];
    }
    rhs(error, model, t + 0.5 * h, stage, k2);
    for (i = 0; i < FDSC_VEHICLE_STATE_SIZE; i++) {
        stage[i] = y[i] + 0.5 * h * k2[i];
    }
    rhs(error, model, t + 0.5 * h, stage, k3);
    for (i = 0; i < FDSC_VEHICLE_STATE_SIZE; i++) {
        stage[i] = y[i] + h * k3[i];
    }
    rhs(error, model, t + h, stage, k4);
    for (i = 0; i < FDSC_VEHICLE_STATE_SIZE; i++) {
        out[i] = y[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

static double phase(const FdscVehicleModel *model, double t) {
    if (t < model->settings.start_time) {
        return 0.0;
    }
    return t < model->end_time ? 1.0 : 2.0;
}

/* _sample(t, run.y): one output sample. full = 0 (the lead) leaves out what only the outputs at the FMU's time
 * need (the lateral offset, the cone test and its count); the previewed signals are the same. */
static void sample(FdscPythonError *error, const FdscVehicleModel *model, const FdscSignalTable *table,
                   FdscVehicleRun *run, double t, int full, double out[FDSC_VEHICLE_SAMPLE_SIZE]) {
    const FdscVehicleParameters *p = &model->vehicle;
    const double *y = run->y;
    double delta_command = 0.0;
    double demand = 0.0;
    double dy[FDSC_VEHICLE_STATE_SIZE];
    FdscAxleForces forces;
    double a_x;
    double head[6];
    double offset = 0.0;
    int i;
    if (model->settings.manoeuvre == FDSC_MANOEUVRE_TABLE) {
        fdsc_signal_table_signals(table, t, head);
        for (i = 0; i < 6; i++) {
            out[i] = head[i];
        }
        for (i = 6; i < FDSC_VEHICLE_SAMPLE_SIZE - 2; i++) {
            out[i] = 0.0;
        }
        out[FDSC_SAMPLE_MANOEUVRE_PHASE] = phase(model, t);
        out[FDSC_SAMPLE_CONE_HITS] = 0.0;
        return;
    }
    controls(error, model, t, y, &delta_command, &demand);
    fdsc_vehicle_derivative(error, p, y, delta_command, demand, model->driver.steering_lag, dy);
    fdsc_axle_forces(error, p, y, demand, &forces);
    a_x = forces.a_x;
    if (y[3] <= 0.0 && a_x <= 0.0) {
        a_x = 0.0;
    }
    fdsc_head_signals(error, p, y, dy, a_x, forces.a_y, head);
    if (model->settings.manoeuvre == FDSC_MANOEUVRE_LANE_CHANGE) {
        if (full) {
            double corners[4][2];
            int outside;
            offset = y[1] - fdsc_centre_line(error, &model->course, y[0]);
            fdsc_body_corners(error, p, y[0], y[1], y[2], corners);
            outside = fdsc_outside_lanes(&model->course, (const double(*)[2])corners);
            if (outside && !run->outside) {
                run->cone_hits += 1;
            }
            run->outside = outside;
        }
    } else {
        offset = y[1];
    }
    for (i = 0; i < 6; i++) {
        out[i] = head[i];
    }
    out[6] = sqrt(y[3] * y[3] + y[4] * y[4]);
    out[7] = y[5];
    out[8] = y[0];
    out[9] = y[1];
    out[10] = y[2];
    out[11] = offset;
    out[12] = y[6];
    out[13] = a_x;
    out[14] = forces.a_y;
    out[15] = y[7];
    out[16] = y[9];
    out[17] = y[3] > LOW_SPEED_SIDESLIP ? atan2(y[4], y[3]) : 0.0;
    out[FDSC_SAMPLE_MANOEUVRE_PHASE] = phase(model, t);
    out[FDSC_SAMPLE_CONE_HITS] = (double)run->cone_hits;
}

/* One grid step of a run: the RK4 step from k to k + 1 (none for the table), then the sample at k + 1.
 * check: refuse a state that is not finite, with Python's message (the lead checks; the lag replays
 * states the lead checked). Returns 0, or 1 with the message. */
static int run_step(FdscPythonError *error, const FdscVehicleModel *model, const FdscSignalTable *table,
                    FdscVehicleRun *run, int full, int check, double out[FDSC_VEHICLE_SAMPLE_SIZE], char *message,
                    size_t message_size) {
    const double h = model->h;
    const double t = (double)run->k * h;
    if (model->settings.manoeuvre != FDSC_MANOEUVRE_TABLE) {
        double y[FDSC_VEHICLE_STATE_SIZE];
        int i;
        rk4(error, model, t, run->y, h, y);
        if (error->text != NULL) {
            return fail_with(error, message, message_size);
        }
        for (i = 0; check && i < FDSC_VEHICLE_STATE_SIZE; i++) {
            if (!isfinite(y[i])) {
                char repr[FDSC_REPR_SIZE];
                char g[FDSC_MESSAGE_G_SIZE];
                return fdsc_message_format(message, message_size, "the vehicle state became %s at t = %s s",
                                           fdsc_message_repr(y[i], repr), fdsc_message_g(t, 6, g));
            }
        }
        memcpy(run->y, y, sizeof y);
    }
    run->k += 1;
    sample(error, model, table, run, (double)run->k * h, full, out);
    if (error->text != NULL) {
        return fail_with(error, message, message_size);
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------ buffer */

static void buffer_push(FdscVehicleState *state, const double values[FDSC_VEHICLE_SAMPLE_SIZE]) {
    double *slot = state->buffer[(state->head + state->count) % FDSC_VEHICLE_BUFFER];
    int i;
    for (i = 0; i < FDSC_VEHICLE_PREVIEW_SIGNALS; i++) {
        slot[i] = values[PREVIEW_INDEX[i]];
    }
    state->count += 1;
}

static void buffer_drop(FdscVehicleState *state, int64_t drop) {
    state->first += drop;
    if (drop >= state->count) { /* del samples[:drop] */
        state->head = 0;
        state->count = 0;
    } else {
        state->head = (int32_t)((state->head + drop) % FDSC_VEHICLE_BUFFER);
        state->count -= (int32_t)drop;
    }
}

/* The buffered signals of grid index j, or NULL outside [first, first + count). */
static const double *buffer_at(const FdscVehicleState *state, int64_t j) {
    const int64_t offset = j - state->first;
    if (offset < 0 || offset >= state->count) {
        return NULL;
    }
    return state->buffer[(state->head + offset) % FDSC_VEHICLE_BUFFER];
}

/* _fill(t_end): simulate the lead up to t_end, buffering one sample per step; with keep_from >= 0 samples
 * below keep_from (which advance() drops afterwards) may make room in a full ring. */
static int fill(const FdscVehicleModel *model, const FdscSignalTable *table, FdscVehicleState *state, double t_end,
                int64_t keep_from, char *message, size_t message_size) {
    const double h = model->h;
    FdscPythonError error = {NULL};
    double out[FDSC_VEHICLE_SAMPLE_SIZE];
    while ((double)state->lead.k * h < t_end - GRID_TOLERANCE * h) {
        if (run_step(&error, model, table, &state->lead, 0, 1, out, message, message_size) != 0) {
            return 1;
        }
        if (state->count == FDSC_VEHICLE_BUFFER) {
            if (keep_from < 0 || state->first >= keep_from) {
                return fdsc_message_format(message, message_size,
                                           "the preview buffer of %d samples is full at t = %g s",
                                           FDSC_VEHICLE_BUFFER, (double)state->lead.k * h);
            }
            buffer_drop(state, 1);
        }
        buffer_push(state, out);
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------ grid */

/* Where sample_at(t) reads: exact grid index (*exact = 1, index *i) or between *i and *i + 1 at weight *w. */
static void grid_position(FdscPythonError *error, double h, double t, int *exact, int64_t *i, double *w) {
    const double u = t / h;
    const int64_t nearest = fdsc_python_round(error, u);
    if (error->text != NULL) {
        *exact = 1;
        *i = 0;
        *w = 0.0;
        return;
    }
    if (fabs(u - (double)nearest) <= GRID_TOLERANCE * (u < 1.0 ? 1.0 : u)) {
        *exact = 1;
        *i = nearest;
        *w = 0.0;
        return;
    }
    *exact = 0;
    *i = fdsc_python_floor(error, u);
    *w = u - (double)*i;
}

/* Replay the lag up to grid index target. */
static int lag_to(const FdscVehicleModel *model, const FdscSignalTable *table, FdscVehicleState *state,
                  int64_t target, char *message, size_t message_size) {
    FdscPythonError error = {NULL};
    while (state->lag.k < target) {
        memcpy(state->lag_samples[0], state->lag_samples[1], sizeof state->lag_samples[1]);
        if (run_step(&error, model, table, &state->lag, 1, 0, state->lag_samples[1], message, message_size) != 0) {
            return 1;
        }
    }
    return 0;
}

/* The lag at the grid points sample_at(now) reads. */
static int lag_to_now(const FdscVehicleModel *model, const FdscSignalTable *table, FdscVehicleState *state,
                      char *message, size_t message_size) {
    FdscPythonError error = {NULL};
    int exact;
    int64_t i;
    double w;
    grid_position(&error, model->h, state->now, &exact, &i, &w);
    if (error.text != NULL) {
        return fail_with(&error, message, message_size);
    }
    return lag_to(model, table, state, exact ? i : i + 1, message, message_size);
}

/* ------------------------------------------------------------------------------------------ public */

int fdsc_vehicle_reset(const FdscVehicleModel *model, const FdscSignalTable *table, FdscVehicleState *state,
                       char *message, size_t message_size) {
    FdscPythonError error = {NULL};
    double out[FDSC_VEHICLE_SAMPLE_SIZE];
    memset(state, 0, sizeof *state);
    state->lead.y[3] = model->settings.speed;
    state->lead.k = 0;
    state->lag = state->lead;
    if (model->settings.manoeuvre == FDSC_MANOEUVRE_TABLE && table == NULL) {
        return fdsc_message_format(message, message_size, "manoeuvre 3 needs the loaded vehicle table");
    }
    sample(&error, model, table, &state->lead, 0.0, 0, out);
    sample(&error, model, table, &state->lag, 0.0, 1, state->lag_samples[1]);
    if (error.text != NULL) {
        return fail_with(&error, message, message_size);
    }
    state->first = 0;
    state->head = 0;
    state->count = 0;
    buffer_push(state, out);
    state->now = 0.0;
    return fill(model, table, state, preview_horizon(), -1, message, message_size);
}

int fdsc_vehicle_advance(const FdscVehicleModel *model, const FdscSignalTable *table, FdscVehicleState *state,
                         double t_new, char *message, size_t message_size) {
    FdscPythonError error = {NULL};
    int64_t keep_from;
    if (t_new < state->now) {
        char r1[FDSC_REPR_SIZE];
        char r2[FDSC_REPR_SIZE];
        return fdsc_message_format(message, message_size, "time must not go back: %s s < %s s",
                                   fdsc_message_repr(t_new, r1), fdsc_message_repr(state->now, r2));
    }
    /* Python fills first and converts afterwards; a NaN fills nothing, an infinity would never end */
    keep_from = fdsc_python_floor(&error, t_new / model->h + GRID_TOLERANCE) - 1;
    if (error.text != NULL) {
        return fail_with(&error, message, message_size);
    }
    if (model->settings.manoeuvre == FDSC_MANOEUVRE_TABLE && table == NULL) {
        return fdsc_message_format(message, message_size, "manoeuvre 3 needs the loaded vehicle table");
    }
    if (fill(model, table, state, t_new + preview_horizon(), keep_from, message, message_size) != 0) {
        return 1;
    }
    state->now = t_new;
    if (keep_from - state->first > 0) {
        buffer_drop(state, keep_from - state->first);
    }
    return lag_to_now(model, table, state, message, message_size);
}

/* The lag's sample of grid index j. */
static const double *lag_sample(const FdscVehicleState *state, int64_t j) {
    if (j == state->lag.k) {
        return state->lag_samples[1];
    }
    if (j == state->lag.k - 1 && j >= 0) {
        return state->lag_samples[0];
    }
    return NULL;
}

/* The samples a and b around time t on the grid (grid_position), read with at (the lag's or the buffer's),
 * and the weight w of b; exact: t is on the grid, a == b. Python's errors: IndexError "list index out of
 * range" for a sample that is not there, the grid's float errors. */
static int samples_around(const FdscVehicleModel *model, const FdscVehicleState *state, double t,
                          const double *(*at)(const FdscVehicleState *, int64_t), const double **a,
                          const double **b, double *w, int *exact, char *message, size_t message_size) {
    FdscPythonError error = {NULL};
    int64_t i;
    grid_position(&error, model->h, t, exact, &i, w);
    if (error.text != NULL) {
        return fail_with(&error, message, message_size);
    }
    *a = at(state, i);
    *b = *exact ? *a : at(state, i + 1);
    if (*a == NULL || *b == NULL) {
        return fdsc_message_format(message, message_size, "list index out of range");
    }
    return 0;
}

int fdsc_vehicle_signals(const FdscVehicleModel *model, const FdscSignalTable *table, const FdscVehicleState *state,
                         double out[FDSC_VEHICLE_SAMPLE_SIZE], char *message, size_t message_size) {
    int exact = 0;
    double w = 0.0;
    const double *a = NULL;
    const double *b = NULL;
    int c;
    (void)table; /* the lag's samples hold the table's values */
    if (samples_around(model, state, state->now, lag_sample, &a, &b, &w, &exact, message, message_size) != 0) {
        return 1;
    }
    for (c = 0; c < FDSC_VEHICLE_SAMPLE_SIZE; c++) {
        out[c] = exact ? a[c] : a[c] + (b[c] - a[c]) * w;
    }
    out[FDSC_SAMPLE_MANOEUVRE_PHASE] = a[FDSC_SAMPLE_MANOEUVRE_PHASE];
    out[FDSC_SAMPLE_CONE_HITS] = a[FDSC_SAMPLE_CONE_HITS];
    return 0;
}

int fdsc_vehicle_preview(const FdscVehicleModel *model, const FdscSignalTable *table, const FdscVehicleState *state,
                         double preview[FDSC_VEHICLE_PREVIEW_SIZE], char *message, size_t message_size) {
    int k;
    (void)table; /* the buffer holds the table's values */
    for (k = 0; k < FDSC_VEHICLE_PREVIEW_POINTS; k++) {
        const double t = state->now + (double)(k + 1) * FDSC_VEHICLE_PREVIEW_SPACING;
        int exact = 0;
        double w = 0.0;
        const double *a = NULL;
        const double *b = NULL;
        int c;
        if (samples_around(model, state, t, buffer_at, &a, &b, &w, &exact, message, message_size) != 0) {
            return 1;
        }
        for (c = 0; c < FDSC_VEHICLE_PREVIEW_SIGNALS; c++) {
            preview[c * FDSC_VEHICLE_PREVIEW_POINTS + k] = exact ? a[c] : a[c] + (b[c] - a[c]) * w;
        }
    }
    return 0;
}
