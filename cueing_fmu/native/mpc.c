#include "fdsc_fp.h"

#include "mpc.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cueing_defaults.h"
#include "linear.h"

#define N FDSC_MPC_STEPS
#define S FDSC_MPC_STATE_SIZE
#define D FDSC_MPC_DECISIONS
#define R FDSC_MPC_ROWS

void fdsc_mpc_weights_defaults(FdscMpcWeights *w) {
    static const FdscMpcWeights DEFAULTS = FDSC_MPC_WEIGHTS_DEFAULTS;
    *w = DEFAULTS;
}

void fdsc_axis_model(double g, double head_height, double a[S * S], double b[S * 2]) {
    FdscStateSpace oto;
    FdscStateSpace canal;
    int i;
    int j;
    fdsc_otolith_model(&oto);
    fdsc_canal_model(&canal);
    for (i = 0; i < S * S; i++) {
        a[i] = 0.0;
    }
    for (i = 0; i < S * 2; i++) {
        b[i] = 0.0;
    }
    b[0 * 2 + 0] = 1.0; /* phi_t' = tilt rate */
    a[1 * S + 2] = 1.0; /* phi_r' = dphi_r */
    b[2 * 2 + 1] = 1.0; /* dphi_r' = rotation acceleration */
    for (i = 0; i < 2; i++) { /* otolith driven by f = g (phi_t + phi_r) - h acc */
        for (j = 0; j < 2; j++) {
            a[(3 + i) * S + 3 + j] = oto.A[i * 2 + j];
        }
        a[(3 + i) * S + 0] = oto.B[i] * g;
        a[(3 + i) * S + 1] = oto.B[i] * g;
        b[(3 + i) * 2 + 1] = -oto.B[i] * head_height;
    }
    for (i = 0; i < 3; i++) { /* canal driven by w = tilt rate + dphi_r */
        for (j = 0; j < 3; j++) {
            a[(5 + i) * S + 5 + j] = canal.A[i * 3 + j];
        }
        a[(5 + i) * S + 2] = canal.B[i];
        b[(5 + i) * 2 + 0] = canal.B[i];
    }
}

