/* The platform as a simulated system, in C: the twin of plant_fmu/platform.py (PlatformSimulator) and of
 * the parts of plant_fmu/parameters.py, dynamics.py and integrator.py it uses, operation by operation.
 * On Linux/glibc, compiled without FP contraction (fdsc_fp.h), every number equals the Python core's bit
 * for bit: states, step sizes, the integrator's counters, the model-evaluation counter, end-stop hits; and
 * every error message equals str(exception) of the Python core for the same input.
 *
 * Knows nothing of FMI. No globals; all data lives in one FdscPlatform, so instances are independent.
 *
 * Typical use (what the Platform4DOF slave does, plant_fmu/platform4dof_fmu.py):
 *
 *     FdscPlatform plant;
 *     FdscPlatformParameters params;           fdsc_platform_parameters_default(&params);
 *     FdscIntegratorSettings settings;         fdsc_integrator_settings_default(&settings);
 *     char message[FDSC_PLATFORM_MESSAGE_SIZE];
 *     ... set params.m_h, settings.rtol, q0[], dq0[] from the FMU variables ...
 *     if (fdsc_platform_setup(&plant, &params, &settings, q0, dq0, t_start, message, sizeof message))
 *         -> fmi2Error with message (invalid parameter, initial leg outside the stroke, ...)
 *     each communication step:
 *         fdsc_platform_set_inputs(&plant, forces, F_dist);     (forces = F1, F2, F3, tau_gamma)
 *         if (fdsc_platform_step(&plant, dt, message, sizeof message))
 *             -> fmi2Discard with message; the state (t, y, h, contacts, hits) is unchanged
 *         fdsc_platform_outputs(&plant, outputs, message, sizeof message);   (y, pz, alpha, beta, applied)
 *         end_stop_hits = plant.state.end_stop_hits;
 *     FMU state: FdscPlatformState saved = plant.state (a plain struct: memcpy it, serialise its bytes);
 *                restore with fdsc_platform_set_state(&plant, &saved), which also drops the terms cache.
 *
 * With sensor noise (plant_fmu/noise.py; the slave's noise_* parameters), the slave's sequence is
 *     fdsc_platform_setup_with_noise(&plant, &params, &settings, &noise, q0, dq0, t_start, message, ...)
 *     fdsc_platform_publish(&plant, outputs, message, ...)       after setup and after every step
 * publish is Platform4DOF._publish: the pose first, then the measured outputs, which draw 8 normal
 * samples from the generator when any deviation is > 0 (nothing otherwise: the outputs are the state);
 * the generator lives in FdscPlatformState, so a saved and restored state reproduces the noise sequence.
 *
 * Errors: functions that can fail return 0 on success and nonzero on failure, with the message (the
 * Python core's exception text) in message[message_size] (truncated if it does not fit; message may be
 * NULL when message_size is 0). FDSC_PLATFORM_MESSAGE_SIZE always fits.
 */
#ifndef FDSC_PLATFORM_H
#define FDSC_PLATFORM_H

#include <stddef.h>

#include "dynamics_generated.h"
#include "noise.h"
#include "platform_parameters.h"

#define FDSC_PLATFORM_MESSAGE_SIZE 512

/* ---------------------------------------------------------------- parameters */

/* FdscPlatformParameters (the fields of plant_fmu.parameters.PlatformParameters, same names, same order:
 * the FMU's parameter order) and FDSC_PLATFORM_PARAMETER_COUNT are generated into platform_parameters.h
 * (fmu_support/native/common). */

/* The defaults of PlatformParameters() (m_h = 900.0 / 9.8). */
void fdsc_platform_parameters_default(FdscPlatformParameters *params);

/* PlatformParameters.validate_parameters: 0, or nonzero with its message for the first offending field. */
int fdsc_platform_parameters_validate(const FdscPlatformParameters *params, char *message,
                                      size_t message_size);

/* Field by index in declaration order (0 = a ... 24 = c_stop), for adapters that map value references:
 * the name ("a", "I_px", ...) and a pointer to the field; NULL for an index outside [0, 25). */
const char *fdsc_platform_parameter_name(int index);
double *fdsc_platform_parameter(FdscPlatformParameters *params, int index);

/* The parameter vector P of the model terms (plant_fmu.dynamics.pack_parameters). */
void fdsc_platform_pack_parameters(const FdscPlatformParameters *params,
                                   double P[FDSC_MODEL_PARAMETER_COUNT]);

/* ---------------------------------------------------------------- integrator settings */

#define FDSC_INTEGRATOR_BS32 0 /* Bogacki-Shampine 3(2), unrolled */
#define FDSC_INTEGRATOR_DP54 1 /* Dormand-Prince 5(4), generic loop */

