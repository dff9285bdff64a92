/* FMI adapter of the native VehicleManoeuvre FMU: the twin of vehicle_fmu/vehicle_manoeuvre_fmu.py over the
 * C core vehicle_core.{c,h}. No inputs; at initialization the settings are validated in the slave's order
 * (vehicle, driver, manoeuvre, integration), the table of manoeuvre 3 is loaded, the simulation runs the
 * first preview horizon; each step advances it to t + dt. Outputs: the sample at the FMU's time (head
 * signals and diagnostics), the preview, the phase and the cone hits. The CSV table is immutable and kept
 * outside the FMU state (instance->resources); a state set in step mode reloads it.
 */
#include "fdsc_fp.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "csv_table.h"
#include "fdsc_instance.h"
#include "vehicle_core.h"

#define REAL_OUTPUT_COUNT (FDSC_VEHICLE_SAMPLE_SIZE - 2 + FDSC_VEHICLE_PREVIEW_SIZE)

/* The model state (no pointers): the model the simulation runs with and the simulation. */
typedef struct {
    FdscVehicleModel model;
    FdscVehicleState simulation;
} VehicleModelState;

/* The Real outputs in the table's order (REAL_OUTPUTS of vehicle_fmu/variables.py) start at vr_f_x: the
 * sample without its last two entries, then the preview. */
static const char *const SAMPLE_OUTPUTS[FDSC_VEHICLE_SAMPLE_SIZE - 2] = {
    "f_x",       "f_y",        "f_z",      "omega_x",        "omega_y",        "omega_z",
    "vehicle_speed", "yaw_rate", "x_position", "y_position", "yaw",          "lateral_offset",
    "steering_angle", "a_x",     "a_y",      "roll",           "pitch",          "sideslip"};
static const char *const PREVIEW_SIGNALS[FDSC_VEHICLE_PREVIEW_SIGNALS] = {"f_x", "f_y", "omega_x", "omega_y"};

size_t fdsc_model_state_size(void) {
    return sizeof(VehicleModelState);
}

/* fdsc_model_release, table_of and load_table over instance->resources (an FdscCsvResource). */
FDSC_CSV_TABLE_ADAPTER(FdscSignalTable, fdsc_signal_table_load, fdsc_signal_table_destroy, vr_table_file)

/* The table declares the fields where the core expects them (appended variables go at the end). */
static int check_names(char *message, size_t message_size) {
    char name[64];
    uint32_t i;
    int k;
    for (i = 0; i < FDSC_VEHICLE_SAMPLE_SIZE - 2; i++) {
        if (strcmp(fdsc_variables[vr_f_x + i].name, SAMPLE_OUTPUTS[i]) != 0) {
            snprintf(message, message_size, "output %s is not where the core expects %s",
                     fdsc_variables[vr_f_x + i].name, SAMPLE_OUTPUTS[i]);
            return 1;
        }
    }
    for (i = 0; i < FDSC_VEHICLE_PREVIEW_SIZE; i++) {
        snprintf(name, sizeof name, "%s_preview_%u", PREVIEW_SIGNALS[i / FDSC_VEHICLE_PREVIEW_POINTS],
                 (unsigned)(i % FDSC_VEHICLE_PREVIEW_POINTS + 1));
        if (strcmp(fdsc_variables[vr_f_x + FDSC_VEHICLE_SAMPLE_SIZE - 2 + i].name, name) != 0) {
            snprintf(message, message_size, "output %s is not where the core expects %s",
                     fdsc_variables[vr_f_x + FDSC_VEHICLE_SAMPLE_SIZE - 2 + i].name, name);
            return 1;
        }
    }
    for (k = 0; k < FDSC_VEHICLE_PARAMETER_COUNT; k++) {
        if (strcmp(fdsc_variables[vr_m + (uint32_t)k].name, fdsc_vehicle_parameter_name(k)) != 0) {
            snprintf(message, message_size, "parameter %s is not where the core expects %s",
                     fdsc_variables[vr_m + (uint32_t)k].name, fdsc_vehicle_parameter_name(k));
            return 1;
        }
    }
    for (k = 0; k < FDSC_DRIVER_SETTING_COUNT; k++) {
        if (strcmp(fdsc_variables[vr_lookahead_distance + (uint32_t)k].name, fdsc_driver_setting_name(k)) != 0) {
            snprintf(message, message_size, "parameter %s is not where the core expects %s",
                     fdsc_variables[vr_lookahead_distance + (uint32_t)k].name, fdsc_driver_setting_name(k));
            return 1;
        }
    }
    for (k = 0; k < FDSC_MANOEUVRE_REAL_SETTING_COUNT; k++) {
        if (strcmp(fdsc_variables[vr_speed + (uint32_t)k].name, fdsc_manoeuvre_setting_name(k)) != 0) {
            snprintf(message, message_size, "parameter %s is not where the core expects %s",
                     fdsc_variables[vr_speed + (uint32_t)k].name, fdsc_manoeuvre_setting_name(k));
            return 1;
        }
    }
    return 0;
}

