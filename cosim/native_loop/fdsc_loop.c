/* The compiled stepping loop of cosim.native_loop: a chunk of communication steps of a wired system of
 * FMI 2.0 and FMI 3.0 co-simulation FMUs (either, or both mixed), through the fmi2/fmi3 functions of the
 * instances the master loaded with fmpy.
 *
 * It runs the plan the Python coupling (cosim/couplings.py) would run, operation by operation: every FMU
 * whose point it is steps (Coupling.step_all), then the coupling's exchange after the step as a list of
 * copies between port buffers (wiring.apply_plan) and batched get/set calls (FmuInstance.transfer), then
 * the row of a due point is recorded into the recorder's numpy buffer (Recorder.record). Values move
 * through the same buffers the Python path uses, with the same arithmetic (factor * value + offset, two
 * roundings: fdsc_fp.h), so its results equal the Python master's bit for bit.
 *
 * A call fails as in FmuInstance.check: a status worse than warning, or an error the FMU logged (the
 * host's logger callback sets the instance's error flag). The loop stops there and reports the instance,
 * the call and the communication point; the Python side raises the MasterError the Python path raises.
 * An fmi3DoStep that passes that check but sets terminateSimulation stops the loop too
 * (FDSC_LOOP_TERMINATED), as Fmi3Instance.do_step does; its other flags are ignored there as well.
 *
 * C99, libc only. Nothing here is global or static mutable: the plan and the outcome belong to the caller.
 */
#define _POSIX_C_SOURCE 199309L
#include "fdsc_fp.h"

#include <stddef.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#if defined(__GNUC__)
#define FDSC_LOOP_EXPORT __attribute__((visibility("default")))
#else
#define FDSC_LOOP_EXPORT
#endif

#define FDSC_LOOP_ABI_VERSION 2

/* element type of a buffer: double (fmi2Real, fmi3Float64), int (fmi2Integer, fmi2Boolean, fmi3Int32),
 * one byte (fmi3Boolean, read and written as unsigned char); and of a copy, both sides' types */
enum {
    FDSC_LOOP_REAL = 0,
    FDSC_LOOP_INTEGER = 1,
    FDSC_LOOP_BOOLEAN = 2,
    FDSC_LOOP_INTEGER_TO_BOOLEAN = 3, /* copy only: an fmi2Boolean into an fmi3Boolean (numpy: v != 0) */
    FDSC_LOOP_BOOLEAN_TO_INTEGER = 4 /* copy only: an fmi3Boolean into an fmi2Boolean (numpy: the byte) */
};

/* the fmi2/fmi3 call of a port */
enum {
    FDSC_LOOP_GET_REAL = 0,
    FDSC_LOOP_SET_REAL = 1,
    FDSC_LOOP_GET_INTEGER = 2,
    FDSC_LOOP_SET_INTEGER = 3,
    FDSC_LOOP_GET_BOOLEAN = 4,
    FDSC_LOOP_SET_BOOLEAN = 5,
    FDSC_LOOP_GET_FLOAT64 = 6,
    FDSC_LOOP_SET_FLOAT64 = 7,
    FDSC_LOOP_GET_INT32 = 8,
    FDSC_LOOP_SET_INT32 = 9,
    FDSC_LOOP_GET_BOOLEAN3 = 10,
    FDSC_LOOP_SET_BOOLEAN3 = 11
};

/* operation codes */
enum { FDSC_LOOP_STEP = 0, FDSC_LOOP_TRANSFER = 1, FDSC_LOOP_COPY = 2 };

/* what fdsc_loop_advance returns */
enum { FDSC_LOOP_DONE = 0, FDSC_LOOP_FAILED = 1, FDSC_LOOP_BAD_PLAN = 2, FDSC_LOOP_TERMINATED = 3 };

/* a function pointer of any type (ISO C converts between function pointer types, not to void *) */
typedef void (*FdscLoopFunction)(void);

typedef struct {
    void *component; /* fmi2Component or fmi3Instance */
    FdscLoopFunction do_step; /* fmi2DoStepTYPE * or fmi3DoStepTYPE * */
    const int *error_logged; /* nonzero once the instance logged a message with status error or worse */
    double step_time; /* [s] spent in fmi2DoStep / fmi3DoStep, accumulated */
    double io_time; /* [s] spent in the get/set calls, accumulated */
    int fmi3; /* nonzero: an FMI 3.0 instance (do_step is fmi3DoStep) */
} FdscLoopInstance;

typedef struct {
    int instance;
    int call; /* FDSC_LOOP_GET_REAL ... FDSC_LOOP_SET_BOOLEAN3 */
    FdscLoopFunction function; /* the fmi2Get/Set or fmi3Get/Set function of the instance */
    const fmi2ValueReference *value_references; /* fmi3ValueReference is the same type (the ABI check) */
    size_t size;
    void *values; /* double[], int[] or fmi3Boolean[] */
} FdscLoopPort;

