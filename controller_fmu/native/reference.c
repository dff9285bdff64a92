#include "fdsc_fp.h"

#define _POSIX_C_SOURCE 200809L

#include "reference.h"

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "controller_defaults.h"
#include "csv_table.h"
#include "fdsc_message.h"
#include "kinematics.h"

/* math.pi */
#define FDSC_PI 3.141592653589793

static const char *const HEADER[5] = {"time", "pz", "alpha", "beta", "gamma"};

/* ------------------------------------------------------------------------------------------ settings */

static const char *const SETTING_NAMES[FDSC_REFERENCE_REAL_SETTINGS] = {
    "pz_amplitude", "alpha_amplitude", "beta_amplitude", "gamma_amplitude",
    "pz_frequency", "alpha_frequency", "beta_frequency", "gamma_frequency",
    "ramp_time",    "step_period",     "step_transition"};
static const char *const SETTING_UNITS[FDSC_REFERENCE_REAL_SETTINGS] = {"m",  "rad", "rad", "rad", "Hz", "Hz",
                                                                        "Hz", "Hz",  "s",   "s",   "s"};

void fdsc_reference_settings_defaults(FdscReferenceSettings *settings) {
    static const FdscReferenceSettings DEFAULTS = FDSC_REFERENCE_SETTINGS_DEFAULTS;
    *settings = DEFAULTS;
}

const char *fdsc_reference_setting_name(int index) {
    return index >= 0 && index < FDSC_REFERENCE_REAL_SETTINGS ? SETTING_NAMES[index] : NULL;
}

double *fdsc_reference_setting(FdscReferenceSettings *settings, int index) {
    switch (index) {
    case 0:
        return &settings->pz_amplitude;
    case 1:
        return &settings->alpha_amplitude;
    case 2:
        return &settings->beta_amplitude;
    case 3:
        return &settings->gamma_amplitude;
    case 4:
        return &settings->pz_frequency;
    case 5:
        return &settings->alpha_frequency;
    case 6:
        return &settings->beta_frequency;
    case 7:
        return &settings->gamma_frequency;
    case 8:
        return &settings->ramp_time;
    case 9:
        return &settings->step_period;
    case 10:
        return &settings->step_transition;
    default:
        return NULL;
    }
}

