/* FMI adapter of the native Platform4DOF FMU: the twin of plant_fmu/platform4dof_fmu.py over the C core
 * platform.{c,h} (FdscPlatform) and its sensor noise noise.{c,h}. The FMI glue lives in fmu_support/native;
 * this file only maps variables onto the core, in the Python slave's order: parameters and settings
 * validated, the initial legs checked, the noise parameters validated, the simulator set up, then the
 * outputs published all or none (the measured ones with noise, drawn at each publication).
 */
#include "fdsc_fp.h"

#include <stdio.h>
#include <string.h>

#include "fdsc_instance.h"
#include "platform.h"

/* The model state: the whole simulator (parameters, settings, state with the noise generator, terms cache,
 * noise deviations; no pointers). */
typedef struct {
    FdscPlatform platform;
} PlantState;

static const uint32_t OUTPUT_VRS[15] = {vr_l1,    vr_l2,         vr_l3,         vr_gamma,         vr_dl1,
                                        vr_dl2,   vr_dl3,        vr_dgamma,     vr_pz,            vr_alpha,
                                        vr_beta,  vr_F1_applied, vr_F2_applied, vr_F3_applied, vr_tau_gamma_applied};

size_t fdsc_model_state_size(void) { return sizeof(PlantState); }

/* Platform4DOF._publish: the pose, then the measured outputs (8 noise samples drawn when the noise is on),
 * the applied forces, all or none; then end_stop_hits. */
static int publish(FdscInstance *instance, FdscPlatform *platform, char *message, size_t message_size) {
    double outputs[15];
    if (fdsc_platform_publish(platform, outputs, message, message_size) ||
        fdsc_publish(instance, OUTPUT_VRS, outputs, 15, message, message_size)) {
        return 1;
    }
    fdsc_publish_count(instance, vr_end_stop_hits, (double)platform->state.end_stop_hits);
    return 0;
}

int fdsc_model_initialize(FdscInstance *instance, void *state, char *message, size_t message_size) {
    PlantState *s = (PlantState *)state;
    FdscPlatformParameters params;
    FdscIntegratorSettings settings;
    FdscMeasurementNoise noise;
    double q0[4], dq0[4];
    int i;
    fdsc_platform_parameters_default(&params);
    if (fdsc_refuse_new_parameters(instance, vr_noise_seed, message, message_size)) {
        return 1; /* written for the table up to noise_seed: later parameters are not in this core yet */
    }
    for (i = 0; i < FDSC_PLATFORM_PARAMETER_COUNT; i++) {
        /* the table declares one parameter per field, same name, in field order, from vr_a on */
        const char *name = fdsc_platform_parameter_name(i);
        if (strcmp(name, fdsc_variables[vr_a + i].name) != 0) {
            snprintf(message, message_size, "parameter %s is not where the core expects %s", fdsc_variables[vr_a + i].name,
                     name);
            return 1;
        }
        *fdsc_platform_parameter(&params, i) = FDSC_REAL_VALUE(instance, vr_a + (uint32_t)i);
    }
    fdsc_integrator_settings_default(&settings);
    settings.rtol = FDSC_REAL_VALUE(instance, vr_rtol);
    settings.atol = FDSC_REAL_VALUE(instance, vr_atol);
    settings.integrator = FDSC_INTEGER_VALUE(instance, vr_integrator);
    q0[0] = FDSC_REAL_VALUE(instance, vr_l1_0);
    q0[1] = FDSC_REAL_VALUE(instance, vr_l2_0);
    q0[2] = FDSC_REAL_VALUE(instance, vr_l3_0);
    q0[3] = FDSC_REAL_VALUE(instance, vr_gamma_0);
    dq0[0] = FDSC_REAL_VALUE(instance, vr_dl1_0);
    dq0[1] = FDSC_REAL_VALUE(instance, vr_dl2_0);
    dq0[2] = FDSC_REAL_VALUE(instance, vr_dl3_0);
    dq0[3] = FDSC_REAL_VALUE(instance, vr_dgamma_0);
    fdsc_measurement_noise_default(&noise); /* MeasurementNoise(**{v.name: value for v in NOISE}) */
    noise.noise_l = FDSC_REAL_VALUE(instance, vr_noise_l);
    noise.noise_dl = FDSC_REAL_VALUE(instance, vr_noise_dl);
    noise.noise_gamma = FDSC_REAL_VALUE(instance, vr_noise_gamma);
    noise.noise_dgamma = FDSC_REAL_VALUE(instance, vr_noise_dgamma);
    noise.noise_seed = FDSC_INTEGER_VALUE(instance, vr_noise_seed);
    if (fdsc_platform_setup_with_noise(&s->platform, &params, &settings, &noise, q0, dq0, instance->time, message,
                                       message_size)) {
        return 1;
    }
    return publish(instance, &s->platform, message, message_size);
}

/* No direct feedthrough: every output is a state or a held value. */
FDSC_MODEL_WITHOUT_FEEDTHROUGH

int fdsc_model_step(FdscInstance *instance, void *state, double t, double dt, char *message, size_t message_size) {
    PlantState *s = (PlantState *)state;
    double forces[4];
    (void)t;
    forces[0] = FDSC_REAL_VALUE(instance, vr_F1);
    forces[1] = FDSC_REAL_VALUE(instance, vr_F2);
    forces[2] = FDSC_REAL_VALUE(instance, vr_F3);
    forces[3] = FDSC_REAL_VALUE(instance, vr_tau_gamma);
    fdsc_platform_set_inputs(&s->platform, forces, FDSC_REAL_VALUE(instance, vr_F_dist));
    if (fdsc_platform_step(&s->platform, dt, message, message_size)) {
        return 1;
    }
    return publish(instance, &s->platform, message, message_size);
}

int fdsc_model_restore(FdscInstance *instance, void *state, char *message, size_t message_size) {
    PlantState *s = (PlantState *)state;
    FdscPlatformState saved = s->platform.state;
    (void)instance;
    if (fdsc_gaussian_check_state(&saved.noise, message, message_size)) {
        return 1; /* PlatformSimulator.set_state refuses such a generator state (GaussianSource.set_state) */
    }
    fdsc_platform_set_state(&s->platform, &saved); /* drops the terms cache, as PlatformSimulator.set_state */
    return 0;
}

void fdsc_model_release(FdscInstance *instance) { (void)instance; }