typedef struct {
    int type; /* FDSC_LOOP_REAL, _INTEGER, _BOOLEAN (both sides), _INTEGER_TO_BOOLEAN, _BOOLEAN_TO_INTEGER */
    const void *source;
    const int *source_indices;
    void *target;
    const int *target_indices;
    size_t size;
    const double *factor; /* NULL: plain copy; else target = source * factor + offset (Real only) */
    const double *offset;
} FdscLoopCopy;

typedef struct {
    int code; /* FDSC_LOOP_STEP, FDSC_LOOP_TRANSFER, FDSC_LOOP_COPY */
    int multiple; /* runs only at points k with k % multiple == 0 (1: always) */
    int first; /* STEP: the instance; TRANSFER: its first port; COPY: the first copy */
    int count; /* TRANSFER: ports (all of one instance); COPY: copies */
    double step; /* STEP: the instance's communication step [s] */
} FdscLoopOp;

typedef struct {
    int type; /* of the port buffer */
    const void *source;
    const int *source_indices;
    const int *columns; /* columns of the row (column 0 is the time) */
    size_t size;
} FdscLoopRecord;

typedef struct {
    FdscLoopInstance *instances;
    size_t n_instances;
    const FdscLoopPort *ports;
    size_t n_ports;
    const FdscLoopCopy *copies;
    size_t n_copies;
    const FdscLoopOp *step_ops; /* at point k, from t_k */
    size_t n_step_ops;
    const FdscLoopOp *after_ops; /* at point k + 1, once the FMUs stepped to t_{k+1} */
    size_t n_after_ops;
    const FdscLoopRecord *records;
    size_t n_records;
    double start_time; /* [s] */
    double step; /* [s] */
    double stamp_lag; /* [s] a row of point k is stamped t_k - stamp_lag */
    const unsigned char *due; /* per point 0..n_points-1: record a row there */
    long long n_points;
    double *rows; /* row_capacity x n_columns, row major */
    long long row_capacity;
    long long n_columns;
    int timing; /* accumulate step_time and io_time */
} FdscLoopPlan;

typedef struct {
    long long position; /* the last point reached (Coupling.position) */
    long long rows; /* rows recorded: in, the recorder's count; out, the new count */
    int status; /* of the failed call */
    int instance; /* that failed (or asked to terminate) */
    int port; /* the failed port, -1: fmi2DoStep / fmi3DoStep */
    long long point; /* the failed call ran at t = start_time + point * step */
} FdscLoopOutcome;

FDSC_LOOP_EXPORT int fdsc_loop_abi(size_t *sizes, size_t n);
FDSC_LOOP_EXPORT int fdsc_loop_advance(const FdscLoopPlan *plan, long long k, long long count,
                                       FdscLoopOutcome *outcome);

/* ABI check for the ctypes side: the version, then the sizes of the structures (in declaration order),
 * of a value reference (FMI 2.0, FMI 3.0) and of an fmi3Boolean */
int fdsc_loop_abi(size_t *sizes, size_t n) {
    size_t all[10];
    size_t i;
    all[0] = sizeof(FdscLoopInstance);
    all[1] = sizeof(FdscLoopPort);
    all[2] = sizeof(FdscLoopCopy);
    all[3] = sizeof(FdscLoopOp);
    all[4] = sizeof(FdscLoopRecord);
    all[5] = sizeof(FdscLoopPlan);
    all[6] = sizeof(FdscLoopOutcome);
    all[7] = sizeof(fmi2ValueReference);
    all[8] = sizeof(fmi3ValueReference);
    all[9] = sizeof(fmi3Boolean);
    for (i = 0; i < n && i < 10; i++) {
        sizes[i] = all[i];
    }
    return FDSC_LOOP_ABI_VERSION;
}

static double now(int timing) {
#if defined(CLOCK_MONOTONIC)
    struct timespec ts;
    if (!timing || clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        return 0.0;
    }
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#else
    return timing ? (double)clock() / (double)CLOCKS_PER_SEC : 0.0;
#endif
}

