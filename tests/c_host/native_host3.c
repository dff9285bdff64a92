/*
 * A plain FMI 3.0 co-simulation master in C for the native fdsc FMUs (FMI 3.0 build), used by
 * tests/test_native_fmi3.py; native_host.c's algorithm, call for call, in FMI 3.0.
 * No Python anywhere: it runs with an empty environment (env -i) and without LD_PRELOAD.
 *
 *   native_host PLAN
 *
 * PLAN is a text file, one directive per line:
 *   fmu LIBRARY RESOURCE_PATH TOKEN NAME        an FMU (extracted), numbered from 0 in the order given
 *   connect SRC_FMU SRC_VR DST_FMU DST_VR        a Real connection
 *   record FMU VR                                a Real variable printed in every row
 *   run N_STEPS DT                               stop time N_STEPS * DT
 *
 * Algorithm: instantiate every FMU (logging on), fmi3EnterInitializationMode(t = 0),
 * one pass over the connections in the order given (get the source, set the target), exit initialization
 * mode; then per step, FMU by FMU in the order given: set its inputs from their sources' current values,
 * fmi3DoStep(t, DT) (Gauss-Seidel). Rows (time, recorded values, %.17g) go to stdout as CSV, one at t = 0 and
 * one after each step; log messages to stderr. At the end the FMU state of every FMU is taken, serialized,
 * deserialized, set and freed (no effect on the rows), and every FMU is terminated, freed and unloaded.
 *
 * Exit status: 0 success, 1 usage or plan error, 2 a library or function could not be loaded, 3 an FMI call
 * returned fmi3Error or worse (or fmi3Discard from fmi3DoStep).
 */
#include "fdsc_dl.h" /* dlopen, dlsym (LoadLibraryA, GetProcAddress on Windows) */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wstrict-prototypes"
#endif
#include "fmi3FunctionTypes.h"

#define MAX_FMUS 8
#define MAX_LINKS 256
#define TEXT 4096

typedef struct {
    void *library;
    fmi3Instance c;
    char name[256];
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3EnterInitializationModeTYPE *enter;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3GetFloat64TYPE *get_real;
    fmi3SetFloat64TYPE *set_real;
    fmi3DoStepTYPE *do_step;
    fmi3GetFMUStateTYPE *get_state;
    fmi3SetFMUStateTYPE *set_state;
    fmi3FreeFMUStateTYPE *free_state;
    fmi3SerializedFMUStateSizeTYPE *state_size;
    fmi3SerializeFMUStateTYPE *serialize;
    fmi3DeserializeFMUStateTYPE *deserialize;
    fmi3TerminateTYPE *terminate;
    fmi3FreeInstanceTYPE *free_instance;
} Fmu;

typedef struct {
    int src, dst;
    fmi3ValueReference src_vr, dst_vr;
} Link;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    fprintf(stderr, "[%s] status %d %s: %s\n", env ? (const char *)env : "?", (int)status, category ? category : "",
            message ? message : "");
}