void fdsc_axis_planner_init(FdscPythonError *error, FdscAxisPlanner *planner, const FdscMpcWeights *weights,
                            double g, double head_height) {
    double a[S * S];
    double b[S * 2];
    double (*powers)[S * S] = NULL; /* powers[k] = Ad^k, k = 0..N */
    double (*responses)[S * 2] = NULL; /* responses[k] = Ad^k Bd, k = 0..N-1 */
    double *F = NULL;
    FdscStateSpace oto;
    FdscStateSpace canal;
    double c_f[S] = {0.0};
    double c_w[S] = {0.0};
    const double c_t[S] = {1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    const double c_r[S] = {0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    const double *blocks[4];
    double block_weights[4];
    int row_count = 0;
    int block;
    int i;
    int k;
    int j;
    int u;
    memset(planner, 0, sizeof *planner);
    planner->weights = *weights;
    powers = (double (*)[S * S])malloc((N + 1) * sizeof *powers);
    responses = (double (*)[S * 2])malloc(N * sizeof *responses);
    F = (double *)calloc((size_t)R * D, sizeof(double));
    if (powers == NULL || responses == NULL || F == NULL) {
        fdsc_python_raise(error, "out of memory");
        goto done;
    }
    fdsc_axis_model(g, head_height, a, b);
    fdsc_discretize(error, a, b, S, 2, weights->period, planner->Ad, planner->Bd);
    fdsc_otolith_model(&oto);
    fdsc_canal_model(&canal);
    fdsc_discretize(error, oto.A, oto.B, 2, 1, weights->period, planner->oto_ad, planner->oto_bd);
    fdsc_discretize(error, canal.A, canal.B, 3, 1, weights->period, planner->canal_ad, planner->canal_bd);
    if (error->text != NULL) {
        goto done;
    }
    planner->oto_C[0] = oto.C[0];
    planner->oto_C[1] = oto.C[1];
    for (i = 0; i < 3; i++) {
        planner->canal_C[i] = canal.C[i];
    }
    c_f[3] = oto.C[0];
    c_f[4] = oto.C[1];
    c_w[5] = canal.C[0];
    c_w[6] = canal.C[1];
    c_w[7] = canal.C[2];
    for (i = 0; i < S * S; i++) {
        powers[0][i] = 0.0;
    }
    for (i = 0; i < S; i++) {
        powers[0][i * S + i] = 1.0;
    }
    for (k = 0; k < N; k++) {
        fdsc_mat_mul(planner->Ad, S, S, powers[k], S, powers[k + 1]);
    }
    for (k = 0; k < N; k++) {
        fdsc_mat_mul(powers[k], S, S, planner->Bd, 2, responses[k]);
    }
    blocks[0] = c_f;
    blocks[1] = c_w;
    blocks[2] = c_t;
    blocks[3] = c_r;
    block_weights[0] = weights->w_force;
    block_weights[1] = weights->w_rate;
    block_weights[2] = weights->w_angle;
    block_weights[3] = weights->w_angle;
    for (block = 0; block < 4; block++) {
        const double *c = blocks[block];
        const double root = sqrt(block_weights[block]);
        for (k = 1; k <= N; k++) {
            double *row = F + row_count * D;
            double *e_row = planner->E + row_count * S;
            int col;
            for (j = 0; j < k; j++) {
                const double *response = responses[k - 1 - j];
                for (u = 0; u < 2; u++) {
                    double total = 0.0;
                    for (i = 0; i < S; i++) {
                        total = total + c[i] * response[i * 2 + u];
                    }
                    row[2 * j + u] = root * total;
                }
            }
            for (col = 0; col < S; col++) {
                double total = 0.0;
                for (i = 0; i < S; i++) {
                    total = total + c[i] * powers[k][i * S + col];
                }
                e_row[col] = root * total;
            }
            row_count++;
        }
    }
    for (k = 0; k < N; k++) { /* smoothness of the tilt rate (E rows stay 0) */
        double *row = F + row_count * D;
        row[2 * k] = sqrt(weights->w_smooth);
        if (k > 0) {
            row[2 * (k - 1)] = -sqrt(weights->w_smooth);
        }
        row_count++;
    }
    for (k = 0; k < N; k++) { /* inputs */
        double *row = F + row_count * D;
        row[2 * k + 0] = sqrt(weights->w_tilt_rate);
        row_count++;
        row = F + row_count * D;
        row[2 * k + 1] = sqrt(weights->w_acceleration);
        row_count++;
    }
    fdsc_transpose(F, R, D, planner->Ft);
    fdsc_mat_mul(planner->Ft, D, R, F, D, planner->H);
    planner->L = fdsc_largest_eigenvalue(error, planner->H, D, 200) * 1.01;
    planner->root_force = sqrt(weights->w_force);
    planner->root_rate = sqrt(weights->w_rate);
    planner->root_smooth = sqrt(weights->w_smooth);
    for (k = 0; k < N; k++) {
        planner->box[2 * k] = weights->tilt_rate_max;
        planner->box[2 * k + 1] = weights->rotation_acceleration_max;
    }
done:
    free(powers);
    free(responses);
    free(F);
}

void fdsc_axis_planner_references(const FdscAxisPlanner *planner, const double oto_state[2],
                                  const double canal_state[3], const double forces[N], const double rates[N],
                                  double out_f[N], double out_w[N]) {
    double o[2];
    double c[3];
    double next[3];
    int k;
    int i;
    o[0] = oto_state[0];
    o[1] = oto_state[1];
    c[0] = canal_state[0];
    c[1] = canal_state[1];
    c[2] = canal_state[2];
    for (k = 0; k < N; k++) {
        fdsc_mat_vec(planner->oto_ad, 2, 2, o, next);
        for (i = 0; i < 2; i++) {
            o[i] = next[i] + planner->oto_bd[i] * forces[k];
        }
        fdsc_mat_vec(planner->canal_ad, 3, 3, c, next);
        for (i = 0; i < 3; i++) {
            c[i] = next[i] + planner->canal_bd[i] * rates[k];
        }
        out_f[k] = planner->oto_C[0] * o[0] + planner->oto_C[1] * o[1];
        out_w[k] = planner->canal_C[0] * c[0] + planner->canal_C[1] * c[1] + planner->canal_C[2] * c[2];
    }
}

void fdsc_axis_planner_plan(FdscPythonError *error, const FdscAxisPlanner *planner, const double x0[S],
                            const double reference_force[N], const double reference_rate[N],
                            double previous_tilt_rate, const double warm[D], double u[D]) {
    double b[R];
    double free_response[R];
    double q[D];
    double y[D];
    double gradient[D];
    double next[D];
    double t = 1.0;
    double step;
    int i;
    int iteration;
    for (i = 0; i < R; i++) {
        b[i] = 0.0;
    }
    for (i = 0; i < N; i++) { /* the reference rows: force rows 0..N-1, rate rows N..2N-1 */
        b[i] = planner->root_force * reference_force[i];
        b[N + i] = planner->root_rate * reference_rate[i];
    }
    b[4 * N] = planner->root_smooth * previous_tilt_rate; /* the first smoothness row */
    fdsc_mat_vec(planner->E, R, S, x0, free_response);
    for (i = 0; i < R; i++) {
        b[i] = b[i] - free_response[i]; /* target */
    }
    fdsc_mat_vec(planner->Ft, D, R, b, q);
    for (i = 0; i < D; i++) {
        const double m = planner->box[i];
        u[i] = fdsc_python_min(fdsc_python_max(warm[i], -m), m);
        y[i] = u[i];
    }
    step = fdsc_python_div(error, 1.0, planner->L);
    for (iteration = 0; iteration < planner->weights.iterations; iteration++) {
        double t_new;
        double factor;
        fdsc_mat_vec(planner->H, D, D, y, gradient);
        for (i = 0; i < D; i++) {
            const double v = y[i] - step * (gradient[i] - q[i]);
            const double m = planner->box[i];
            next[i] = v > m ? m : (v < -m ? -m : v);
        }
        t_new = 0.5 * (1.0 + sqrt(1.0 + 4.0 * t * t));
        factor = (t - 1.0) / t_new;
        for (i = 0; i < D; i++) {
            y[i] = next[i] + factor * (next[i] - u[i]);
            u[i] = next[i];
        }
        t = t_new;
    }
}
