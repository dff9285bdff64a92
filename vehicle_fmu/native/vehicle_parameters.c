#include "fdsc_fp.h"

#define _POSIX_C_SOURCE 200809L

#include "vehicle_parameters.h"

#include <math.h>
#include <stddef.h>

#include "fdsc_message.h"
#include "vehicle_defaults.h"

/* ------------------------------------------------------------------------------------------ tables */

static const char *const VEHICLE_NAMES[FDSC_VEHICLE_PARAMETER_COUNT] = {
    "m",           "I_z",          "l_f",         "l_r",        "h_cg",           "width",          "length",
    "C_f",         "C_r",          "mu",          "roll_at_1g", "roll_frequency", "roll_damping",   "pitch_at_1g",
    "pitch_frequency", "pitch_damping", "head_x", "head_y",     "head_z",         "g"};
static const char *const VEHICLE_UNITS[FDSC_VEHICLE_PARAMETER_COUNT] = {
    "kg", "kg.m2", "m", "m", "m", "m", "m", "N/rad", "N/rad", "1", "rad", "Hz", "1", "rad", "Hz", "1",
    "m",  "m",     "m", "m/s2"};
/* the positive and non-negative tuples of VehicleParameters.__post_init__, in their order */
static const int VEHICLE_POSITIVE[] = {0, 1, 2, 3, 5, 6, 7, 8, 9, 11, 14, 12, 15, 19};
static const int VEHICLE_NON_NEGATIVE[] = {4, 10, 13};

static const char *const DRIVER_NAMES[FDSC_DRIVER_SETTING_COUNT] = {
    "lookahead_distance", "lookahead_gain", "feedforward_lead", "lane_margin",
    "steering_lag",       "steering_max",   "speed_gain"};
static const char *const DRIVER_UNITS[FDSC_DRIVER_SETTING_COUNT] = {"m", "rad/m", "s", "m", "s", "rad", "1/s"};
static const int DRIVER_POSITIVE[] = {0, 4, 5, 6};
static const int DRIVER_NON_NEGATIVE[] = {1, 2, 3};

static const char *const MANOEUVRE_NAMES[FDSC_MANOEUVRE_REAL_SETTING_COUNT] = {
    "speed", "start_time", "lane_offset", "brake_deceleration", "brake_ramp_time", "sine_amplitude",
    "sine_frequency"};
static const char *const MANOEUVRE_UNITS[FDSC_MANOEUVRE_REAL_SETTING_COUNT] = {"m/s", "s",   "m", "m/s2",
                                                                              "s",   "rad", "Hz"};
static const int MANOEUVRE_POSITIVE[] = {0, 3, 4, 6};
static const int MANOEUVRE_NON_NEGATIVE[] = {1, 2, 5};

#define COUNT(array) ((int)(sizeof(array) / sizeof((array)[0])))

/* ------------------------------------------------------------------------------------------ defaults */

void fdsc_vehicle_parameters_defaults(FdscVehicleParameters *p) {
    static const FdscVehicleParameters DEFAULTS = FDSC_VEHICLE_PARAMETERS_DEFAULTS;
    *p = DEFAULTS;
}

void fdsc_driver_settings_defaults(FdscDriverSettings *d) {
    static const FdscDriverSettings DEFAULTS = FDSC_DRIVER_SETTINGS_DEFAULTS;
    *d = DEFAULTS;
}

void fdsc_manoeuvre_settings_defaults(FdscManoeuvreSettings *s) {
    static const FdscManoeuvreSettings DEFAULTS = FDSC_MANOEUVRE_SETTINGS_DEFAULTS;
    *s = DEFAULTS;
}

double fdsc_integration_default_step(void) {
    return 1e-3;
}

/* ------------------------------------------------------------------------------------------ access */

const char *fdsc_vehicle_parameter_name(int index) {
    return index >= 0 && index < FDSC_VEHICLE_PARAMETER_COUNT ? VEHICLE_NAMES[index] : NULL;
}

double *fdsc_vehicle_parameter(FdscVehicleParameters *p, int index) {
    double *fields[FDSC_VEHICLE_PARAMETER_COUNT];
    if (index < 0 || index >= FDSC_VEHICLE_PARAMETER_COUNT) {
        return NULL;
    }
    fields[0] = &p->m;
    fields[1] = &p->I_z;
    fields[2] = &p->l_f;
    fields[3] = &p->l_r;
    fields[4] = &p->h_cg;
    fields[5] = &p->width;
    fields[6] = &p->length;
    fields[7] = &p->C_f;
    fields[8] = &p->C_r;
    fields[9] = &p->mu;
    fields[10] = &p->roll_at_1g;
    fields[11] = &p->roll_frequency;
    fields[12] = &p->roll_damping;
    fields[13] = &p->pitch_at_1g;
    fields[14] = &p->pitch_frequency;
    fields[15] = &p->pitch_damping;
    fields[16] = &p->head_x;
    fields[17] = &p->head_y;
    fields[18] = &p->head_z;
    fields[19] = &p->g;
    return fields[index];
}

