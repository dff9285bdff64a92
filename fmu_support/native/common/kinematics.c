#ifndef _POSIX_C_SOURCE
#define _POSIX_C_SOURCE 200809L /* uselocale, for messages in the C locale (fdsc_c_locale.h) */
#endif
#include "fdsc_fp.h"

#include "kinematics.h"

#include "fdsc_repr.h"
#include "fdsc_c_locale.h"

#include <math.h>

void fdsc_joint_positions(double a, double joints[3][2]) {
    joints[0][0] = 2.0 * a;
    joints[0][1] = 0.0;
    joints[1][0] = -a;
    joints[1][1] = FDSC_SQRT3 * a;
    joints[2][0] = -a;
    joints[2][1] = -FDSC_SQRT3 * a;
}

void fdsc_inverse_kinematics(double a, double l0, double pz, double alpha, double beta, double legs[3]) {
    const double ca = cos(alpha);
    const double sa = sin(alpha);
    const double sb = sin(beta);
    const double base = l0 + pz;
    const double tilt = a * ca * sb;
    const double roll = FDSC_SQRT3 * a * sa;
    legs[0] = base - 2.0 * tilt;
    legs[1] = base + roll + tilt;
    legs[2] = base - roll + tilt;
}

void fdsc_inverse_rates(double a, double alpha, double beta, double dpz, double dalpha, double dbeta,
                        double rates[3]) {
    const double ca = cos(alpha);
    const double sa = sin(alpha);
    const double sb = sin(beta);
    const double cb = cos(beta);
    double joints[3][2];
    int i;
    fdsc_joint_positions(a, joints);
    for (i = 0; i < 3; i++) {
        const double x = joints[i][0];
        const double y = joints[i][1];
        rates[i] = dpz + (y * ca + x * sa * sb) * dalpha - x * ca * cb * dbeta;
    }
}

int fdsc_forward_kinematics(double a, double l0, double l1, double l2, double l3, double pose[3],
                            char *message, size_t message_size) {
    char r1[FDSC_REPR_SIZE], r2[FDSC_REPR_SIZE], r3[FDSC_REPR_SIZE], ra[FDSC_REPR_SIZE];
    const double pz = (l1 + l2 + l3) / 3.0 - l0;
    const double s_alpha = (l2 - l3) / (2.0 * FDSC_SQRT3 * a);
    double alpha;
    double s_beta;
    if (!(-1.0 < s_alpha && s_alpha < 1.0)) {
        FDSC_FAIL(message, message_size, "legs l2=%s m, l3=%s m describe no roll angle for a=%s m",
                  fdsc_repr(l2, r2), fdsc_repr(l3, r3), fdsc_repr(a, ra));
    }
    alpha = asin(s_alpha);
    s_beta = (0.5 * (l2 + l3) - l1) / (3.0 * a * cos(alpha));
    if (!(-1.0 < s_beta && s_beta < 1.0)) {
        FDSC_FAIL(message, message_size,
                  "legs l1=%s, l2=%s, l3=%s m describe no pitch angle for a=%s m", fdsc_repr(l1, r1),
                  fdsc_repr(l2, r2), fdsc_repr(l3, r3), fdsc_repr(a, ra));
    }
    pose[0] = pz;
    pose[1] = alpha;
    pose[2] = asin(s_beta);
    return 0;
}

void fdsc_pose_jacobian(double a, double alpha, double beta, double rows[3][4]) {
    const double ca = cos(alpha);
    const double sa = sin(alpha);
    const double sb = sin(beta);
    const double cb = cos(beta);
    const double third = 1.0 / 3.0;
    const double k_a = 1.0 / (2.0 * FDSC_SQRT3 * a * ca);
    const double k_b = 1.0 / (6.0 * a * ca * ca * cb);
    const double cross = FDSC_SQRT3 * sa * sb;
    rows[0][0] = third;
    rows[0][1] = third;
    rows[0][2] = third;
    rows[0][3] = 0.0;
    rows[1][0] = 0.0;
    rows[1][1] = k_a;
    rows[1][2] = -k_a;
    rows[1][3] = 0.0;
    rows[2][0] = -2.0 * ca * k_b;
    rows[2][1] = (ca + cross) * k_b;
    rows[2][2] = (ca - cross) * k_b;
    rows[2][3] = 0.0;
}

void fdsc_forward_rates(double a, double alpha, double beta, double dl1, double dl2, double dl3,
                        double rates[3]) {
    double rows[3][4];
    int k;
    fdsc_pose_jacobian(a, alpha, beta, rows);
    for (k = 0; k < 3; k++) {
        rates[k] = 0.0 + rows[k][0] * dl1 + rows[k][1] * dl2 + rows[k][2] * dl3;
    }
}
