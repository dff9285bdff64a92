/* Observer DSC (control_law = 1): the C core of controller_fmu/observer_dsc.py, bit-identical to it on
 * glibc without FP contraction (docs/model.md section 9).
 *
 *     e1 = q - q_d,  xbar2 = dq_d - k1 e1,  tau dx2d + x2d = xbar2 (x2d(0) = xbar2(0))
 *     dx2d = (xbar2 - x2d)/tau
 *     s  = dq - xbar2                             (the DSC surface e2 corrected by the known filter error)
 *     d_hat = sat(z - L M_hat dq)                 (load estimate, bounded by F_max / tau_max)
 *     u  = h_hat + D_hat + M_hat [dx2d - (k2 + rho^2/(2 eps)) s] + d_hat,  then saturated
 *     dz/dt = L (u_applied - h_hat - D_hat - d_hat)
 *
 * The law shares the DSC controller and state of dsc_core.h (FdscDscController with control_law =
 * FDSC_LAW_OBSERVER, FdscDscState with its observer part, FdscDscOutput with s and d_hat): build it with
 * fdsc_dsc_init, and fdsc_dsc_evaluate / fdsc_dsc_advance / fdsc_dsc_step call the functions below. The
 * evaluation changes no committed state except on the first call after reset (x2d = xbar2, z = L M_hat dq);
 * it prepares the observer update (z_base, z_rate) that the advance commits, as Python does.
 *
 * Errors: 0 on success, 1 on failure with str(exception) of the Python core in message[message_size].
 */
#ifndef FDSC_OBSERVER_DSC_H
#define FDSC_OBSERVER_DSC_H

#include <stddef.h>

#include "dsc_core.h"

/* ObserverGains defaults: observer_bandwidth_l = observer_bandwidth_gamma = 40 [1/s]. */
#define FDSC_OBSERVER_BANDWIDTH_DEFAULT 40.0

/* ObserverGains.__post_init__, field by field: "observer_bandwidth_l must be a finite number, got nan",
 * "observer_bandwidth_gamma must be > 0 1/s, got -0.0". */
int fdsc_observer_gains_validate(double observer_bandwidth_l, double observer_bandwidth_gamma, char *message,
                                 size_t message_size);

/* ObserverDSCController.evaluate(q_ref, dq_ref, q, dq): checks the inputs as DSC does, starts the filter
 * (first call after reset) and stores xbar2 before the nominal model is evaluated (that bookkeeping stays
 * when the exact model fails), then starts the observer (first call: z = L M_hat dq), clips d_hat to
 * +-F_max / +-tau_max (back-calculating z_base where it clipped) and prepares z_rate from the saturated
 * command. out (F_ff zeros, s, d_hat) is written only on success. */
int fdsc_observer_dsc_evaluate(const FdscDscController *controller, FdscDscState *state,
                               const double q_ref[4], const double dq_ref[4], const double q[4],
                               const double dq[4], FdscDscOutput *out, char *message, size_t message_size);

/* ObserverDSCController.advance(dt): refuses (state unchanged) a finite dt > 0 with dt L >= 2 for either
 * bandwidth ("communication step dt = 0.05 s is too long for the disturbance observer (explicit Euler with
 * observer_bandwidth_l = 40.0 1/s is stable only for dt < 2/observer_bandwidth_l = 0.05 s)"), an
 * initialized filter without observer ("advance called before any evaluate: the observer state z is not
 * initialized"), then advances the filter as fdsc_dsc_filter_advance (with its refusals) and commits
 * z = z_base + dt z_rate. */
int fdsc_observer_dsc_advance(const FdscDscController *controller, FdscDscState *state, double dt,
                              char *message, size_t message_size);

#endif