static void *resolve(void *library, const char *name) {
    void *f = dlsym(library, name);
    if (!f) {
        fprintf(stderr, "native_host: cannot resolve %s: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

static int failed(fmi3Status status, const char *what, const Fmu *fmu, double t) {
    if (status > fmi3Warning) {
        fprintf(stderr, "native_host: %s of %s returned status %d at t = %.17g\n", what, fmu->name, (int)status, t);
        return 1;
    }
    return 0;
}

static int transfer(Fmu *fmus, const Link *link, double t) {
    fmi3Float64 value;
    if (failed(fmus[link->src].get_real(fmus[link->src].c, &link->src_vr, 1, &value, 1), "fmi3GetFloat64",
               &fmus[link->src], t))
        return 1;
    return failed(fmus[link->dst].set_real(fmus[link->dst].c, &link->dst_vr, 1, &value, 1), "fmi3SetFloat64",
                  &fmus[link->dst], t);
}

/* get, serialize, deserialize, set and free an FMU state: the instance continues unchanged */
static int state_round_trip(Fmu *f, double t) {
    fmi3FMUState state = NULL, copy = NULL;
    size_t size = 0;
    fmi3Byte *bytes;
    int bad;
    if (failed(f->get_state(f->c, &state), "fmi3GetFMUState", f, t) ||
        failed(f->state_size(f->c, state, &size), "fmi3SerializedFMUStateSize", f, t))
        return 1;
    bytes = (fmi3Byte *)malloc(size);
    bad = !bytes || failed(f->serialize(f->c, state, bytes, size), "fmi3SerializeFMUState", f, t) ||
          failed(f->deserialize(f->c, bytes, size, &copy), "fmi3DeserializeFMUState", f, t) ||
          failed(f->set_state(f->c, copy), "fmi3SetFMUState", f, t) ||
          failed(f->free_state(f->c, &copy), "fmi3FreeFMUState", f, t) ||
          failed(f->free_state(f->c, &state), "fmi3FreeFMUState", f, t);
    free(bytes);
    return bad;
}

int main(int argc, char **argv) {
    static Fmu fmus[MAX_FMUS];
    static Link links[MAX_LINKS], records[MAX_LINKS];
    char line[4 * TEXT], library[TEXT], uri[TEXT], guid[TEXT], name[256];
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    int n_fmus = 0, n_links = 0, n_records = 0, i, j;
    long n_steps = -1, k;
    double dt = 0.0, t = 0.0;
    FILE *plan;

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
            f->instantiate = (fmi3InstantiateCoSimulationTYPE *)resolve(f->library, "fmi3InstantiateCoSimulation");
            f->enter = (fmi3EnterInitializationModeTYPE *)resolve(f->library, "fmi3EnterInitializationMode");
            f->exit_init = (fmi3ExitInitializationModeTYPE *)resolve(f->library, "fmi3ExitInitializationMode");
            f->get_real = (fmi3GetFloat64TYPE *)resolve(f->library, "fmi3GetFloat64");
            f->set_real = (fmi3SetFloat64TYPE *)resolve(f->library, "fmi3SetFloat64");
            f->do_step = (fmi3DoStepTYPE *)resolve(f->library, "fmi3DoStep");
            f->get_state = (fmi3GetFMUStateTYPE *)resolve(f->library, "fmi3GetFMUState");
            f->set_state = (fmi3SetFMUStateTYPE *)resolve(f->library, "fmi3SetFMUState");
            f->free_state = (fmi3FreeFMUStateTYPE *)resolve(f->library, "fmi3FreeFMUState");
            f->state_size = (fmi3SerializedFMUStateSizeTYPE *)resolve(f->library, "fmi3SerializedFMUStateSize");
            f->serialize = (fmi3SerializeFMUStateTYPE *)resolve(f->library, "fmi3SerializeFMUState");
            f->deserialize = (fmi3DeserializeFMUStateTYPE *)resolve(f->library, "fmi3DeserializeFMUState");
            f->terminate = (fmi3TerminateTYPE *)resolve(f->library, "fmi3Terminate");
            f->free_instance = (fmi3FreeInstanceTYPE *)resolve(f->library, "fmi3FreeInstance");
            f->c = f->instantiate(name, guid, uri, fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, f->name, logger,
                                  NULL);
            if (!f->c) {
                fprintf(stderr, "native_host: fmi3InstantiateCoSimulation of %s returned NULL\n", name);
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
        if (failed(fmus[i].enter(fmus[i].c, fmi3False, 0.0, 0.0, fmi3False, 0.0), "fmi3EnterInitializationMode",
                   &fmus[i], t))
            return 3;
    }
    for (j = 0; j < n_links; j++) {
        if (transfer(fmus, &links[j], t)) return 3;
    }
    for (i = 0; i < n_fmus; i++) {
        if (failed(fmus[i].exit_init(fmus[i].c), "fmi3ExitInitializationMode", &fmus[i], t)) return 3;
    }

    printf("time");
    for (j = 0; j < n_records; j++) printf(",%s.vr%u", fmus[records[j].src].name, (unsigned)records[j].src_vr);
    printf("\n");
    for (k = 0;; k++) {
        printf("%.17g", t);
        for (j = 0; j < n_records; j++) {
            fmi3Float64 value;
            if (failed(fmus[records[j].src].get_real(fmus[records[j].src].c, &records[j].src_vr, 1, &value, 1),
                       "fmi3GetFloat64", &fmus[records[j].src], t))
                return 3;
            printf(",%.17g", value);
        }
        printf("\n");
        if (k == n_steps) break;
        for (i = 0; i < n_fmus; i++) {
            for (j = 0; j < n_links; j++) {
                if (links[j].dst == i && transfer(fmus, &links[j], t)) return 3;
            }
            if (fmus[i].do_step(fmus[i].c, t, dt, fmi3True, &event, &terminate, &early, &last) != fmi3OK ||
                event || terminate || early || last != t + dt) {
                fprintf(stderr, "native_host: fmi3DoStep of %s failed at t = %.17g\n", fmus[i].name, t);
                return 3;
            }
        }
        t = (double)(k + 1) * dt;
    }
    for (i = 0; i < n_fmus; i++) {
        if (state_round_trip(&fmus[i], t) || failed(fmus[i].terminate(fmus[i].c), "fmi3Terminate", &fmus[i], t))
            return 3;
        fmus[i].free_instance(fmus[i].c);
        dlclose(fmus[i].library);
    }
    fflush(stdout);
    return 0;
}