/* VehicleManoeuvre._publish: sample and preview, all or none; then the phase and the cone hits. */
static int publish(FdscInstance *instance, const VehicleModelState *s, char *message, size_t message_size) {
    double sample[FDSC_VEHICLE_SAMPLE_SIZE];
    double values[REAL_OUTPUT_COUNT];
    uint32_t vrs[REAL_OUTPUT_COUNT];
    const FdscSignalTable *table = table_of(instance);
    uint32_t i;
    if (fdsc_vehicle_signals(&s->model, table, &s->simulation, sample, message, message_size) ||
        fdsc_vehicle_preview(&s->model, table, &s->simulation, values + FDSC_VEHICLE_SAMPLE_SIZE - 2, message,
                             message_size)) {
        return 1;
    }
    memcpy(values, sample, (FDSC_VEHICLE_SAMPLE_SIZE - 2) * sizeof(double));
    for (i = 0; i < REAL_OUTPUT_COUNT; i++) {
        vrs[i] = vr_f_x + i;
    }
    if (fdsc_publish(instance, vrs, values, REAL_OUTPUT_COUNT, message, message_size)) {
        return 1;
    }
    FDSC_INTEGER_VALUE(instance, vr_manoeuvre_phase) = (int32_t)sample[FDSC_SAMPLE_MANOEUVRE_PHASE];
    fdsc_publish_count(instance, vr_cone_hits, sample[FDSC_SAMPLE_CONE_HITS]);
    return 0;
}

int fdsc_model_initialize(FdscInstance *instance, void *state, char *message, size_t message_size) {
    VehicleModelState *s = (VehicleModelState *)state;
    FdscVehicleParameters vehicle;
    FdscDriverSettings driver;
    FdscManoeuvreSettings settings;
    double internal_step;
    int i;
    if (fdsc_refuse_new_parameters(instance, vr_internal_step, message, message_size)) {
        return 1; /* written for the table up to internal_step: later parameters are not in this core yet */
    }
    if (check_names(message, message_size)) {
        return 1;
    }
    for (i = 0; i < FDSC_VEHICLE_PARAMETER_COUNT; i++) {
        *fdsc_vehicle_parameter(&vehicle, i) = FDSC_REAL_VALUE(instance, vr_m + (uint32_t)i);
    }
    for (i = 0; i < FDSC_DRIVER_SETTING_COUNT; i++) {
        *fdsc_driver_setting(&driver, i) = FDSC_REAL_VALUE(instance, vr_lookahead_distance + (uint32_t)i);
    }
    settings.manoeuvre = FDSC_INTEGER_VALUE(instance, vr_manoeuvre);
    for (i = 0; i < FDSC_MANOEUVRE_REAL_SETTING_COUNT; i++) {
        *fdsc_manoeuvre_setting(&settings, i) = FDSC_REAL_VALUE(instance, vr_speed + (uint32_t)i);
    }
    settings.sine_periods = FDSC_INTEGER_VALUE(instance, vr_sine_periods);
    internal_step = FDSC_REAL_VALUE(instance, vr_internal_step);
    if (fdsc_vehicle_parameters_validate(&vehicle, message, message_size) ||
        fdsc_driver_settings_validate(&driver, message, message_size) ||
        fdsc_manoeuvre_settings_validate(&settings, FDSC_STRING_VALUE(instance, vr_table_file), message,
                                         message_size) ||
        fdsc_integration_validate(internal_step, message, message_size)) {
        return 1;
    }
    fdsc_model_release(instance);
    if (settings.manoeuvre == FDSC_MANOEUVRE_TABLE && load_table(instance, 0, message, message_size)) {
        return 1;
    }
    if (fdsc_vehicle_model_init(&s->model, &vehicle, &driver, &settings, internal_step, table_of(instance), message,
                                message_size) ||
        fdsc_vehicle_reset(&s->model, table_of(instance), &s->simulation, message, message_size)) {
        return 1;
    }
    return publish(instance, s, message, message_size);
}

/* No inputs. */
FDSC_MODEL_WITHOUT_FEEDTHROUGH

int fdsc_model_step(FdscInstance *instance, void *state, double t, double dt, char *message, size_t message_size) {
    VehicleModelState *s = (VehicleModelState *)state;
    if (fdsc_vehicle_advance(&s->model, table_of(instance), &s->simulation, t + dt, message, message_size)) {
        return 1;
    }
    return publish(instance, s, message, message_size);
}

int fdsc_model_restore(FdscInstance *instance, void *state, char *message, size_t message_size) {
    const VehicleModelState *s = (const VehicleModelState *)state;
    if (s->model.settings.manoeuvre != FDSC_MANOEUVRE_TABLE) {
        return 0;
    }
    return load_table(instance, 1, message, message_size);
}
