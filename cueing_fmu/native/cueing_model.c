/* FMI adapter of the native MotionCueing FMU: the twin of cueing_fmu/motion_cueing_fmu.py over the C core
 * washout.{c,h}. No direct feedthrough: each step advances the filters with the inputs held over it, then
 * publishes the references and the flags. The settings and the cueing state are the model state; the
 * planner of the predictive algorithm and the discretization cache (both functions of the settings and the
 * step size) are kept in instance->resources and rebuilt after a state was set.
 */
#include "fdsc_fp.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fdsc_instance.h"
#include "washout.h"

/* The model state (no pointers). */
typedef struct {
    FdscCueingSettings settings;
    FdscCueingState cueing;
} CueingModelState;

static const char *const INPUTS[6] = {"f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z"};
static const char *const PREVIEW_SIGNALS[4] = {"f_x", "f_y", "omega_x", "omega_y"};
static const char *const OUTPUTS[FDSC_CUEING_OUTPUTS] = {
    "pz_ref",     "alpha_ref", "beta_ref",        "gamma_ref",    "dpz_ref",        "dalpha_ref",
    "dbeta_ref",  "dgamma_ref", "theta_tilt",     "phi_tilt",     "theta_tilt_rate", "phi_tilt_rate"};
static const char *const FLAGS[FDSC_CUEING_FLAGS] = {"input_limited", "tilt_rate_limited",
                                                     "tilt_acceleration_limited", "workspace_limited",
                                                     "yaw_limited"};

size_t fdsc_model_state_size(void) {
    return sizeof(CueingModelState);
}

void fdsc_model_release(FdscInstance *instance) {
    free(instance->resources);
    instance->resources = NULL;
}

/* The core (planner, cache) for these settings, built unless the resources already hold it. */
static FdscCueing *core_for(FdscInstance *instance, const FdscCueingSettings *settings, char *message,
                            size_t message_size) {
    FdscCueing *core = (FdscCueing *)instance->resources;
    if (core && memcmp(&core->settings, settings, sizeof *settings) == 0) {
        return core;
    }
    if (!core) {
        core = (FdscCueing *)malloc(sizeof *core);
        if (!core) {
            snprintf(message, message_size, "out of memory");
            return NULL;
        }
        instance->resources = core;
    }
    if (fdsc_cueing_init(core, settings, message, message_size)) {
        fdsc_model_release(instance);
        return NULL;
    }
    return core;
}

/* The table declares the variables where the adapter expects them (appended variables go at the end). */
static int check_names(char *message, size_t message_size) {
    char name[64];
    uint32_t i;
    for (i = 0; i < 6; i++) {
        if (strcmp(fdsc_variables[vr_f_x + i].name, INPUTS[i]) != 0) {
            snprintf(message, message_size, "input %s is not where the core expects %s", fdsc_variables[vr_f_x + i].name,
                     INPUTS[i]);
            return 1;
        }
    }
    for (i = 0; i < FDSC_CUEING_PREVIEW_SIZE; i++) {
        snprintf(name, sizeof name, "%s_preview_%u", PREVIEW_SIGNALS[i / FDSC_CUEING_PREVIEW_POINTS],
                 (unsigned)(i % FDSC_CUEING_PREVIEW_POINTS + 1));
        if (strcmp(fdsc_variables[vr_f_x_preview_1 + i].name, name) != 0) {
            snprintf(message, message_size, "input %s is not where the core expects %s",
                     fdsc_variables[vr_f_x_preview_1 + i].name, name);
            return 1;
        }
    }
    for (i = 0; i < FDSC_CUEING_OUTPUTS; i++) {
        if (strcmp(fdsc_variables[vr_pz_ref + i].name, OUTPUTS[i]) != 0) {
            snprintf(message, message_size, "output %s is not where the core expects %s",
                     fdsc_variables[vr_pz_ref + i].name, OUTPUTS[i]);
            return 1;
        }
    }
    for (i = 0; i < FDSC_CUEING_FLAGS; i++) {
        if (strcmp(fdsc_variables[vr_input_limited + i].name, FLAGS[i]) != 0) {
            snprintf(message, message_size, "output %s is not where the core expects %s",
                     fdsc_variables[vr_input_limited + i].name, FLAGS[i]);
            return 1;
        }
    }
    for (i = 0; i < FDSC_CUEING_REAL_SETTINGS; i++) {
        if (strcmp(fdsc_variables[vr_g + i].name, fdsc_cueing_setting_name((int)i)) != 0) {
            snprintf(message, message_size, "parameter %s is not where the core expects %s",
                     fdsc_variables[vr_g + i].name, fdsc_cueing_setting_name((int)i));
            return 1;
        }
    }
    return 0;
}

