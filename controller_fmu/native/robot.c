#include "fdsc_fp.h"

#include "robot.h"

#include <math.h>
#include <stddef.h>

#include "fdsc_message.h"

/* The first FDSC_ROBOT_FIELDS entries of PlatformParameters' tables are the robot's (ROBOT_FIELDS order). */
static const char *const NAMES[FDSC_PLATFORM_PARAMETER_COUNT] = FDSC_PLATFORM_PARAMETER_NAMES;
static const char *const UNITS[FDSC_PLATFORM_PARAMETER_COUNT] = FDSC_PLATFORM_PARAMETER_UNITS;
static const double PLATFORM_DEFAULTS[FDSC_PLATFORM_PARAMETER_COUNT] = FDSC_PLATFORM_PARAMETER_DEFAULTS;
static const size_t OFFSETS[FDSC_ROBOT_FIELDS] = FDSC_ROBOT_OFFSETS;

/* Indices of the robot fields among PlatformParameters' _POSITIVE and _NON_NEGATIVE lists, in their order. */
static const int POSITIVE[] = FDSC_ROBOT_POSITIVE;
static const int NON_NEGATIVE[] = FDSC_ROBOT_NON_NEGATIVE;
static const int BOUNDED[] = FDSC_ROBOT_BOUNDED;

void fdsc_robot_defaults(FdscRobot *robot) {
    int i;
    for (i = 0; i < FDSC_ROBOT_FIELDS; i++) {
        *fdsc_robot_field(robot, i) = PLATFORM_DEFAULTS[i];
    }
}

const char *fdsc_robot_field_name(int index) {
    return index >= 0 && index < FDSC_ROBOT_FIELDS ? NAMES[index] : NULL;
}

double *fdsc_robot_field(FdscRobot *robot, int index) {
    return index >= 0 && index < FDSC_ROBOT_FIELDS ? (double *)((char *)robot + OFFSETS[index]) : NULL;
}

int fdsc_robot_validate(const FdscRobot *robot, char *message, size_t message_size) {
    FdscRobot copy = *robot;
    char r1[FDSC_REPR_SIZE];
    char r2[FDSC_REPR_SIZE];
    char r3[FDSC_REPR_SIZE];
    size_t i;
    /* the person, actuator and end-stop fields keep finite defaults that pass every check below */
    for (i = 0; i < FDSC_ROBOT_FIELDS; i++) {
        double value = *fdsc_robot_field(&copy, (int)i);
        if (!isfinite(value)) {
            return fdsc_message_format(message, message_size, "%s must be finite, got %s", NAMES[i],
                                       fdsc_message_repr(value, r1));
        }
        if (BOUNDED[i] && fabs(value) > FDSC_PLATFORM_MAX_MAGNITUDE) { /* parameters.MAX_MAGNITUDE */
            return fdsc_message_format(message, message_size, "%s must be at most 1e+12 in magnitude, got %s",
                                       NAMES[i], fdsc_message_repr(value, r1));
        }
    }
    for (i = 0; i < sizeof POSITIVE / sizeof POSITIVE[0]; i++) {
        double value = *fdsc_robot_field(&copy, POSITIVE[i]);
        if (value <= 0.0) {
            return fdsc_message_format(message, message_size, "%s must be > 0 %s, got %s", NAMES[POSITIVE[i]],
                                       UNITS[POSITIVE[i]], fdsc_message_repr(value, r1));
        }
    }
    for (i = 0; i < sizeof NON_NEGATIVE / sizeof NON_NEGATIVE[0]; i++) {
        double value = *fdsc_robot_field(&copy, NON_NEGATIVE[i]);
        if (value < 0.0) {
            return fdsc_message_format(message, message_size, "%s must be >= 0 %s, got %s",
                                       NAMES[NON_NEGATIVE[i]], UNITS[NON_NEGATIVE[i]],
                                       fdsc_message_repr(value, r1));
        }
    }
    if (robot->l_min >= robot->l_max) {
        return fdsc_message_format(message, message_size, "l_min must be < l_max, got l_min=%s m, l_max=%s m",
                                   fdsc_message_repr(robot->l_min, r1), fdsc_message_repr(robot->l_max, r2));
    }
    if (!(robot->l_min <= robot->l0 && robot->l0 <= robot->l_max)) {
        return fdsc_message_format(message, message_size,
                                   "l0 must lie in [l_min, l_max] = [%s, %s] m, got %s",
                                   fdsc_message_repr(robot->l_min, r1), fdsc_message_repr(robot->l_max, r2),
                                   fdsc_message_repr(robot->l0, r3));
    }
    if (robot->l_max - robot->l_min >= 2.0 * sqrt(3.0) * robot->a) {
        return fdsc_message_format(message, message_size,
                                   "a = %s m is too small for the stroke l_max - l_min = %s m "
                                   "(needs l_max - l_min < 2*sqrt(3)*a)",
                                   fdsc_message_repr(robot->a, r1),
                                   fdsc_message_repr(robot->l_max - robot->l_min, r2));
    }
    return 0;
}