static int call_port(const FdscLoopPort *port, void *component) {
    switch (port->call) {
    case FDSC_LOOP_GET_REAL:
        return ((fmi2GetRealTYPE *)port->function)(component, port->value_references, port->size,
                                                   (fmi2Real *)port->values);
    case FDSC_LOOP_SET_REAL:
        return ((fmi2SetRealTYPE *)port->function)(component, port->value_references, port->size,
                                                   (const fmi2Real *)port->values);
    case FDSC_LOOP_GET_INTEGER:
        return ((fmi2GetIntegerTYPE *)port->function)(component, port->value_references, port->size,
                                                      (fmi2Integer *)port->values);
    case FDSC_LOOP_SET_INTEGER:
        return ((fmi2SetIntegerTYPE *)port->function)(component, port->value_references, port->size,
                                                      (const fmi2Integer *)port->values);
    case FDSC_LOOP_GET_BOOLEAN:
        return ((fmi2GetBooleanTYPE *)port->function)(component, port->value_references, port->size,
                                                      (fmi2Boolean *)port->values);
    case FDSC_LOOP_SET_BOOLEAN:
        return ((fmi2SetBooleanTYPE *)port->function)(component, port->value_references, port->size,
                                                      (const fmi2Boolean *)port->values);
    /* FMI 3.0: nValues after the values, one value per variable (scalars) */
    case FDSC_LOOP_GET_FLOAT64:
        return ((fmi3GetFloat64TYPE *)port->function)(component, port->value_references, port->size,
                                                      (fmi3Float64 *)port->values, port->size);
    case FDSC_LOOP_SET_FLOAT64:
        return ((fmi3SetFloat64TYPE *)port->function)(component, port->value_references, port->size,
                                                      (const fmi3Float64 *)port->values, port->size);
    case FDSC_LOOP_GET_INT32:
        return ((fmi3GetInt32TYPE *)port->function)(component, port->value_references, port->size,
                                                    (fmi3Int32 *)port->values, port->size);
    case FDSC_LOOP_SET_INT32:
        return ((fmi3SetInt32TYPE *)port->function)(component, port->value_references, port->size,
                                                    (const fmi3Int32 *)port->values, port->size);
    case FDSC_LOOP_GET_BOOLEAN3:
        return ((fmi3GetBooleanTYPE *)port->function)(component, port->value_references, port->size,
                                                      (fmi3Boolean *)port->values, port->size);
    default:
        return ((fmi3SetBooleanTYPE *)port->function)(component, port->value_references, port->size,
                                                      (const fmi3Boolean *)port->values, port->size);
    }
}

/* One fmi2DoStep or fmi3DoStep; *terminate: the FMU asked to end the simulation (FMI 3.0). */
static int do_step(const FdscLoopInstance *instance, double t, double step, int *terminate) {
    if (instance->fmi3) {
        fmi3Boolean event_handling_needed = fmi3False;
        fmi3Boolean terminate_simulation = fmi3False;
        fmi3Boolean early_return = fmi3False;
        fmi3Float64 last_successful_time = 0.0;
        int status = ((fmi3DoStepTYPE *)instance->do_step)(instance->component, t, step, fmi3True,
                                                           &event_handling_needed, &terminate_simulation,
                                                           &early_return, &last_successful_time);
        *terminate = terminate_simulation ? 1 : 0;
        return status;
    }
    *terminate = 0;
    return ((fmi2DoStepTYPE *)instance->do_step)(instance->component, t, step, fmi2True);
}

static void copy_values(const FdscLoopCopy *copy) {
    size_t i;
    if (copy->type == FDSC_LOOP_INTEGER) {
        const int *source = (const int *)copy->source;
        int *target = (int *)copy->target;
        for (i = 0; i < copy->size; i++) {
            target[copy->target_indices[i]] = source[copy->source_indices[i]];
        }
        return;
    }
    if (copy->type == FDSC_LOOP_BOOLEAN) {
        const unsigned char *source = (const unsigned char *)copy->source;
        unsigned char *target = (unsigned char *)copy->target;
        for (i = 0; i < copy->size; i++) {
            target[copy->target_indices[i]] = source[copy->source_indices[i]];
        }
        return;
    }
    if (copy->type == FDSC_LOOP_INTEGER_TO_BOOLEAN) {
        const int *source = (const int *)copy->source;
        unsigned char *target = (unsigned char *)copy->target;
        for (i = 0; i < copy->size; i++) {
            target[copy->target_indices[i]] = (unsigned char)(source[copy->source_indices[i]] != 0);
        }
        return;
    }
    if (copy->type == FDSC_LOOP_BOOLEAN_TO_INTEGER) {
        const unsigned char *source = (const unsigned char *)copy->source;
        int *target = (int *)copy->target;
        for (i = 0; i < copy->size; i++) {
            target[copy->target_indices[i]] = (int)source[copy->source_indices[i]];
        }
        return;
    }
    {
        const double *source = (const double *)copy->source;
        double *target = (double *)copy->target;
        if (copy->factor == NULL) {
            for (i = 0; i < copy->size; i++) {
                target[copy->target_indices[i]] = source[copy->source_indices[i]];
            }
        } else {
            /* numpy: (source[si] * factor) + offset, each rounded */
            for (i = 0; i < copy->size; i++) {
                double scaled = source[copy->source_indices[i]] * copy->factor[i];
                target[copy->target_indices[i]] = scaled + copy->offset[i];
            }
        }
    }
}

