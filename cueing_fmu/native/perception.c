#include "fdsc_fp.h"

#include "perception.h"

#include <string.h>

/* The controllable canonical form of b(s)/a(s) with a(s) = s^n + a[n-1] s^(n-1) + ... + a[0] and
 * b(s) = b[n-1] s^(n-1) + ... + b[0]: ones above the diagonal, -a in the last row of A, B = (0, ..., 0, 1),
 * C = b (what otolith_model and canal_model build). */
static void companion_form(FdscStateSpace *model, int n, const double a[], const double b[]) {
    int i;
    memset(model, 0, sizeof *model);
    model->n = n;
    for (i = 0; i + 1 < n; i++) {
        model->A[i * n + i + 1] = 1.0;
    }
    for (i = 0; i < n; i++) {
        model->A[(n - 1) * n + i] = -a[i];
        model->C[i] = b[i];
    }
    model->B[n - 1] = 1.0;
}

void fdsc_otolith_model(FdscStateSpace *model) {
    const double k = 0.4;
    const double tau_a = 13.2;
    const double tau_l = 5.33;
    const double tau_s = 0.66;
    const double product = tau_l * tau_s;
    const double a[2] = {1.0 / product, (tau_l + tau_s) / product};
    const double b[2] = {k / product, k * tau_a / product};
    companion_form(model, 2, a, b);
}

void fdsc_canal_model(FdscStateSpace *model) {
    const double tau_a = 80.0;
    const double tau_l = 5.73;
    const double tau_s = 0.005;
    const double c3 = tau_a * tau_l * tau_s;
    const double a[3] = {1.0 / c3, (tau_a + tau_l + tau_s) / c3, (tau_a * tau_l + (tau_a + tau_l) * tau_s) / c3};
    const double b[3] = {0.0, 0.0, tau_a * tau_l / c3};
    companion_form(model, 3, a, b);
}
