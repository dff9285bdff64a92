/*
 * A plain FMI 2.0 co-simulation master in C for the native fdsc FMUs, used by tests/test_native_fmus_hosts.py.
 * No Python anywhere: it runs with an empty environment (env -i) and without LD_PRELOAD.
 *
 *   native_host PLAN
 *
 * PLAN is a text file, one directive per line:
 *   fmu LIBRARY RESOURCE_URI GUID NAME          an FMU (extracted), numbered from 0 in the order given
 *   connect SRC_FMU SRC_VR DST_FMU DST_VR        a Real connection
 *   record FMU VR                                a Real variable printed in every row
 *   run N_STEPS DT                               stop time N_STEPS * DT
 *
 * Algorithm: instantiate every FMU (logging on), fmi2SetupExperiment(t = 0), enter initialization mode,
 * one pass over the connections in the order given (get the source, set the target), exit initialization
 * mode; then per step, FMU by FMU in the order given: set its inputs from their sources' current values,
 * fmi2DoStep(t, DT) (Gauss-Seidel). Rows (time, recorded values, %.17g) go to stdout as CSV, one at t = 0 and
 * one after each step; log messages to stderr. At the end every FMU is terminated, freed and unloaded.
 *
 * Exit status: 0 success, 1 usage or plan error, 2 a library or function could not be loaded, 3 an FMI call
 * returned fmi2Error or worse (or fmi2Discard from fmi2DoStep).
 */
#include "fdsc_dl.h" /* dlopen, dlsym (LoadLibraryA, GetProcAddress on Windows) */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

#define MAX_FMUS 8
#define MAX_LINKS 256
#define TEXT 4096

typedef struct {
    void *library;
    fmi2Component c;
    char name[256];
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} Fmu;

typedef struct {
    int src, dst;
    fmi2ValueReference src_vr, dst_vr;
} Link;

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

