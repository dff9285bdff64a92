/* The FMI glue of every native fdsc FMU, written once (the Reference-FMUs' src/ + model.c split).
 *
 * An FmuTable (fmu_support/variables.py) becomes, per FMU, a generated header fdsc_config.h (value
 * references vr_<name>, FDSC_N_VARIABLES, FDSC_VARIABLE_TABLE, FDSC_MODEL_NAME, FDSC_GUID; written by
 * cosim/native_build.py). This layer keeps the instance: values stored by value reference, the mode machine
 * of fmu_support/slave.py (instantiated, initialization mode, step mode, terminated, failed), causality,
 * variability and finiteness checks, logging and the FMU state. It knows nothing of FMI 2 or 3 types:
 * fmi2Functions.c (and later fmi3Functions.c) map the standard's functions onto it.
 *
 * A model adapter (plant_fmu/native/model.c, ...) implements the fdsc_model_* functions declared at the end,
 * with the cores' convention: return 0 on success, nonzero on failure with the reason written into
 * message[message_size], worded as str(exception) of the Python flavour.
 */
#ifndef FDSC_INSTANCE_H
#define FDSC_INSTANCE_H

#include <stddef.h>
#include <stdint.h>

#include "fdsc_config.h"

#if defined(__GNUC__) && !defined(_WIN32)
#define FDSC_INTERNAL __attribute__((visibility("hidden")))
#else
#define FDSC_INTERNAL
#endif

#define FDSC_MESSAGE_SIZE 8192
/* Room for one log message or one failure reason [bytes]; longer texts are cut. */

typedef enum { FDSC_REAL, FDSC_INTEGER, FDSC_BOOLEAN, FDSC_STRING } FdscType;
typedef enum { FDSC_PARAMETER, FDSC_INPUT, FDSC_OUTPUT, FDSC_LOCAL } FdscCausality;
typedef enum { FDSC_FIXED, FDSC_TUNABLE, FDSC_DISCRETE, FDSC_CONTINUOUS, FDSC_CONSTANT } FdscVariability;

/* One row of the variable table (value reference = position). */
typedef struct {
    const char *name;
    FdscType type;
    FdscCausality causality;
    FdscVariability variability;
    const char *unit;         /* "" when the variable has none */
    double real_start;        /* Real */
    int integer_start;        /* Integer, Boolean (0 or 1) */
    const char *string_start; /* String */
} FdscVariable;

/* The modes of fmu_support/slave.py; fdsc_mode_name gives the same words. */
typedef enum {
    FDSC_INSTANTIATED = 0,
    FDSC_INITIALIZATION = 1,
    FDSC_STEPPING = 2,
    FDSC_TERMINATED = 3,
    FDSC_FAILED = 4
} FdscMode;

/* Statuses, numbered as fmi2Status (fmi3Status has the same order). */
typedef enum { FDSC_OK = 0, FDSC_WARNING = 1, FDSC_DISCARD = 2, FDSC_ERROR = 3, FDSC_FATAL = 4 } FdscStatus;

/* The value of one variable; Booleans are stored as integers 0 or 1, Strings in FdscInstance.strings. */
typedef union {
    double real;
    int32_t integer;
} FdscValue;

/* The host's logger as the layer sees it: any function pointer (cast back by the FMI layer that passed it). */
typedef void (*FdscHostLogger)(void);

/* How a message reaches the host: each FMI layer passes one. fmi2Functions.c calls the FMI 2.0 logger as
 * logger(environment, instance name, status, category, "%s", message), fmi3Functions.c the FMI 3.0 one as
 * logMessage(instanceEnvironment, status, category, message): the same message either way. */
typedef void (*FdscLogSink)(FdscHostLogger logger, void *environment, const char *instance_name, int status,
                            const char *category, const char *message);

typedef struct FdscInstance {
    /* environment: not part of an FMU state */
    char *name;          /* instance name */
    char *resource_dir;  /* the FMU's resources folder as a file path, or NULL */
    FdscLogSink sink;      /* how messages reach logger (the FMI layer's) */
    FdscHostLogger logger; /* the host's logger; may be NULL: then nothing is logged */
    void *environment;   /* the host's componentEnvironment */
    int logging_on;      /* debug logging (status OK messages); warnings and errors are always logged */
    void *resources;     /* the adapter's immutable data (e.g. a reference table), owned by the adapter */

    /* state: everything below is saved and restored by fmi2Get/SetFMUstate */
    FdscMode mode;
    double time;          /* the FMU's time [s] */
    int inputs_changed;   /* step mode: direct-feedthrough outputs must be recomputed before a get */
    int provisional_stale; /* initialization mode: parameters or inputs changed since the provisional model */
    FdscValue values[FDSC_N_VARIABLES];
    char *strings[FDSC_N_VARIABLES]; /* String values (owned), NULL for other types */
    char *invalid[FDSC_N_VARIABLES]; /* why a refused (non-finite) value was refused, NULL when valid */
    uint32_t invalid_order[FDSC_N_VARIABLES]; /* insertion order of the refusals (messages joined in it) */
    uint32_t invalid_count;  /* refusals so far (the next order number) */
    char *failure;           /* why the instance is in the failed mode, or NULL */
    unsigned char *model_state; /* the adapter's state struct (no pointers), fdsc_model_state_size() bytes */

    /* scratch */
    unsigned char *saved_model_state; /* the model state before a step, restored when the step fails */
    FdscValue saved_values[FDSC_N_VARIABLES];
} FdscInstance;