const char *fdsc_driver_setting_name(int index) {
    return index >= 0 && index < FDSC_DRIVER_SETTING_COUNT ? DRIVER_NAMES[index] : NULL;
}

double *fdsc_driver_setting(FdscDriverSettings *d, int index) {
    switch (index) {
    case 0:
        return &d->lookahead_distance;
    case 1:
        return &d->lookahead_gain;
    case 2:
        return &d->feedforward_lead;
    case 3:
        return &d->lane_margin;
    case 4:
        return &d->steering_lag;
    case 5:
        return &d->steering_max;
    case 6:
        return &d->speed_gain;
    default:
        return NULL;
    }
}

const char *fdsc_manoeuvre_setting_name(int index) {
    return index >= 0 && index < FDSC_MANOEUVRE_REAL_SETTING_COUNT ? MANOEUVRE_NAMES[index] : NULL;
}

double *fdsc_manoeuvre_setting(FdscManoeuvreSettings *s, int index) {
    switch (index) {
    case 0:
        return &s->speed;
    case 1:
        return &s->start_time;
    case 2:
        return &s->lane_offset;
    case 3:
        return &s->brake_deceleration;
    case 4:
        return &s->brake_ramp_time;
    case 5:
        return &s->sine_amplitude;
    case 6:
        return &s->sine_frequency;
    default:
        return NULL;
    }
}

/* ------------------------------------------------------------------------------------------ checks */

/* _check_fields: every value finite, then the positive fields > 0, then the non-negative ones >= 0. */
static int check_fields(const double *values, const char *const *names, const char *const *units, int count,
                        const int *positive, int positive_count, const int *non_negative,
                        int non_negative_count, char *message, size_t message_size) {
    char repr[FDSC_REPR_SIZE];
    int i;
    for (i = 0; i < count; i++) {
        if (!isfinite(values[i])) {
            return fdsc_message_format(message, message_size, "%s must be a finite number, got %s", names[i],
                                       fdsc_message_repr(values[i], repr));
        }
    }
    for (i = 0; i < positive_count; i++) {
        const int k = positive[i];
        if (values[k] <= 0.0) {
            return fdsc_message_format(message, message_size, "%s must be > 0 %s, got %s", names[k], units[k],
                                       fdsc_message_repr(values[k], repr));
        }
    }
    for (i = 0; i < non_negative_count; i++) {
        const int k = non_negative[i];
        if (values[k] < 0.0) {
            return fdsc_message_format(message, message_size, "%s must be >= 0 %s, got %s", names[k], units[k],
                                       fdsc_message_repr(values[k], repr));
        }
    }
    return 0;
}

int fdsc_vehicle_parameters_validate(const FdscVehicleParameters *parameters, char *message,
                                     size_t message_size) {
    FdscVehicleParameters copy = *parameters;
    double values[FDSC_VEHICLE_PARAMETER_COUNT];
    char repr[FDSC_REPR_SIZE];
    int i;
    for (i = 0; i < FDSC_VEHICLE_PARAMETER_COUNT; i++) {
        values[i] = *fdsc_vehicle_parameter(&copy, i);
    }
    if (check_fields(values, VEHICLE_NAMES, VEHICLE_UNITS, FDSC_VEHICLE_PARAMETER_COUNT, VEHICLE_POSITIVE,
                     COUNT(VEHICLE_POSITIVE), VEHICLE_NON_NEGATIVE, COUNT(VEHICLE_NON_NEGATIVE), message,
                     message_size)
        != 0) {
        return 1;
    }
    for (i = 16; i <= 18; i++) { /* head_x, head_y, head_z */
        if (fabs(values[i]) > 5.0) {
            return fdsc_message_format(message, message_size, "%s must lie within 5 m of the CG, got %s",
                                       VEHICLE_NAMES[i], fdsc_message_repr(values[i], repr));
        }
    }
    return 0;
}

