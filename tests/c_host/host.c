/*
 * Minimal FMI 2.0 co-simulation host in C, used by tests/test_c_host.py.
 *
 * It dlopens an FMU's shared library (extracted beforehand), resolves the FMI 2.0 functions, instantiates
 * the slave with a logger callback, initializes it at t = 0, then for every step sets the Real inputs and
 * calls fmi2DoStep, and prints the chosen Real outputs as CSV (time first, %.17g, one row at t = 0 and one
 * after each step) on stdout. Log messages go to stderr.
 *
 *   host LIBRARY RESOURCE_URI GUID N_STEPS DT IN_VRS OUT_VRS [INPUT_FILE]
 *
 *   LIBRARY       .../binaries/linux64/<modelIdentifier>.so
 *   RESOURCE_URI  file:///.../resources (the FMU's resources folder as a file URI)
 *   IN_VRS        comma-separated value references of the Real inputs, e.g. 0,1,2,3, or - for none
 *   OUT_VRS       comma-separated value references of the Real outputs to print
 *   INPUT_FILE    N_STEPS lines of len(IN_VRS) numbers (the inputs of each step); without it every input
 *                 is 496 N except the last one, 0 (hover forces of the 4-DOF platform, zero yaw torque)
 *
 * The instance is created with loggingOn = true unless HOST_QUIET is set in the environment (with logging
 * on, fmpy's container FMU logs every FMI call it makes to its components).
 *
 * Exit status: 0 success, 1 usage or input error, 2 the library or an FMI function could not be
 * loaded, 3 an FMI call failed.
 *
 * pythonfmu FMUs do not link libpython: run with LD_PRELOAD=<libpython3.x.so> and the Python environment
 * whose python3 comes first on PATH (see tests/test_c_host.py).
 */
#include "fdsc_dl.h" /* dlopen, dlsym (LoadLibraryA, GetProcAddress on Windows) */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

#define MAX_VRS 64

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list args;
    (void)env;
    fprintf(stderr, "[%s] status %d %s: ", instance ? instance : "?", (int)status, category ? category : "");
    va_start(args, message);
    vfprintf(stderr, message ? message : "", args);
    va_end(args);
    fputc('\n', stderr);
}

static int parse_vrs(const char *text, fmi2ValueReference *vrs) {
    int n = 0;
    const char *p = text;
    if (strcmp(text, "-") == 0) return 0;
    while (*p) {
        char *end;
        unsigned long v = strtoul(p, &end, 10);
        if (end == p || n == MAX_VRS) return -1;
        vrs[n++] = (fmi2ValueReference)v;
        p = end;
        if (*p == ',') p++;
        else if (*p) return -1;
    }
    return n;
}

static void *resolve(void *library, const char *name) {
    void *f = dlsym(library, name);
    if (!f) {
        fprintf(stderr, "host: cannot resolve %s: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

#define CHECK(call, what)                                                                      \
    do {                                                                                       \
        fmi2Status s_ = (call);                                                                \
        if (s_ > fmi2Warning) {                                                                \
            fprintf(stderr, "host: %s returned status %d at t = %.17g\n", what, (int)s_, t);   \
            return 3;                                                                          \
        }                                                                                      \
    } while (0)

int main(int argc, char **argv) {
    fmi2ValueReference in_vrs[MAX_VRS], out_vrs[MAX_VRS];
    fmi2Real inputs[MAX_VRS], outputs[MAX_VRS];
    int n_in, n_out, i;
    long n_steps, k;
    double dt, t = 0.0;
    FILE *input_file = NULL;

    if (argc < 8 || argc > 9) {
        fprintf(stderr, "usage: %s LIBRARY RESOURCE_URI GUID N_STEPS DT IN_VRS OUT_VRS [INPUT_FILE]\n", argv[0]);
        return 1;
    }
    n_steps = strtol(argv[4], NULL, 10);
    dt = strtod(argv[5], NULL);
    n_in = parse_vrs(argv[6], in_vrs);
    n_out = parse_vrs(argv[7], out_vrs);
    if (n_steps < 0 || !(dt > 0.0) || n_in < 0 || n_out < 1) {
        fprintf(stderr, "host: bad N_STEPS, DT or value reference list\n");
        return 1;
    }
    if (argc == 9 && !(input_file = fopen(argv[8], "r"))) {
        fprintf(stderr, "host: cannot open %s\n", argv[8]);
        return 1;
    }

    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "host: dlopen failed: %s\n", dlerror());
        return 2;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)resolve(library, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)resolve(library, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter_init =
        (fmi2EnterInitializationModeTYPE *)resolve(library, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init =
        (fmi2ExitInitializationModeTYPE *)resolve(library, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)resolve(library, "fmi2SetReal");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)resolve(library, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)resolve(library, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)resolve(library, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)resolve(library, "fmi2FreeInstance");
    fmi2GetVersionTYPE *get_version = (fmi2GetVersionTYPE *)resolve(library, "fmi2GetVersion");

    if (strcmp(get_version(), "2.0") != 0) {
        fprintf(stderr, "host: the FMU implements FMI %s, not 2.0\n", get_version());
        return 2;
    }

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("instance", fmi2CoSimulation, argv[3], argv[2], &callbacks, fmi2False,
                                  getenv("HOST_QUIET") ? fmi2False : fmi2True);
    if (!c) {
        fprintf(stderr, "host: fmi2Instantiate returned NULL\n");
        return 3;
    }
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    CHECK(enter_init(c), "fmi2EnterInitializationMode");
    CHECK(exit_init(c), "fmi2ExitInitializationMode");

    printf("time");
    for (i = 0; i < n_out; i++) printf(",vr%u", (unsigned)out_vrs[i]);
    printf("\n");
    for (k = 0;; k++) {
        CHECK(get_real(c, out_vrs, (size_t)n_out, outputs), "fmi2GetReal");
        printf("%.17g", t);
        for (i = 0; i < n_out; i++) printf(",%.17g", outputs[i]);
        printf("\n");
        if (k == n_steps) break;
        for (i = 0; i < n_in; i++) {
            if (input_file) {
                if (fscanf(input_file, " %lf%*[ ,]", &inputs[i]) != 1) {
                    fprintf(stderr, "host: %s ends before step %ld\n", argv[8], k);
                    return 1;
                }
            } else {
                inputs[i] = i == n_in - 1 ? 0.0 : 496.0;
            }
        }
        if (n_in > 0) CHECK(set_real(c, in_vrs, (size_t)n_in, inputs), "fmi2SetReal");
        CHECK(do_step(c, t, dt, fmi2True), "fmi2DoStep");
        t = (double)(k + 1) * dt;
    }
    CHECK(terminate(c), "fmi2Terminate");
    free_instance(c);
    if (input_file) fclose(input_file);
    fflush(stdout);
    /* no dlclose: unloading the library would finalize the embedded interpreter while its worker thread runs */
    return 0;
}