int fdsc_reference_settings_validate(const FdscReferenceSettings *settings, const char *table_file,
                                     char *message, size_t message_size) {
    FdscReferenceSettings copy = *settings;
    char r1[FDSC_REPR_SIZE];
    char r2[FDSC_REPR_SIZE];
    int i;
    if (settings->profile != FDSC_PROFILE_SINUSOIDS && settings->profile != FDSC_PROFILE_STEPS
        && settings->profile != FDSC_PROFILE_TABLE) {
        return fdsc_message_format(message, message_size,
                                   "profile must be 0 (sinusoids), 1 (steps) or 2 (table), got %d",
                                   settings->profile);
    }
    for (i = 0; i < FDSC_REFERENCE_REAL_SETTINGS; i++) {
        double value = *fdsc_reference_setting(&copy, i);
        if (!isfinite(value)) {
            return fdsc_message_format(message, message_size, "%s must be a finite number, got %s",
                                       SETTING_NAMES[i], fdsc_message_repr(value, r1));
        }
    }
    for (i = 4; i <= 8; i++) { /* the frequencies and ramp_time */
        double value = *fdsc_reference_setting(&copy, i);
        if (value < 0.0) {
            return fdsc_message_format(message, message_size, "%s must be >= 0 %s, got %s", SETTING_NAMES[i],
                                       SETTING_UNITS[i], fdsc_message_repr(value, r1));
        }
    }
    for (i = 9; i <= 10; i++) {
        double value = *fdsc_reference_setting(&copy, i);
        if (value <= 0.0) {
            return fdsc_message_format(message, message_size, "%s must be > 0 s, got %s", SETTING_NAMES[i],
                                       fdsc_message_repr(value, r1));
        }
    }
    if (settings->step_transition > settings->step_period) {
        return fdsc_message_format(
            message, message_size, "step_transition must be <= step_period = %s s, got %s",
            fdsc_message_repr(settings->step_period, r1), fdsc_message_repr(settings->step_transition, r2));
    }
    if (settings->profile == FDSC_PROFILE_TABLE
        && fdsc_message_is_blank(table_file == NULL ? "" : table_file)) {
        return fdsc_message_format(message, message_size,
                                   "table_file must name a CSV file when profile = 2, got ''");
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------ profile 0 */

/* math.sin / math.cos: Python raises ValueError("math domain error") for an infinite argument. */
static int python_sin_cos(double x, double *s, double *c, char *message, size_t message_size) {
    if (isinf(x)) {
        return fdsc_message_format(message, message_size, "math domain error");
    }
    *s = sin(x);
    *c = cos(x);
    return 0;
}

static int sinusoids(const FdscReferenceSettings *settings, double t, double pose[8], char *message,
                     size_t message_size) {
    const double amplitudes[4] = {settings->pz_amplitude, settings->alpha_amplitude, settings->beta_amplitude,
                                  settings->gamma_amplitude};
    const double frequencies[4] = {settings->pz_frequency, settings->alpha_frequency,
                                   settings->beta_frequency, settings->gamma_frequency};
    double r;
    double dr;
    double out[8];
    int i;
    if (settings->ramp_time == 0.0) {
        r = 1.0;
        dr = 0.0;
    } else {
        const double s = t / settings->ramp_time;
        const double e = exp(-s * s); /* never raises in Python: the argument is <= 0 */
        r = 1.0 - e;
        dr = 2.0 * s * e / settings->ramp_time;
    }
    for (i = 0; i < 4; i++) {
        const double w = 2.0 * FDSC_PI * frequencies[i];
        double s = 0.0;
        double c = 0.0;
        if (python_sin_cos(w * t, &s, &c, message, message_size) != 0) {
            return 1;
        }
        out[i] = amplitudes[i] * s * r;
        out[4 + i] = amplitudes[i] * (w * c * r + s * dr);
    }
    memcpy(pose, out, sizeof out);
    return 0;
}

/* ------------------------------------------------------------------------------------------ profile 1 */

static const double STEP_LEVELS[4] = {0.0, 1.0, 0.0, -1.0};

static void smoothstep(double u, double *s, double *ds) {
    double u2;
    if (u <= 0.0) {
        *s = 0.0;
        *ds = 0.0;
        return;
    }
    if (u >= 1.0) {
        *s = 1.0;
        *ds = 0.0;
        return;
    }
    u2 = u * u;
    *s = u2 * u * (10.0 + u * (-15.0 + 6.0 * u));
    *ds = 30.0 * u2 * (1.0 - u) * (1.0 - u);
}

static int steps(const FdscReferenceSettings *settings, double t, double pose[8], char *message,
                 size_t message_size) {
    const double period = settings->step_period;
    const double a[4] = {settings->pz_amplitude, settings->alpha_amplitude, settings->beta_amplitude,
                         settings->gamma_amplitude};
    const double quotient = t / period;
    double k; /* Python's integer k = math.floor(t / period), exact as a double */
    double level;
    double dlevel;
    int i;
    if (isinf(quotient)) {
        return fdsc_message_format(message, message_size, "cannot convert float infinity to integer");
    }
    k = floor(quotient);
    if (k < 1.0) {
        level = 0.0;
        dlevel = 0.0;
    } else {
        const int index = (int)fmod(k, 4.0); /* k % 4, exact; (k - 1) % 4 = (k % 4 + 3) % 4 */
        const double before = STEP_LEVELS[(index + 3) % 4];
        const double after = STEP_LEVELS[index];
        double s;
        double ds;
        smoothstep((t - k * period) / settings->step_transition, &s, &ds);
        level = before + (after - before) * s;
        dlevel = (after - before) * ds / settings->step_transition;
    }
    for (i = 0; i < 4; i++) {
        pose[i] = a[i] * level;
        pose[4 + i] = a[i] * dlevel;
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------ profile 2 */

void fdsc_reference_table_pose(const FdscReferenceTable *table, double t, double pose[8]) {
    const double *times = table->times;
    const size_t n = table->rows;
    size_t i;
    size_t c;
    double h;
    double a;
    double b;
    if (t <= times[0] || t >= times[n - 1]) {
        const size_t end = t <= times[0] ? 0 : n - 1;
        for (c = 0; c < 4; c++) {
            pose[c] = table->values[c][end];
            pose[4 + c] = 0.0;
        }
        return;
    }
    i = fdsc_csv_interval(times, n, t);
    h = times[i + 1] - times[i];
    a = (times[i + 1] - t) / h;
    b = (t - times[i]) / h;
    for (c = 0; c < 4; c++) {
        const double *y = table->values[c];
        const double *m = table->curvatures[c];
        pose[c] =
            a * y[i] + b * y[i + 1] + ((a * a * a - a) * m[i] + (b * b * b - b) * m[i + 1]) * h * h / 6.0;
        pose[4 + c] =
            (y[i + 1] - y[i]) / h + ((1.0 - 3.0 * a * a) * m[i] + (3.0 * b * b - 1.0) * m[i + 1]) * h / 6.0;
    }
}

/* _natural_spline_curvatures: m[n] from the knots t[n] and values y[n], with work[3 n]; fails (as Python's
 * ZeroDivisionError) only if an eliminated pivot is exactly zero. */
static int natural_spline_curvatures(const double *t, const double *y, size_t n, double *m, double *work,
                                     char *message, size_t message_size) {
    double *h = work;
    double *diag = work + n;
    double *rhs = work + 2 * n;
    size_t i;
    for (i = 0; i < n; i++) {
        m[i] = 0.0;
    }
    if (n < 3) {
        return 0;
    }
    for (i = 0; i + 1 < n; i++) {
        h[i] = t[i + 1] - t[i];
    }
    for (i = 0; i < n; i++) {
        diag[i] = 0.0;
        rhs[i] = 0.0;
    }
    for (i = 1; i + 1 < n; i++) {
        diag[i] = 2.0 * (h[i - 1] + h[i]);
        rhs[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1]);
    }
    for (i = 2; i + 1 < n; i++) {
        double w;
        if (diag[i - 1] == 0.0) {
            return fdsc_message_format(message, message_size, "float division by zero");
        }
        w = h[i - 1] / diag[i - 1];
        diag[i] -= w * h[i - 1];
        rhs[i] -= w * rhs[i - 1];
    }
    for (i = n - 2; i >= 1; i--) {
        if (diag[i] == 0.0) {
            return fdsc_message_format(message, message_size, "float division by zero");
        }
        m[i] = i == n - 2 ? rhs[i] / diag[i] : (rhs[i] - h[i] * m[i + 1]) / diag[i];
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------ table file */

static const FdscCsvFormat TABLE_FORMAT = {"reference table", 5, HEADER};

int fdsc_reference_read_table_bytes(const char *path, size_t max_bytes, unsigned char **data, size_t *size,
                                    char *message, size_t message_size) {
    return fdsc_csv_read_bytes(TABLE_FORMAT.kind, path, max_bytes, data, size, message, message_size);
}

void fdsc_reference_table_destroy(FdscReferenceTable *table) {
    fdsc_csv_free_table(table, table != NULL ? table->times : NULL);
}

int fdsc_reference_table_parse(const char *path, const unsigned char *data, size_t size, size_t max_rows,
                               FdscReferenceTable **table, char *message, size_t message_size) {
    double *block = NULL; /* [9][row_count]: times, the 4 columns, their 4 curvatures */
    double *work = NULL;
    size_t row_count = 0;
    size_t i;
    FdscReferenceTable *result = NULL;
    int status = 1;
    if (fdsc_csv_parse_columns(&TABLE_FORMAT, path, data, size, max_rows, 9, &block, &row_count, message,
                               message_size)
        != 0) {
        return 1;
    }
    result = (FdscReferenceTable *)malloc(sizeof *result);
    work = (double *)malloc(3 * row_count * sizeof(double));
    if (result == NULL || work == NULL) {
        fdsc_csv_fail(message, message_size, TABLE_FORMAT.kind, path, 0, "out of memory");
        goto done;
    }
    for (i = 0; i < 4; i++) {
        if (natural_spline_curvatures(block, block + (1 + i) * row_count, row_count,
                                      block + (5 + i) * row_count, work, message, message_size)
            != 0) {
            goto done;
        }
    }
    result->rows = row_count;
    result->times = block;
    for (i = 0; i < 4; i++) {
        result->values[i] = block + (1 + i) * row_count;
        result->curvatures[i] = block + (5 + i) * row_count;
    }
    *table = result;
    result = NULL;
    block = NULL;
    status = 0;
done:
    free(work);
    free(block);
    free(result);
    return status;
}

int fdsc_reference_table_load(const char *path, FdscReferenceTable **table, char *message,
                              size_t message_size) {
    unsigned char *data = NULL;
    size_t size = 0;
    int status;
    if (fdsc_reference_read_table_bytes(path, FDSC_TABLE_MAX_BYTES, &data, &size, message, message_size)
        != 0) {
        return 1;
    }
    status = fdsc_reference_table_parse(path, data, size, FDSC_TABLE_MAX_ROWS, table, message, message_size);
    free(data);
    return status;
}

int fdsc_reference_resolve_table_file(const char *table_file, const char *resources, char *out,
                                      size_t out_size) {
    return fdsc_csv_resolve_file(table_file, resources, out, out_size);
}

/* ------------------------------------------------------------------------------------------ public */

int fdsc_reference_pose(const FdscReferenceSettings *settings, const FdscReferenceTable *table, double t,
                        double pose[8], char *message, size_t message_size) {
    char repr[FDSC_REPR_SIZE];
    if (!isfinite(t)) {
        return fdsc_message_format(message, message_size, "t must be a finite time in s, got %s",
                                   fdsc_message_repr(t, repr));
    }
    if (settings->profile == FDSC_PROFILE_SINUSOIDS) {
        return sinusoids(settings, t, pose, message, message_size);
    }
    if (settings->profile == FDSC_PROFILE_STEPS) {
        return steps(settings, t, pose, message, message_size);
    }
    if (table == NULL) {
        return fdsc_message_format(message, message_size, "profile 2 needs a loaded table");
    }
    fdsc_reference_table_pose(table, t, pose);
    return 0;
}

int fdsc_reference_legs_outside_stroke(const FdscRobot *geometry, const double pose[3], int *outside,
                                       char *message, size_t message_size) {
    static const char *const names[3] = {"pz", "alpha", "beta"};
    char repr[FDSC_REPR_SIZE];
    double legs[3];
    int i;
    for (i = 0; i < 3; i++) {
        if (!isfinite(pose[i])) {
            return fdsc_message_format(message, message_size, "%s must be finite, got %s", names[i],
                                       fdsc_message_repr(pose[i], repr));
        }
    }
    fdsc_inverse_kinematics(geometry->a, geometry->l0, pose[0], pose[1], pose[2], legs);
    *outside = 0;
    for (i = 0; i < 3; i++) {
        if (legs[i] < geometry->l_min || legs[i] > geometry->l_max) {
            *outside = 1;
        }
    }
    return 0;
}

void fdsc_reference_state_reset(FdscReferenceState *state) {
    state->violations = 0;
    state->outside = 0;
}

int fdsc_reference_sample(const FdscReferenceSettings *settings, const FdscRobot *geometry,
                          const FdscReferenceTable *table, FdscReferenceState *state, double t,
                          double pose[8], char *warning, size_t warning_size, char *message,
                          size_t message_size) {
    int outside = 0;
    if (warning != NULL && warning_size > 0) {
        warning[0] = '\0';
    }
    if (fdsc_reference_pose(settings, table, t, pose, message, message_size) != 0) {
        return 1;
    }
    if (fdsc_reference_legs_outside_stroke(geometry, pose, &outside, message, message_size) != 0) {
        return 1;
    }
    if (outside) {
        if (state->violations < INT_MAX) {
            state->violations += 1;
        }
        if (!state->outside && warning != NULL && warning_size > 0) {
            char gt[FDSC_MESSAGE_G_SIZE];
            char gz[FDSC_MESSAGE_G_SIZE];
            char ga[FDSC_MESSAGE_G_SIZE];
            char gb[FDSC_MESSAGE_G_SIZE];
            char r1[FDSC_REPR_SIZE];
            char r2[FDSC_REPR_SIZE];
            fdsc_message_format(
                warning, warning_size,
                "reference pose at t = %s s (pz = %s m, alpha = %s rad, beta = %s rad) puts a leg "
                "outside [%s, %s] m",
                fdsc_message_g(t, 6, gt), fdsc_message_g(pose[0], 4, gz), fdsc_message_g(pose[1], 4, ga),
                fdsc_message_g(pose[2], 4, gb), fdsc_message_repr(geometry->l_min, r1),
                fdsc_message_repr(geometry->l_max, r2));
        }
    }
    state->outside = outside;
    return 0;
}