/* plant_fmu.platform.IntegratorSettings. */
typedef struct {
    double rtol;    /* relative tolerance [-] */
    double atol;    /* absolute tolerance [m, rad, m/s, rad/s] */
    int integrator; /* FDSC_INTEGRATOR_BS32 or FDSC_INTEGRATOR_DP54 */
    int max_steps;  /* integrator steps (accepted + rejected) per call of step */
} FdscIntegratorSettings;

/* The defaults of IntegratorSettings(): rtol 1e-6, atol 1e-9, BS32, max_steps 20000. */
void fdsc_integrator_settings_default(FdscIntegratorSettings *settings);

/* IntegratorSettings.__post_init__: 0, or nonzero with its message. */
int fdsc_integrator_settings_validate(const FdscIntegratorSettings *settings, char *message,
                                      size_t message_size);

/* ---------------------------------------------------------------- simulator */

/* Everything PlatformSimulator.get_state() holds: restoring it continues bit-identically. No pointers. */
typedef struct {
    double t;                    /* time [s] */
    double y[8];                 /* l1, l2, l3 [m], gamma [rad], dl1, dl2, dl3 [m/s], dgamma [rad/s] */
    double h;                    /* integrator trial step carried between steps [s] */
    long long end_stop_hits;     /* times a piston came into contact with an end stop */
    int in_contact[3];           /* piston i is outside [l_min, l_max] (0/1) */
    double force[4];             /* held, saturated F1, F2, F3 [N], tau_gamma [N*m] = the applied forces */
    double extra_weight;         /* held F_dist [N] */
    long long steps;             /* accepted integrator steps (IntegratorStats.steps) */
    long long rejected;          /* rejected integrator steps (IntegratorStats.rejected) */
    long long model_evaluations; /* evaluations of the model terms (cache misses) */
    FdscGaussianSource noise;    /* the sensor-noise generator (GaussianSource.get_state()) */
} FdscPlatformState;

/* One simulator. Set it up with fdsc_platform_initialize or fdsc_platform_setup; read state and params
 * freely; change the state only through the functions below (the terms cache must follow it). */
typedef struct {
    FdscPlatformParameters params;
    FdscIntegratorSettings settings;
    double packed[FDSC_MODEL_PARAMETER_COUNT]; /* pack_parameters(params) */
    FdscPlatformState state;
    /* one-entry cache of the model terms, keyed on the exact state (not part of the state, as in Python:
     * PlatformSimulator._terms_key / _terms); a hit needs all 8 entries == the key's */
    int terms_valid;
    double terms_key[8];
    double terms[FDSC_MODEL_TERM_COUNT];
    /* sensor noise (PlatformSimulator.noise and its deviations), immutable after initialization */
    FdscMeasurementNoise noise;
    double noise_deviations[FDSC_NOISE_CHANNELS]; /* MeasurementNoise.deviations() */
    int noise_enabled;                            /* MeasurementNoise.enabled */
} FdscPlatform;

/* PlatformParameters(...) and IntegratorSettings(...) validation, then PlatformSimulator(params, settings,
 * q0, dq0, t0): q0 NULL means (l0, l0, l0, 0), dq0 NULL means zeros. Fails (nonzero, message) for invalid
 * parameters or settings, a non-finite initial state, or legs that describe no pose. No sensor noise (the
 * generator is seeded with 0, as MeasurementNoise() does). */
int fdsc_platform_initialize(FdscPlatform *platform, const FdscPlatformParameters *params,
                             const FdscIntegratorSettings *settings, const double q0[4], const double dq0[4],
                             double t0, char *message, size_t message_size);

/* fdsc_platform_initialize with PlatformSimulator(..., noise=MeasurementNoise(...)): the noise is
 * validated after the parameters and the settings (fdsc_measurement_noise_validate), and the generator is
 * seeded with noise->noise_seed. noise NULL means MeasurementNoise(). */
int fdsc_platform_initialize_with_noise(FdscPlatform *platform, const FdscPlatformParameters *params,
                                        const FdscIntegratorSettings *settings,
                                        const FdscMeasurementNoise *noise, const double q0[4],
                                        const double dq0[4], double t0, char *message, size_t message_size);

/* The Platform4DOF slave's check of the initial legs: "l1_0 = 0.9 m lies outside the stroke [0.25, 0.75] m".
 */
int fdsc_platform_check_initial_stroke(const FdscPlatformParameters *params, const double q0[4],
                                       char *message, size_t message_size);

/* What the slave's initialize_model does, in its order: validate parameters, validate settings, check the
 * initial stroke, fdsc_platform_initialize. */
int fdsc_platform_setup(FdscPlatform *platform, const FdscPlatformParameters *params,
                        const FdscIntegratorSettings *settings, const double q0[4], const double dq0[4],
                        double t0, char *message, size_t message_size);

