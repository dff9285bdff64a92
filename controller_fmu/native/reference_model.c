/* FMI adapter of the native MotionReference FMU: the twin of controller_fmu/motion_reference_fmu.py over
 * the C core reference.{c,h}. Outputs the reference pose and its rates at the FMU's time; counts (and logs
 * a warning on entering) samples whose legs fall outside the stroke. The CSV table of profile 2 is
 * immutable and kept outside the FMU state (instance->resources); a state set in step mode reloads it.
 */
#include "fdsc_fp.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "csv_table.h"
#include "fdsc_instance.h"
#include "reference.h"

/* The model state (no pointers). */
typedef struct {
    FdscReferenceSettings settings;
    FdscRobot geometry;
    FdscReferenceState bookkeeping;
} ReferenceModelState;

static const uint32_t OUTPUT_VRS[8] = {vr_pz_ref,  vr_alpha_ref,  vr_beta_ref,  vr_gamma_ref,
                                       vr_dpz_ref, vr_dalpha_ref, vr_dbeta_ref, vr_dgamma_ref};

size_t fdsc_model_state_size(void) { return sizeof(ReferenceModelState); }

/* fdsc_model_release, table_of and load_table over instance->resources (an FdscCsvResource). */
FDSC_CSV_TABLE_ADAPTER(FdscReferenceTable, fdsc_reference_table_load, fdsc_reference_table_destroy, vr_table_file)

/* MotionReference._publish(t): the pose, published all or none, then the stroke bookkeeping. */
static int publish(FdscInstance *instance, ReferenceModelState *s, double t, char *message, size_t message_size) {
    char warning[FDSC_REFERENCE_MESSAGE_SIZE];
    double pose[8];
    if (fdsc_reference_pose(&s->settings, table_of(instance), t, pose, message, message_size) ||
        fdsc_publish(instance, OUTPUT_VRS, pose, 8, message, message_size) ||
        fdsc_reference_sample(&s->settings, &s->geometry, table_of(instance), &s->bookkeeping, t, pose, warning,
                              sizeof warning, message, message_size)) {
        return 1;
    }
    if (warning[0]) {
        fdsc_log(instance, FDSC_WARNING, "%s", warning);
    }
    FDSC_INTEGER_VALUE(instance, vr_workspace_violations) = s->bookkeeping.violations;
    return 0;
}

int fdsc_model_initialize(FdscInstance *instance, void *state, char *message, size_t message_size) {
    ReferenceModelState *s = (ReferenceModelState *)state;
    const char *names[4] = {"a", "l0", "l_min", "l_max"};
    const uint32_t geometry_vrs[4] = {vr_a, vr_l0, vr_l_min, vr_l_max};
    int i;
    fdsc_reference_settings_defaults(&s->settings);
    if (fdsc_refuse_new_parameters(instance, vr_l_max, message, message_size)) {
        return 1; /* written for the table up to l_max: later parameters are not in this core yet */
    }
    s->settings.profile = FDSC_INTEGER_VALUE(instance, vr_profile);
    for (i = 0; i < FDSC_REFERENCE_REAL_SETTINGS; i++) { /* the Real settings, in the dataclass order */
        uint32_t vr = vr_pz_amplitude + (uint32_t)i;
        if (strcmp(fdsc_variables[vr].name, fdsc_reference_setting_name(i)) != 0) {
            snprintf(message, message_size, "parameter %s is not where the core expects %s", fdsc_variables[vr].name,
                     fdsc_reference_setting_name(i));
            return 1;
        }
        *fdsc_reference_setting(&s->settings, i) = FDSC_REAL_VALUE(instance, vr);
    }
    if (fdsc_reference_settings_validate(&s->settings, FDSC_STRING_VALUE(instance, vr_table_file), message,
                                         message_size)) {
        return 1;
    }
    fdsc_robot_defaults(&s->geometry); /* PlatformParameters(a, l0, l_min, l_max), the rest at defaults */
    for (i = 0; i < 4; i++) {
        *fdsc_robot_field(&s->geometry, i) = FDSC_REAL_VALUE(instance, geometry_vrs[i]);
        if (strcmp(fdsc_robot_field_name(i), names[i]) != 0) {
            snprintf(message, message_size, "robot field %d is %s, not %s", i, fdsc_robot_field_name(i), names[i]);
            return 1;
        }
    }
    if (fdsc_robot_validate(&s->geometry, message, message_size)) {
        return 1;
    }
    fdsc_model_release(instance);
    if (s->settings.profile == FDSC_PROFILE_TABLE && load_table(instance, 0, message, message_size)) {
        return 1;
    }
    fdsc_reference_state_reset(&s->bookkeeping);
    return publish(instance, s, instance->time, message, message_size);
}

/* No inputs. */
FDSC_MODEL_WITHOUT_FEEDTHROUGH

int fdsc_model_step(FdscInstance *instance, void *state, double t, double dt, char *message, size_t message_size) {
    return publish(instance, (ReferenceModelState *)state, t + dt, message, message_size);
}

int fdsc_model_restore(FdscInstance *instance, void *state, char *message, size_t message_size) {
    ReferenceModelState *s = (ReferenceModelState *)state;
    if (s->settings.profile != FDSC_PROFILE_TABLE) {
        return 0;
    }
    return load_table(instance, 1, message, message_size);
}
