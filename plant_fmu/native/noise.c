/* Measurement noise in C; see noise.h. Each function names the Python code of plant_fmu/noise.py it
 * mirrors. */
#ifndef _POSIX_C_SOURCE
#define _POSIX_C_SOURCE 200809L /* uselocale, for messages in the C locale (fdsc_c_locale.h) */
#endif
#include "fdsc_fp.h"

#include "noise.h"

#include "fdsc_repr.h"
#include "plant_defaults.h"
#include "fdsc_c_locale.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define PI      3.141592653589793          /* math.pi */
#define TWO_PI  (2.0 * PI)                 /* noise.TWO_PI */
#define INV_2_53 (1.0 / 9007199254740992.0) /* noise.INV_2_53 = 2^-53 */

/* ------------------------------------------------------------------ generator */

/* noise.splitmix64 */
uint64_t fdsc_splitmix64(uint64_t *x) {
    uint64_t z;
    *x += UINT64_C(0x9E3779B97F4A7C15);
    z = *x;
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

/* noise._rotl (k in 1..63) */
static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

/* GaussianSource.__init__ */
void fdsc_gaussian_seed(FdscGaussianSource *source, long long seed) {
    uint64_t x = (uint64_t)seed; /* seed & MASK64: two's complement for a negative seed */
    int i;
    for (i = 0; i < 4; i++) {
        source->s[i] = fdsc_splitmix64(&x);
    }
    source->has_spare = 0;
    source->spare = 0.0;
}

/* GaussianSource.next_u64 */
uint64_t fdsc_gaussian_next_u64(FdscGaussianSource *source) {
    uint64_t *s = source->s;
    const uint64_t result = rotl(s[1] * 5u, 7) * 9u;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

/* GaussianSource.uniform */
double fdsc_gaussian_uniform(FdscGaussianSource *source) {
    return (double)(fdsc_gaussian_next_u64(source) >> 11) * INV_2_53; /* exact: < 2^53 */
}

/* GaussianSource.normal */
double fdsc_gaussian_normal(FdscGaussianSource *source) {
    double u1, u2, r, theta;
    if (source->has_spare) {
        source->has_spare = 0;
        return source->spare;
    }
    u1 = 1.0 - fdsc_gaussian_uniform(source); /* (0, 1]: log(u1) is finite */
    u2 = fdsc_gaussian_uniform(source);
    r = sqrt(-2.0 * log(u1));
    theta = TWO_PI * u2;
    source->spare = r * sin(theta);
    source->has_spare = 1;
    return r * cos(theta);
}

/* GaussianSource.set_state's checks on values a C state can hold */
int fdsc_gaussian_check_state(const FdscGaussianSource *source, char *message, size_t message_size) {
    char flag[16];
    char r[FDSC_REPR_SIZE];
    if ((source->s[0] | source->s[1] | source->s[2] | source->s[3]) == 0) {
        FDSC_FAIL(message, message_size, "noise generator state must not be all zero");
    }
    if (!(source->has_spare == 0 || source->has_spare == 1) || !isfinite(source->spare)) {
        if (source->has_spare == 0 || source->has_spare == 1) {
            snprintf(flag, sizeof flag, "%s", source->has_spare ? "True" : "False");
        } else {
            snprintf(flag, sizeof flag, "%d", source->has_spare);
        }
        FDSC_FAIL(message, message_size,
                  "noise generator spare must be a bool and a finite float, got %s, %s", flag,
                  fdsc_repr(source->spare, r));
    }
    return 0;
}

/* ------------------------------------------------------------------ parameters (MeasurementNoise) */

static const char *const NOISE_NAMES[4] = {"noise_l", "noise_dl", "noise_gamma", "noise_dgamma"};
static const char *const NOISE_UNITS[4] = {"m", "m/s", "rad", "rad/s"};

void fdsc_measurement_noise_default(FdscMeasurementNoise *noise) {
    static const FdscMeasurementNoise DEFAULTS = FDSC_MEASUREMENT_NOISE_DEFAULTS;
    *noise = DEFAULTS;
}

/* MeasurementNoise.__post_init__ */
int fdsc_measurement_noise_validate(const FdscMeasurementNoise *noise, char *message, size_t message_size) {
    const double values[4] = {noise->noise_l, noise->noise_dl, noise->noise_gamma, noise->noise_dgamma};
    char r[FDSC_REPR_SIZE];
    int i;
    for (i = 0; i < 4; i++) {
        if (!isfinite(values[i])) {
            FDSC_FAIL(message, message_size, "%s must be a finite number, got %s", NOISE_NAMES[i],
                      fdsc_repr(values[i], r));
        }
        if (values[i] < 0.0) {
            FDSC_FAIL(message, message_size, "%s must be >= 0 %s, got %s", NOISE_NAMES[i],
                      NOISE_UNITS[i], fdsc_repr(values[i], r));
        }
    }
    if (noise->noise_seed < FDSC_NOISE_SEED_MIN || noise->noise_seed > FDSC_NOISE_SEED_MAX) {
        FDSC_FAIL(message, message_size, "noise_seed must be an integer in [%lld, %lld], got %lld",
                  FDSC_NOISE_SEED_MIN, FDSC_NOISE_SEED_MAX, noise->noise_seed);
    }
    return 0;
}

/* MeasurementNoise.deviations */
void fdsc_measurement_noise_deviations(const FdscMeasurementNoise *noise,
                                       double deviations[FDSC_NOISE_CHANNELS]) {
    const double length = noise->noise_l;
    const double rate = noise->noise_dl;
    const double values[FDSC_NOISE_CHANNELS] = {length, length, length, noise->noise_gamma,
                                                rate,   rate,   rate,   noise->noise_dgamma};
    memcpy(deviations, values, sizeof values);
}

/* MeasurementNoise.enabled */
int fdsc_measurement_noise_enabled(const FdscMeasurementNoise *noise) {
    return noise->noise_l > 0.0 || noise->noise_dl > 0.0 || noise->noise_gamma > 0.0
           || noise->noise_dgamma > 0.0;
}

/* noise.add_noise */
void fdsc_add_noise(FdscGaussianSource *source, const double *deviations, const double *values, double *out,
                    int n) {
    int i;
    for (i = 0; i < n; i++) {
        const double sample = fdsc_gaussian_normal(source);
        out[i] = deviations[i] > 0.0 ? values[i] + deviations[i] * sample : values[i];
    }
}