static void *resolve(void *library, const char *name) {
    void *f = dlsym(library, name);
    if (!f) {
        fprintf(stderr, "native_host: cannot resolve %s: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

static int failed(fmi2Status status, const char *what, const Fmu *fmu, double t) {
    if (status > fmi2Warning) {
        fprintf(stderr, "native_host: %s of %s returned status %d at t = %.17g\n", what, fmu->name, (int)status, t);
        return 1;
    }
    return 0;
}

static int transfer(Fmu *fmus, const Link *link, double t) {
    fmi2Real value;
    if (failed(fmus[link->src].get_real(fmus[link->src].c, &link->src_vr, 1, &value), "fmi2GetReal", &fmus[link->src], t))
        return 1;
    return failed(fmus[link->dst].set_real(fmus[link->dst].c, &link->dst_vr, 1, &value), "fmi2SetReal", &fmus[link->dst], t);
}

int main(int argc, char **argv) {
    static Fmu fmus[MAX_FMUS];
    static Link links[MAX_LINKS], records[MAX_LINKS];
    char line[4 * TEXT], library[TEXT], uri[TEXT], guid[TEXT], name[256];
    int n_fmus = 0, n_links = 0, n_records = 0, i, j;
    long n_steps = -1, k;
    double dt = 0.0, t = 0.0;
    FILE *plan;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

    if (argc != 2 || !(plan = fopen(argv[1], "r"))) {
        fprintf(stderr, "usage: %s PLAN (a readable plan file)\n", argv[0]);
        return 1;
    }
    while (fgets(line, sizeof line, plan)) {
        Link l;
        unsigned a, b;
        if (sscanf(line, "fmu %4095s %4095s %4095s %255s", library, uri, guid, name) == 4 && n_fmus < MAX_FMUS) {
            Fmu *f = &fmus[n_fmus];
            f->library = dlopen(library, RTLD_NOW | RTLD_LOCAL);
            if (!f->library) {
                fprintf(stderr, "native_host: dlopen failed: %s\n", dlerror());
                return 2;
            }
            strcpy(f->name, name);
            f->instantiate = (fmi2InstantiateTYPE *)resolve(f->library, "fmi2Instantiate");
            f->setup = (fmi2SetupExperimentTYPE *)resolve(f->library, "fmi2SetupExperiment");
            f->enter = (fmi2EnterInitializationModeTYPE *)resolve(f->library, "fmi2EnterInitializationMode");
            f->exit_init = (fmi2ExitInitializationModeTYPE *)resolve(f->library, "fmi2ExitInitializationMode");
            f->get_real = (fmi2GetRealTYPE *)resolve(f->library, "fmi2GetReal");
            f->set_real = (fmi2SetRealTYPE *)resolve(f->library, "fmi2SetReal");
            f->do_step = (fmi2DoStepTYPE *)resolve(f->library, "fmi2DoStep");
            f->terminate = (fmi2TerminateTYPE *)resolve(f->library, "fmi2Terminate");
            f->free_instance = (fmi2FreeInstanceTYPE *)resolve(f->library, "fmi2FreeInstance");
            f->c = f->instantiate(name, fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2True);
            if (!f->c) {
                fprintf(stderr, "native_host: fmi2Instantiate of %s returned NULL\n", name);
                return 3;
            }
            n_fmus++;
        } else if (sscanf(line, "connect %d %u %d %u", &l.src, &a, &l.dst, &b) == 4 && n_links < MAX_LINKS) {
            if (l.src < 0 || l.src >= n_fmus || l.dst < 0 || l.dst >= n_fmus) {
                fprintf(stderr, "native_host: connection to an undeclared FMU: %s", line);
                return 1;
            }
            l.src_vr = a;
            l.dst_vr = b;
            links[n_links++] = l;
        } else if (sscanf(line, "record %d %u", &l.src, &a) == 2 && n_records < MAX_LINKS) {
            if (l.src < 0 || l.src >= n_fmus) {
                fprintf(stderr, "native_host: record of an undeclared FMU: %s", line);
                return 1;
            }
            l.src_vr = a;
            records[n_records++] = l;
        } else if (sscanf(line, "run %ld %lf", &n_steps, &dt) != 2 && line[0] != '\n') {
            fprintf(stderr, "native_host: cannot read the plan line: %s", line);
            return 1;
        }
    }
    fclose(plan);
    if (n_fmus == 0 || n_steps < 0 || !(dt > 0.0)) {
        fprintf(stderr, "native_host: the plan needs fmu lines and a run line with N_STEPS >= 0, DT > 0\n");
        return 1;
    }

    for (i = 0; i < n_fmus; i++) {
        if (failed(fmus[i].setup(fmus[i].c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment", &fmus[i], t) ||
            failed(fmus[i].enter(fmus[i].c), "fmi2EnterInitializationMode", &fmus[i], t))
            return 3;
    }
    for (j = 0; j < n_links; j++) {
        if (transfer(fmus, &links[j], t)) return 3;
    }
    for (i = 0; i < n_fmus; i++) {
        if (failed(fmus[i].exit_init(fmus[i].c), "fmi2ExitInitializationMode", &fmus[i], t)) return 3;
    }

    printf("time");
    for (j = 0; j < n_records; j++) printf(",%s.vr%u", fmus[records[j].src].name, (unsigned)records[j].src_vr);
    printf("\n");
    for (k = 0;; k++) {
        printf("%.17g", t);
        for (j = 0; j < n_records; j++) {
            fmi2Real value;
            if (failed(fmus[records[j].src].get_real(fmus[records[j].src].c, &records[j].src_vr, 1, &value),
                       "fmi2GetReal", &fmus[records[j].src], t))
                return 3;
            printf(",%.17g", value);
        }
        printf("\n");
        if (k == n_steps) break;
        for (i = 0; i < n_fmus; i++) {
            for (j = 0; j < n_links; j++) {
                if (links[j].dst == i && transfer(fmus, &links[j], t)) return 3;
            }
            if (fmus[i].do_step(fmus[i].c, t, dt, fmi2True) != fmi2OK) {
                fprintf(stderr, "native_host: fmi2DoStep of %s failed at t = %.17g\n", fmus[i].name, t);
                return 3;
            }
        }
        t = (double)(k + 1) * dt;
    }
    for (i = 0; i < n_fmus; i++) {
        if (failed(fmus[i].terminate(fmus[i].c), "fmi2Terminate", &fmus[i], t)) return 3;
        fmus[i].free_instance(fmus[i].c);
        dlclose(fmus[i].library);
    }
    fflush(stdout);
    return 0;
}