/* Run the operations of one point; 0, or FDSC_LOOP_FAILED / FDSC_LOOP_TERMINATED with the call in outcome. */
static int run_ops(const FdscLoopPlan *plan, const FdscLoopOp *ops, size_t n_ops, long long point, double t,
                   FdscLoopOutcome *outcome) {
    size_t i;
    int j;
    for (i = 0; i < n_ops; i++) {
        const FdscLoopOp *op = &ops[i];
        if (op->multiple > 1 && point % op->multiple != 0) {
            continue;
        }
        if (op->code == FDSC_LOOP_COPY) {
            for (j = 0; j < op->count; j++) {
                copy_values(&plan->copies[op->first + j]);
            }
        } else if (op->code == FDSC_LOOP_STEP) {
            FdscLoopInstance *instance = &plan->instances[op->first];
            double started = now(plan->timing);
            int terminate;
            int status = do_step(instance, t, op->step, &terminate);
            if (plan->timing) {
                instance->step_time += now(1) - started;
            }
            if (status > fmi2Warning || *instance->error_logged || terminate) {
                /* a failed call first, as in Fmi3Instance.do_step: then the request to terminate */
                int failed = status > fmi2Warning || *instance->error_logged;
                outcome->status = status;
                outcome->instance = op->first;
                outcome->port = -1;
                outcome->point = point;
                return failed ? FDSC_LOOP_FAILED : FDSC_LOOP_TERMINATED;
            }
        } else {
            const FdscLoopPort *first = &plan->ports[op->first];
            FdscLoopInstance *instance = &plan->instances[first->instance];
            double started = now(plan->timing);
            for (j = 0; j < op->count; j++) {
                int status = call_port(first + j, instance->component);
                if (status > fmi2Warning || *instance->error_logged) {
                    if (plan->timing) {
                        instance->io_time += now(1) - started;
                    }
                    outcome->status = status;
                    outcome->instance = first->instance;
                    outcome->port = op->first + j;
                    outcome->point = point;
                    return FDSC_LOOP_FAILED;
                }
            }
            if (plan->timing) {
                instance->io_time += now(1) - started;
            }
        }
    }
    return FDSC_LOOP_DONE;
}

static void record_row(const FdscLoopPlan *plan, double *row, double time) {
    size_t r;
    size_t i;
    row[0] = time;
    for (r = 0; r < plan->n_records; r++) {
        const FdscLoopRecord *record = &plan->records[r];
        if (record->type == FDSC_LOOP_INTEGER) {
            const int *source = (const int *)record->source;
            for (i = 0; i < record->size; i++) {
                row[record->columns[i]] = (double)source[record->source_indices[i]];
            }
        } else if (record->type == FDSC_LOOP_BOOLEAN) {
            const unsigned char *source = (const unsigned char *)record->source;
            for (i = 0; i < record->size; i++) {
                row[record->columns[i]] = (double)source[record->source_indices[i]];
            }
        } else {
            const double *source = (const double *)record->source;
            for (i = 0; i < record->size; i++) {
                row[record->columns[i]] = source[record->source_indices[i]];
            }
        }
    }
}

/* Take count communication steps from point k (Coupling.advance): outcome->position is the last point
 * reached and outcome->rows the rows recorded so far (pass the recorder's count in). */
int fdsc_loop_advance(const FdscLoopPlan *plan, long long k, long long count, FdscLoopOutcome *outcome) {
    long long point;
    outcome->position = k;
    if (k < 0 || count < 0 || k + count >= plan->n_points || outcome->rows < 0) {
        return FDSC_LOOP_BAD_PLAN;
    }
    for (point = k; point < k + count; point++) {
        double t = plan->start_time + (double)point * plan->step;
        int done;
        outcome->position = point;
        done = run_ops(plan, plan->step_ops, plan->n_step_ops, point, t, outcome);
        if (done != FDSC_LOOP_DONE) {
            return done;
        }
        outcome->position = point + 1;
        t = plan->start_time + (double)(point + 1) * plan->step;
        done = run_ops(plan, plan->after_ops, plan->n_after_ops, point + 1, t, outcome);
        if (done != FDSC_LOOP_DONE) {
            return done;
        }
        if (plan->due[point + 1]) {
            if (outcome->rows >= plan->row_capacity) {
                return FDSC_LOOP_BAD_PLAN;
            }
            record_row(plan, plan->rows + outcome->rows * plan->n_columns, t - plan->stamp_lag);
            outcome->rows++;
        }
    }
    return FDSC_LOOP_DONE;
}