int fdsc_driver_settings_validate(const FdscDriverSettings *driver, char *message, size_t message_size) {
    FdscDriverSettings copy = *driver;
    double values[FDSC_DRIVER_SETTING_COUNT];
    char repr[FDSC_REPR_SIZE];
    int i;
    for (i = 0; i < FDSC_DRIVER_SETTING_COUNT; i++) {
        values[i] = *fdsc_driver_setting(&copy, i);
    }
    if (check_fields(values, DRIVER_NAMES, DRIVER_UNITS, FDSC_DRIVER_SETTING_COUNT, DRIVER_POSITIVE,
                     COUNT(DRIVER_POSITIVE), DRIVER_NON_NEGATIVE, COUNT(DRIVER_NON_NEGATIVE), message,
                     message_size)
        != 0) {
        return 1;
    }
    if (driver->lane_margin > 1.0) {
        return fdsc_message_format(message, message_size, "lane_margin must be <= 1 m, got %s",
                                   fdsc_message_repr(driver->lane_margin, repr));
    }
    return 0;
}

int fdsc_manoeuvre_settings_validate(const FdscManoeuvreSettings *settings, const char *table_file,
                                     char *message, size_t message_size) {
    FdscManoeuvreSettings copy = *settings;
    double values[FDSC_MANOEUVRE_REAL_SETTING_COUNT];
    char r1[FDSC_REPR_SIZE];
    char g1[FDSC_MESSAGE_G_SIZE];
    int i;
    if (settings->manoeuvre < FDSC_MANOEUVRE_LANE_CHANGE || settings->manoeuvre > FDSC_MANOEUVRE_TABLE) {
        return fdsc_message_format(message, message_size,
                                   "manoeuvre must be 0 (ISO 3888-1 lane change), 1 (braking), 2 (sine steer) "
                                   "or 3 (CSV table), got %d",
                                   settings->manoeuvre);
    }
    for (i = 0; i < FDSC_MANOEUVRE_REAL_SETTING_COUNT; i++) {
        values[i] = *fdsc_manoeuvre_setting(&copy, i);
    }
    if (check_fields(values, MANOEUVRE_NAMES, MANOEUVRE_UNITS, FDSC_MANOEUVRE_REAL_SETTING_COUNT,
                     MANOEUVRE_POSITIVE, COUNT(MANOEUVRE_POSITIVE), MANOEUVRE_NON_NEGATIVE,
                     COUNT(MANOEUVRE_NON_NEGATIVE), message, message_size)
        != 0) {
        return 1;
    }
    if (settings->sine_periods < 1 || settings->sine_periods > 1000) {
        return fdsc_message_format(message, message_size, "sine_periods must be an integer in [1, 1000], got %d",
                                   settings->sine_periods);
    }
    if (settings->speed > 70.0) {
        return fdsc_message_format(message, message_size, "speed must be <= 70 m/s, got %s",
                                   fdsc_message_repr(settings->speed, r1));
    }
    if (settings->sine_amplitude > 0.5) {
        return fdsc_message_format(message, message_size, "sine_amplitude must be <= 0.5 rad, got %s",
                                   fdsc_message_repr(settings->sine_amplitude, r1));
    }
    if (settings->manoeuvre == FDSC_MANOEUVRE_BRAKING
        && settings->speed / settings->brake_deceleration < settings->brake_ramp_time) {
        return fdsc_message_format(
            message, message_size,
            "brake_ramp_time = %s s is longer than the stop takes (speed / brake_deceleration = %s s)",
            fdsc_message_repr(settings->brake_ramp_time, r1),
            fdsc_message_g(settings->speed / settings->brake_deceleration, 6, g1));
    }
    if (settings->manoeuvre == FDSC_MANOEUVRE_TABLE && fdsc_message_is_blank(table_file == NULL ? "" : table_file)) {
        return fdsc_message_format(message, message_size,
                                   "table_file must name a CSV file when manoeuvre = 3, got ''");
    }
    return 0;
}

int fdsc_integration_validate(double internal_step, char *message, size_t message_size) {
    char r1[FDSC_REPR_SIZE];
    char r2[FDSC_REPR_SIZE];
    char r3[FDSC_REPR_SIZE];
    if (!isfinite(internal_step)) {
        return fdsc_message_format(message, message_size, "internal_step must be a finite number, got %s",
                                   fdsc_message_repr(internal_step, r1));
    }
    if (!(FDSC_VEHICLE_MIN_STEP <= internal_step && internal_step <= FDSC_VEHICLE_MAX_STEP)) {
        return fdsc_message_format(message, message_size, "internal_step must lie in [%s, %s] s, got %s",
                                   fdsc_message_repr(FDSC_VEHICLE_MIN_STEP, r1),
                                   fdsc_message_repr(FDSC_VEHICLE_MAX_STEP, r2),
                                   fdsc_message_repr(internal_step, r3));
    }
    return 0;
}
