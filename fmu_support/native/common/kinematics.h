/* Closed-form kinematics of the three vertical pistons on the yaw turntable: the C twin of
 * fmu_support/kinematics.py, operation by operation (bit-identical on glibc without FP contraction).
 *
 * Joint coordinates q = [l1, l2, l3, gamma]; pose p = [p_z, alpha, beta] of the panel centre O'.
 * Joints on the turntable: b1 = (2a, 0), b2 = (-a, sqrt(3) a), b3 = (-a, -sqrt(3) a).
 * Angles must be finite (Python raises "math domain error" for infinite angles; callers check first).
 */
#ifndef FDSC_KINEMATICS_H
#define FDSC_KINEMATICS_H

#include <stddef.h>

/* math.sqrt(3.0) of the Python core, as a literal (the same double). */
#define FDSC_SQRT3 1.7320508075688772

/* Positions (x_i, y_i) of the three piston joints on the turntable [m]; joints[i][0] = x_i. */
void fdsc_joint_positions(double a, double joints[3][2]);

/* Leg lengths legs = (l1, l2, l3) [m] for the panel pose (p_z [m], alpha, beta [rad]). */
void fdsc_inverse_kinematics(double a, double l0, double pz, double alpha, double beta, double legs[3]);

/* Leg rates (dl1, dl2, dl3) [m/s] for the pose rates (dp_z [m/s], dalpha, dbeta [rad/s]). */
void fdsc_inverse_rates(double a, double alpha, double beta, double dpz, double dalpha, double dbeta,
                        double rates[3]);

/* Panel pose (p_z [m], alpha [rad], beta [rad]) from the leg lengths; the exact inverse of the IK.
 * Returns 0, or nonzero with Python's ValueError text in message when the legs describe no pose
 * (|l2 - l3| >= 2 sqrt(3) a, a too steep pitch, or NaN): pose is then left unchanged. */
int fdsc_forward_kinematics(double a, double l0, double l1, double l2, double l3, double pose[3],
                            char *message, size_t message_size);

/* Rows J_z, J_alpha, J_beta of J_p = dp/dq (eq. 5), each over q = [l1, l2, l3, gamma]: rows[k][j]. */
void fdsc_pose_jacobian(double a, double alpha, double beta, double rows[3][4]);

/* Pose rates (dp_z [m/s], dalpha, dbeta [rad/s]) from the leg rates at the pose (alpha, beta); each is
 * 0.0 + J[k][0] dl1 + J[k][1] dl2 + J[k][2] dl3, added left to right as Python does. */
void fdsc_forward_rates(double a, double alpha, double beta, double dl1, double dl2, double dl3,
                        double rates[3]);

#endif
