/* The robot's parameters as the controller and the reference know them: the ROBOT_FIELDS of
 * plant_fmu/parameters.py PlatformParameters (geometry, masses, inertias, gravity; no person).
 *
 * The controller's nominal model is PlatformParameters(**robot fields).without_person() and the
 * reference's stroke check uses PlatformParameters(a, l0, l_min, l_max): in both every other field keeps
 * its default, and fdsc_robot_validate gives the ValueError text PlatformParameters gives then.
 */
#ifndef FDSC_ROBOT_H
#define FDSC_ROBOT_H

#include <stddef.h>

#include "platform_parameters.h"

/* FdscRobot (the twelve robot fields in ROBOT_FIELDS order) and FDSC_ROBOT_FIELDS are generated from
 * PlatformParameters into platform_parameters.h (fmu_support/native/common). */

/* The PlatformParameters defaults of the twelve fields. */
void fdsc_robot_defaults(FdscRobot *robot);

/* Field i (0..11, ROBOT_FIELDS order) by name and by pointer, for adapters that fill the struct from a
 * value array; NULL outside 0..11. */
const char *fdsc_robot_field_name(int index);
double *fdsc_robot_field(FdscRobot *robot, int index);

/* validate_parameters of PlatformParameters built from these fields (all others at their defaults):
 * returns 0, or 1 with str(ValueError) in message ("a must be > 0 m, got 0.0", "l_min must be < l_max,
 * got l_min=0.8 m, l_max=0.75 m", ...). */
int fdsc_robot_validate(const FdscRobot *robot, char *message, size_t message_size);

#endif