/* ---------------------------------------------------------------------------------- the layer's API */
FDSC_INTERNAL extern const FdscVariable fdsc_variables[FDSC_N_VARIABLES];

/* A new instance in the instantiated mode with the start values, or NULL (logged) when the GUID (FMI 3.0:
 * the instantiationToken) is wrong or memory is short. resource_location: the FMU's resources folder as a
 * file URI or (FMI 3.0) a path (may be NULL). */
FDSC_INTERNAL FdscInstance *fdsc_instance_new(const char *name, const char *guid, const char *resource_location,
                                              FdscLogSink sink, FdscHostLogger logger, void *environment,
                                              int logging_on);
FDSC_INTERNAL void fdsc_instance_free(FdscInstance *instance);
FDSC_INTERNAL FdscStatus fdsc_instance_reset(FdscInstance *instance);

FDSC_INTERNAL const char *fdsc_mode_name(FdscMode mode);

/* Log a message (printf-style here; the host's logger gets it as data, "%s"). */
FDSC_INTERNAL void fdsc_log(FdscInstance *instance, FdscStatus status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* FMI's SetDebugLogging: logging_on (0 or 1) is taken; a category other than the five logStatus* and logAll
 * ones is logged and answered with FDSC_ERROR. */
FDSC_INTERNAL FdscStatus fdsc_set_debug_logging(FdscInstance *instance, int logging_on, size_t n,
                                                const char *const categories[]);
/* A function the FMU does not provide: logs "<function> is not supported by <model>: <why>", FDSC_ERROR. */
FDSC_INTERNAL FdscStatus fdsc_unsupported(FdscInstance *instance, const char *function, const char *why);

/* Life cycle, as fmu_support/slave.py: every misuse is logged and answered with FDSC_ERROR. */
FDSC_INTERNAL FdscStatus fdsc_setup_experiment(FdscInstance *instance, double start_time);
FDSC_INTERNAL FdscStatus fdsc_enter_initialization(FdscInstance *instance);
FDSC_INTERNAL FdscStatus fdsc_exit_initialization(FdscInstance *instance);
/* FDSC_OK, FDSC_ERROR (misuse), or FDSC_DISCARD (the step failed; the state is kept). */
FDSC_INTERNAL FdscStatus fdsc_do_step(FdscInstance *instance, double current_time, double step_size);
FDSC_INTERNAL FdscStatus fdsc_terminate(FdscInstance *instance);

/* Get and set by value reference; values of the wrong type or refused are skipped (logged, FDSC_ERROR). */
FDSC_INTERNAL FdscStatus fdsc_get_real(FdscInstance *instance, const uint32_t vr[], size_t n, double value[]);
FDSC_INTERNAL FdscStatus fdsc_get_integer(FdscInstance *instance, const uint32_t vr[], size_t n, int value[]);
FDSC_INTERNAL FdscStatus fdsc_get_boolean(FdscInstance *instance, const uint32_t vr[], size_t n, int value[]);
FDSC_INTERNAL FdscStatus fdsc_get_string(FdscInstance *instance, const uint32_t vr[], size_t n,
                                         const char *value[]);
FDSC_INTERNAL FdscStatus fdsc_set_real(FdscInstance *instance, const uint32_t vr[], size_t n, const double value[]);
FDSC_INTERNAL FdscStatus fdsc_set_integer(FdscInstance *instance, const uint32_t vr[], size_t n, const int value[]);
FDSC_INTERNAL FdscStatus fdsc_set_boolean(FdscInstance *instance, const uint32_t vr[], size_t n, const int value[]);
FDSC_INTERNAL FdscStatus fdsc_set_string(FdscInstance *instance, const uint32_t vr[], size_t n,
                                         const char *const value[]);

/* FMU state: a versioned, checked blob (see fdsc_instance.c) holding the mode, the time, every value, the
 * refusals, the failure and the model's state struct. fdsc_state_save allocates *blob (free()). */
FDSC_INTERNAL FdscStatus fdsc_state_save(FdscInstance *instance, unsigned char **blob, size_t *size);
FDSC_INTERNAL FdscStatus fdsc_state_check(FdscInstance *instance, const unsigned char *blob, size_t size,
                                          const char *caller);
FDSC_INTERNAL FdscStatus fdsc_state_restore(FdscInstance *instance, const unsigned char *blob, size_t size);

/* The FMI functions on FMU state handles (Get/Set/Free, SerializedSize, Serialize, Deserialize): a state is
 * an opaque tagged handle (void *) owning one blob; misuse is logged in the calling FMI function's name. */
FDSC_INTERNAL FdscStatus fdsc_state_get(FdscInstance *instance, void **state);
FDSC_INTERNAL FdscStatus fdsc_state_set(FdscInstance *instance, void *state);
FDSC_INTERNAL FdscStatus fdsc_state_free(FdscInstance *instance, void **state);
FDSC_INTERNAL FdscStatus fdsc_state_size(FdscInstance *instance, void *state, size_t *size);
FDSC_INTERNAL FdscStatus fdsc_state_serialize(FdscInstance *instance, void *state, unsigned char *buffer,
                                              size_t size);
FDSC_INTERNAL FdscStatus fdsc_state_deserialize(FdscInstance *instance, const unsigned char *buffer, size_t size,
                                                void **state);

/* -------------------------------------------------------------------- helpers for the model adapters */
#define FDSC_REAL_VALUE(instance, vr) ((instance)->values[(vr)].real)
#define FDSC_INTEGER_VALUE(instance, vr) ((instance)->values[(vr)].integer)
#define FDSC_BOOLEAN_VALUE(instance, vr) ((instance)->values[(vr)].integer)
#define FDSC_STRING_VALUE(instance, vr) ((const char *)(instance)->strings[(vr)])

/* Write computed Real outputs all or none, as FdscSlave.publish: nonzero (message "output <name> would be
 * <repr>; the outputs keep their last values") when one of them is not finite. */
FDSC_INTERNAL int fdsc_publish(FdscInstance *instance, const uint32_t vr[], const double value[], size_t n,
                               char *message, size_t message_size);

/* A count (>= 0) as an Integer output: count, saturated at 2147483647 (the most an fmi2Integer holds). */
FDSC_INTERNAL void fdsc_publish_count(FdscInstance *instance, uint32_t vr, double count);

/* Variables are appended to the tables (fmu_support/variables.py): an adapter written for the table up to
 * last_known_vr calls this at initialization, so that a parameter appended later (a feature of the Python
 * flavour its C core does not have yet) is refused unless it holds its start value. Nonzero with
 * "<name> = <value> <unit> is not supported by the native <model> yet: it runs with <name> = <start> only". */
FDSC_INTERNAL int fdsc_refuse_new_parameters(const FdscInstance *instance, uint32_t last_known_vr, char *message,
                                             size_t message_size);

/* ------------------------------------------------------------------ implemented by each model adapter */
/* Bytes of the adapter's state struct (no pointers: an FMU state copies it). */
FDSC_INTERNAL size_t fdsc_model_state_size(void);
/* Parameters are final (or provisional, in initialization mode): validate them, set up the core in state,
 * publish the initial outputs. Called at fmi2ExitInitializationMode and for gets in initialization mode. */
FDSC_INTERNAL int fdsc_model_initialize(FdscInstance *instance, void *state, char *message, size_t message_size);
/* Recompute the outputs that depend directly on inputs (called lazily before outputs are read). */
FDSC_INTERNAL int fdsc_model_refresh(FdscInstance *instance, void *state, char *message, size_t message_size);
/* The fdsc_model_refresh of an adapter without direct feedthrough (no inputs, or every output a state or
 * a held value): nothing to recompute. Expand it at file scope, without a semicolon. */
#define FDSC_MODEL_WITHOUT_FEEDTHROUGH                                                                     \
    int fdsc_model_refresh(FdscInstance *instance, void *state, char *message, size_t message_size) {     \
        (void)instance;                                                                                     \
        (void)state;                                                                                        \
        (void)message;                                                                                      \
        (void)message_size;                                                                                 \
        return 0;                                                                                           \
    }
/* Advance from t by dt [s] and publish; on failure the layer restores the state and the values. */
FDSC_INTERNAL int fdsc_model_step(FdscInstance *instance, void *state, double t, double dt, char *message,
                                  size_t message_size);
/* After an FMU state was set in step mode: rebuild what is kept outside the state (instance->resources). */
FDSC_INTERNAL int fdsc_model_restore(FdscInstance *instance, void *state, char *message, size_t message_size);
/* Free instance->resources (at reset and free). */
FDSC_INTERNAL void fdsc_model_release(FdscInstance *instance);

#endif