/* MotionCueing._publish: the references, all or none; then the flags. */
static int publish(FdscInstance *instance, const CueingModelState *s, char *message, size_t message_size) {
    uint32_t vrs[FDSC_CUEING_OUTPUTS];
    uint32_t i;
    for (i = 0; i < FDSC_CUEING_OUTPUTS; i++) {
        vrs[i] = vr_pz_ref + i;
    }
    if (fdsc_publish(instance, vrs, s->cueing.outputs, FDSC_CUEING_OUTPUTS, message, message_size)) {
        return 1;
    }
    for (i = 0; i < FDSC_CUEING_FLAGS; i++) {
        FDSC_BOOLEAN_VALUE(instance, vr_input_limited + i) = s->cueing.flags[i] ? 1 : 0;
    }
    return 0;
}

int fdsc_model_initialize(FdscInstance *instance, void *state, char *message, size_t message_size) {
    CueingModelState *s = (CueingModelState *)state;
    int i;
    if (fdsc_refuse_new_parameters(instance, vr_gamma_max, message, message_size)) {
        return 1; /* written for the table up to gamma_max: later parameters are not in this core yet */
    }
    if (check_names(message, message_size)) {
        return 1;
    }
    fdsc_cueing_settings_defaults(&s->settings);
    s->settings.algorithm = FDSC_INTEGER_VALUE(instance, vr_algorithm);
    s->settings.mpc_iterations = FDSC_INTEGER_VALUE(instance, vr_mpc_iterations);
    s->settings.use_preview = FDSC_BOOLEAN_VALUE(instance, vr_use_preview) != 0;
    for (i = 0; i < FDSC_CUEING_REAL_SETTINGS; i++) {
        *fdsc_cueing_setting(&s->settings, i) = FDSC_REAL_VALUE(instance, vr_g + (uint32_t)i);
    }
    if (fdsc_cueing_settings_validate(&s->settings, message, message_size)) {
        return 1;
    }
    if (!core_for(instance, &s->settings, message, message_size)) {
        return 1;
    }
    fdsc_cueing_reset(&s->cueing);
    return publish(instance, s, message, message_size);
}

/* No direct feedthrough. */
FDSC_MODEL_WITHOUT_FEEDTHROUGH

int fdsc_model_step(FdscInstance *instance, void *state, double t, double dt, char *message, size_t message_size) {
    CueingModelState *s = (CueingModelState *)state;
    FdscCueing *core = core_for(instance, &s->settings, message, message_size);
    double inputs[6];
    double preview[FDSC_CUEING_PREVIEW_SIZE];
    uint32_t i;
    (void)t;
    if (!core) {
        return 1;
    }
    for (i = 0; i < 6; i++) {
        inputs[i] = FDSC_REAL_VALUE(instance, vr_f_x + i);
    }
    for (i = 0; i < FDSC_CUEING_PREVIEW_SIZE; i++) {
        preview[i] = FDSC_REAL_VALUE(instance, vr_f_x_preview_1 + i);
    }
    if (fdsc_cueing_step(core, &s->cueing, inputs, preview, dt, message, message_size)) {
        return 1;
    }
    return publish(instance, s, message, message_size);
}

int fdsc_model_restore(FdscInstance *instance, void *state, char *message, size_t message_size) {
    const CueingModelState *s = (const CueingModelState *)state;
    return core_for(instance, &s->settings, message, message_size) ? 0 : 1;
}
