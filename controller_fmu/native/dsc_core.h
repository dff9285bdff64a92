/* What both DSC laws use (the paper law of dsc.{c,h} and the observer DSC of observer_dsc.{c,h}): the
 * controller, state and output structs, the input checks, the nominal model, the first surfaces with the
 * DSC filter and the filter's explicit Euler step. The C twin of the parts of controller_fmu/dsc.py that
 * ObserverDSCController inherits; bit-identical to them on glibc without FP contraction.
 *
 * Errors: 0 on success, 1 on failure with str(exception) of the Python core in message[message_size].
 */
#ifndef FDSC_DSC_CORE_H
#define FDSC_DSC_CORE_H

#include <stddef.h>

#include "dynamics_generated.h"
#include "fuzzy.h"
#include "robot.h"

#define FDSC_NOMINAL_REDUCED 0
#define FDSC_NOMINAL_EXACT 1

#define FDSC_LAW_PAPER 0    /* control_law: the paper's DSC, Fuzzy-DSC when use_fuzzy */
#define FDSC_LAW_OBSERVER 1 /* control_law: observer DSC (observer_dsc.h); needs use_fuzzy = 0 */

/* DSCGains: k1 [1/s], filter time constant tau [s], k2 [1/s], robust bound rho and its constant eps. */
typedef struct FdscDscGains {
    double k1;
    double tau;
    double k2;
    double rho;
    double eps;
} FdscDscGains;

/* k2_effective = k2 + rho^2/(2 eps) [1/s]. */
double fdsc_dsc_k2_effective(const FdscDscGains *gains);

/* The controller: configuration and the nominal model's constants, immutable after fdsc_dsc_init. */
typedef struct FdscDscController {
    FdscRobot robot; /* nominal robot (the person removed) */
    FdscDscGains gains;
    FdscFuzzyChannel channels[4];
    int use_fuzzy;
    int nominal_model;
    double F_max;
    double tau_max;
    double M0[4][4];                      /* reduced model: constant mass matrix [kg, kg.m2] */
    double D0[4];                         /* reduced model: gravity [N] */
    double P[FDSC_MODEL_PARAMETER_COUNT]; /* exact model: parameter vector, person entries 0 */
    int control_law;                      /* FDSC_LAW_PAPER or FDSC_LAW_OBSERVER */
    double bandwidth[4];                  /* observer DSC: L per channel (legs 1..3, yaw) [1/s] */
} FdscDscController;

/* The filter state, plain data (an FMU state is a memcpy of it). initialized = 0 after reset: the next
 * evaluation starts the filter at x2d = xbar2. The observer DSC adds its observer (unused by the paper
 * law): observer = 0 until its first evaluation sets z = L M_hat dq (d_hat = 0); z_base and z_rate are the
 * update that the last evaluation prepared and fdsc_dsc_advance commits (z = z_base + dt z_rate). */
typedef struct FdscDscState {
    int initialized;
    double x2d[4];   /* filter state [m/s, rad/s] */
    double xbar2[4]; /* virtual control of the last evaluation [m/s, rad/s] */
    int observer;     /* observer DSC: z, z_base, z_rate hold values (Python: _z is not None) */
    double z[4];      /* observer state [N, N, N, N.m] */
    double z_base[4]; /* z back-calculated from the clipped estimate [N, N, N, N.m] */
    double z_rate[4]; /* dz/dt = L (u - h_hat - D_hat - d_hat) [N/s, N.m/s] */
} FdscDscState;

/* ControlOutput: one evaluation of the law. */
typedef struct FdscDscOutput {
    double u_unsaturated[4]; /* command before saturation [N, N, N, N.m] */
    double u[4];             /* command clipped to +-F_max (legs), +-tau_max (yaw) [N, N, N, N.m] */
    double e1[4];            /* q - q_ref [m, m, m, rad] */
    double e2[4];            /* dq - x2d [m/s, rad/s] */
    double F_ff[4];          /* fuzzy feed-forward (zeros when use_fuzzy is off) [N, N.m] */
    double xbar2[4];         /* virtual control dq_ref - k1 e1 [m/s, rad/s] */
    double x2d[4];           /* filter state used by this evaluation [m/s, rad/s] */
    double dx2d[4];          /* filter derivative (xbar2 - x2d)/tau [m/s^2, rad/s^2] */
    int saturated[4];        /* 1 where the command was clipped (u != u_unsaturated) */
    double s[4];             /* observer DSC: surface dq - xbar2 [m/s, rad/s] (zeros for the paper law) */
    double d_hat[4];         /* observer DSC: load estimate after clipping [N, N.m] (zeros: paper law) */
} FdscDscOutput;

/* dsc._vector4's finiteness check: "q[3] must be finite, got inf". */
int fdsc_dsc_check_vector(const char *name, const double v[4], char *message, size_t message_size);

/* DSCController._nominal(q, dq): the nominal M_hat (full 4x4), h_hat = C dq and D_hat at the measured state
 * (the reduced model's constants, or the exact robot model, which fails for legs that describe no pose). */
int fdsc_dsc_nominal(const FdscDscController *controller, const double q[4], const double dq[4],
                     double M[4][4], double h[4], double D[4], char *message, size_t message_size);

/* The start both laws share (DSCController._surfaces): checks q_ref, dq_ref, q, dq (fdsc_dsc_check_vector),
 * then e1 = q - q_ref, xbar2 = dq_ref - k1 e1, starts the filter (first call after reset: x2d = xbar2),
 * stores xbar2 in the state, dx2d = (xbar2 - x2d)/tau and e2 = dq - x2d into out (its other fields are
 * left as they were). */
int fdsc_dsc_surfaces(const FdscDscController *controller, FdscDscState *state, const double q_ref[4],
                      const double dq_ref[4], const double q[4], const double dq[4], FdscDscOutput *out,
                      char *message, size_t message_size);

/* What both laws' own terms are built on: the nominal model at the measured state (fdsc_dsc_nominal) and
 * the limits of the commands (F_max for the legs, tau_max for the turntable). */
typedef struct FdscDscNominal {
    double M[4][4];
    double h[4];
    double D[4];
    double limits[4];
} FdscDscNominal;

/* The start of both laws' evaluate: fdsc_dsc_surfaces into out, then fdsc_dsc_nominal into *nominal with
 * the limits. Returns 0, or 1 with the first failure's message. */
int fdsc_dsc_start(const FdscDscController *controller, FdscDscState *state, const double q_ref[4],
                   const double dq_ref[4], const double q[4], const double dq[4], FdscDscOutput *out,
                   FdscDscNominal *nominal, char *message, size_t message_size);

/* DSCController.advance(dt): x2d += dt (xbar2 - x2d)/tau (explicit Euler). Fails, state unchanged, with
 * "dt must be finite and > 0 s, got 0.0", "advance called before any evaluate: the filter state x2d is
 * not initialized", or for dt >= 2 tau "communication step dt = 0.2 s is too long for the DSC filter
 * (explicit Euler with tau = 0.09 s is stable only for dt < 2 tau = 0.18 s)". */
int fdsc_dsc_filter_advance(const FdscDscController *controller, FdscDscState *state, double dt, char *message,
                            size_t message_size);

#endif