/* The slave's initialize_model with its noise parameters, in its order: validate parameters, validate
 * settings, check the initial stroke, validate the noise (MeasurementNoise(...)), then
 * fdsc_platform_initialize_with_noise. noise NULL means MeasurementNoise(). */
int fdsc_platform_setup_with_noise(FdscPlatform *platform, const FdscPlatformParameters *params,
                                   const FdscIntegratorSettings *settings, const FdscMeasurementNoise *noise,
                                   const double q0[4], const double dq0[4], double t0, char *message,
                                   size_t message_size);

/* set_inputs: hold forces (F1, F2, F3 [N], tau_gamma [N*m]) saturated to F_max / tau_max, and F_dist [N]
 * (extra vertical force at the person's CoM, positive down). NaN passes saturation unchanged, as in Python:
 * refuse non-finite inputs before. */
void fdsc_platform_set_inputs(FdscPlatform *platform, const double forces[4], double F_dist);

/* step: advance by dt [s] with the held inputs. On failure (nonzero, message "step size must be > 0 s ...",
 * "plant integration failed at t = ... s: ...", "plant state is not finite after t = ... s") t, y, h,
 * in_contact and end_stop_hits are unchanged; steps, rejected and model_evaluations count what was done
 * (as in Python). */
int fdsc_platform_step(FdscPlatform *platform, double dt, char *message, size_t message_size);

/* Outputs of the slave in its order, noise-free: y[0..7], pz, alpha, beta, applied F1, F2, F3, tau_gamma
 * (draws nothing; equal to fdsc_platform_publish's when the noise is off). */
int fdsc_platform_outputs(const FdscPlatform *platform, double outputs[15], char *message,
                          size_t message_size);

/* PlatformSimulator.measure: l1, l2, l3, gamma, dl1, dl2, dl3, dgamma [m, rad, m/s, rad/s], the state plus
 * sensor noise. Draws 8 normal samples (in that order) when any deviation is > 0; otherwise draws nothing
 * and returns the state itself, bit for bit. Call it once per publication. */
void fdsc_platform_measure(FdscPlatform *platform, double measured[FDSC_NOISE_CHANNELS]);

/* Platform4DOF._publish: the pose (which can fail, with the forward-kinematics message; then nothing is
 * drawn), then fdsc_platform_measure; outputs = measured[0..7], pz, alpha, beta, applied F1, F2, F3,
 * tau_gamma. */
int fdsc_platform_publish(FdscPlatform *platform, double outputs[15], char *message, size_t message_size);

/* pose: (p_z [m], alpha, beta [rad]) by forward kinematics; pose_rates: (dp_z [m/s], dalpha, dbeta [rad/s]).
 */
int fdsc_platform_pose(const FdscPlatform *platform, double pose[3], char *message, size_t message_size);
int fdsc_platform_pose_rates(const FdscPlatform *platform, double rates[3], char *message,
                             size_t message_size);

/* kinetic_energy: 1/2 dq^T M dq of robot and person [J]; uses (and may fill) the terms cache. */
int fdsc_platform_kinetic_energy(FdscPlatform *platform, double *energy, char *message, size_t message_size);

/* get_state / set_state (set_state also drops the terms cache, as Python's set_state does). */
void fdsc_platform_get_state(const FdscPlatform *platform, FdscPlatformState *state);
void fdsc_platform_set_state(FdscPlatform *platform, const FdscPlatformState *state);

/* ---------------------------------------------------------------- the pieces (tested one by one) */

/* terms: the 22 model terms at the state y through the cache (counts model_evaluations on a miss). */
int fdsc_platform_terms(FdscPlatform *platform, const double y[8], double terms[FDSC_MODEL_TERM_COUNT],
                        char *message, size_t message_size);

/* person_weight: m_h g + F_dist + weight_amplitude sin(2 pi weight_frequency t) [N]
 * (fails with "math domain error" where Python's math.sin does: an infinite argument). */
int fdsc_platform_person_weight(const FdscPlatform *platform, double t, double *weight, char *message,
                                size_t message_size);

/* end_stop_forces: unilateral spring-damper forces of the end stops on the three legs [N]. */
void fdsc_platform_end_stop_forces(const FdscPlatform *platform, const double y[8], double forces[3]);

/* derivative: the state derivative [dq, ddq] under the held inputs [SI]. */
int fdsc_platform_derivative(FdscPlatform *platform, double t, const double y[8], double dy[8], char *message,
                             size_t message_size);

/* solve_spd4: M x = rhs for M given as (M11, M12, M13, M14, M22, M23, M24, M33, M34, M44) by unrolled
 * LDL^T, with plant_fmu.dynamics' pivot checks and messages. */
int fdsc_solve_spd4(const double m[10], const double rhs[4], double x[4], char *message, size_t message_size);

/* saturate: value clipped to [-limit, limit]. */
double fdsc_saturate(double value, double limit);

#endif
