/* The FMI glue written once: instance, values by value reference, mode machine, checks, logging, state.
 *
 * Rules and messages follow fmu_support/slave.py (FdscSlave) word for word where it has them, with values
 * quoted by fdsc_repr as Python's {x!r} does; unlike pythonfmu, every misuse is also answered with an error
 * status. No mutable globals: everything lives in the instance (the variable table is const).
 */
#include "fdsc_fp.h"

#include "fdsc_instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fdsc_repr.h"

/* The FMI version's words in messages; fdsc_config.h of an FMI 3.0 build defines them ("fmi3", "Float64",
 * "Int32", "FMUState", "instantiationToken"), so that both flavours log the same messages in their terms. */
#ifndef FDSC_API
#define FDSC_API "fmi2" /* prefix of the FMI function names */
#endif
#ifndef FDSC_REAL_NAME
#define FDSC_REAL_NAME "Real"
#endif
#define FDSC_MAX_STEP 10.0
/* the largest communication step every fdsc FMU accepts [s] (fmu_support/slave.py MAX_COMMUNICATION_STEP) */

#ifndef FDSC_INTEGER_NAME
#define FDSC_INTEGER_NAME "Integer"
#endif
#ifndef FDSC_STATE_NAME
#define FDSC_STATE_NAME "FMUstate"
#endif
#ifndef FDSC_DESERIALIZE_NAME
#define FDSC_DESERIALIZE_NAME "DeSerialize" /* FMI 3.0: "Deserialize" */
#endif
#ifndef FDSC_STATE_TAG
#define FDSC_STATE_TAG "FDST" /* the tag of a state handle (FMI 3.0: "FDS3"), as a big-endian uint32 */
#endif
#ifndef FDSC_TOKEN_NAME
#define FDSC_TOKEN_NAME "GUID"
#endif
#ifndef FDSC_INSTANTIATE_NAME
#define FDSC_INSTANTIATE_NAME FDSC_API "Instantiate"
#endif

#define TIME_TOLERANCE 1e-9
/* Relative mismatch allowed between the master's communication point and the FMU's own time [-]
 * (fmu_support.slave.TIME_TOLERANCE). */

const FdscVariable fdsc_variables[FDSC_N_VARIABLES] = FDSC_VARIABLE_TABLE;

static const char *const TYPE_NAMES[] = {FDSC_REAL_NAME, FDSC_INTEGER_NAME, "Boolean", "String"};
static const char *const CAUSALITY_NAMES[] = {"parameter", "input", "output", "local"};

/* ------------------------------------------------------------------------------------------ helpers */
const char *fdsc_mode_name(FdscMode mode) {
    switch (mode) {
    case FDSC_INSTANTIATED:
        return "instantiated";
    case FDSC_INITIALIZATION:
        return "initialization mode";
    case FDSC_STEPPING:
        return "step mode";
    case FDSC_TERMINATED:
        return "terminated";
    case FDSC_FAILED:
        return "failed";
    }
    return "an unknown mode";
}

static char *copy_text(const char *text) {
    size_t n = strlen(text) + 1;
    char *out = (char *)malloc(n);
    if (out) {
        memcpy(out, text, n);
    }
    return out;
}

static const char *category_of(FdscStatus status) {
    switch (status) {
    case FDSC_WARNING:
        return "logStatusWarning";
    case FDSC_DISCARD:
        return "logStatusDiscard";
    case FDSC_ERROR:
        return "logStatusError";
    case FDSC_FATAL:
        return "logStatusFatal";
    default:
        return "logAll";
    }
}

void fdsc_log(FdscInstance *instance, FdscStatus status, const char *format, ...) {
    char text[FDSC_MESSAGE_SIZE];
    va_list args;
    if (!instance || !instance->sink || !instance->logger || (status == FDSC_OK && !instance->logging_on)) {
        return;
    }
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    /* the message is data, never the format */
    instance->sink(instance->logger, instance->environment, instance->name, (int)status, category_of(status), text);
}

FdscStatus fdsc_set_debug_logging(FdscInstance *instance, int logging_on, size_t n, const char *const categories[]) {
    static const char *const known[] = {"logStatusWarning", "logStatusDiscard", "logStatusError",
                                        "logStatusFatal", "logAll"};
    size_t i, k;
    FdscStatus status = FDSC_OK;
    if (n > 0 && !categories) {
        fdsc_log(instance, FDSC_ERROR, FDSC_API "SetDebugLogging: the category array is NULL");
        return FDSC_ERROR;
    }
    for (i = 0; i < n; i++) {
        int found = 0;
        for (k = 0; k < sizeof known / sizeof known[0]; k++) {
            found |= categories[i] && strcmp(categories[i], known[k]) == 0;
        }
        if (!found) {
            fdsc_log(instance, FDSC_ERROR, FDSC_API "SetDebugLogging: unknown log category %s",
                     categories[i] ? categories[i] : "NULL");
            status = FDSC_ERROR;
        }
    }
    instance->logging_on = logging_on;
    return status;
}

FdscStatus fdsc_unsupported(FdscInstance *instance, const char *function, const char *why) {
    fdsc_log(instance, FDSC_ERROR, "%s is not supported by %s: %s", function, FDSC_MODEL_NAME, why);
    return FDSC_ERROR;
}

static FdscStatus fail(FdscInstance *instance, const char *message) {
    free(instance->failure);
    instance->failure = copy_text(message);
    instance->mode = FDSC_FAILED;
    fdsc_log(instance, FDSC_ERROR, "%s", message);
    return FDSC_ERROR;
}

/* Percent-decoded path of a file URI (file:///p, file://localhost/p, file:/p; FMI 2.0) or a plain absolute
 * path, taken as it is (FMI 3.0's resourcePath). */
static char *uri_to_path(const char *uri) {
    const char *p;
    char *out, *q;
    int decode;
    if (!uri || !*uri) {
        return NULL;
    }
    decode = uri[0] != '/';
    if (strncmp(uri, "file://localhost/", 17) == 0) {
        p = uri + 16;
    } else if (strncmp(uri, "file:///", 8) == 0) {
        p = uri + 7;
    } else if (strncmp(uri, "file:/", 6) == 0) {
        p = uri + 5;
    } else if (uri[0] == '/') {
        p = uri;
    } else {
        return NULL;
    }
    /* file:///C:/x -> C:/x */
    if (p[0] == '/' && p[1] && p[2] == ':' && ((p[1] >= 'A' && p[1] <= 'Z') || (p[1] >= 'a' && p[1] <= 'z'))) {
        p++;
    }
    out = (char *)malloc(strlen(p) + 1);
    if (!out) {
        return NULL;
    }
    for (q = out; *p; p++) {
        int hi, lo;
        if (decode && p[0] == '%' && p[1] && p[2]) {
            hi = p[1] >= 'a' ? p[1] - 'a' + 10 : p[1] >= 'A' ? p[1] - 'A' + 10 : p[1] - '0';
            lo = p[2] >= 'a' ? p[2] - 'a' + 10 : p[2] >= 'A' ? p[2] - 'A' + 10 : p[2] - '0';
            if (hi >= 0 && hi < 16 && lo >= 0 && lo < 16 && (hi || lo)) {
                *q++ = (char)(hi * 16 + lo);
                p += 2;
                continue;
            }
        }
        *q++ = *p;
    }
    while (q > out + 1 && q[-1] == '/') {
        q--;
    }
    *q = '\0';
    return out;
}

/* ------------------------------------------------------------------------------------ life cycle */
static void clear_values(FdscInstance *instance) {
    size_t vr;
    for (vr = 0; vr < FDSC_N_VARIABLES; vr++) {
        free(instance->strings[vr]);
        instance->strings[vr] = NULL;
        free(instance->invalid[vr]);
        instance->invalid[vr] = NULL;
        instance->invalid_order[vr] = 0;
    }
    free(instance->failure);
    instance->failure = NULL;
    instance->invalid_count = 0;
}

static int start_values(FdscInstance *instance) {
    size_t vr;
    for (vr = 0; vr < FDSC_N_VARIABLES; vr++) {
        const FdscVariable *v = &fdsc_variables[vr];
        memset(&instance->values[vr], 0, sizeof instance->values[vr]);
        if (v->type == FDSC_REAL) {
            instance->values[vr].real = v->real_start;
        } else if (v->type == FDSC_STRING) {
            instance->strings[vr] = copy_text(v->string_start ? v->string_start : "");
            if (!instance->strings[vr]) {
                return 1;
            }
        } else {
            instance->values[vr].integer = v->integer_start;
        }
    }
    instance->mode = FDSC_INSTANTIATED;
    instance->time = 0.0;
    instance->inputs_changed = 1;
    instance->provisional_stale = 1;
    memset(instance->model_state, 0, fdsc_model_state_size());
    return 0;
}

FdscInstance *fdsc_instance_new(const char *name, const char *guid, const char *resource_location,
                                FdscLogSink sink, FdscHostLogger logger, void *environment, int logging_on) {
    FdscInstance probe;
    FdscInstance *instance;
    size_t state_size = fdsc_model_state_size();
    memset(&probe, 0, sizeof probe);
    probe.name = (char *)(name ? name : "?");
    probe.sink = sink;
    probe.logger = logger;
    probe.environment = environment;
    if (!name) {
        fdsc_log(&probe, FDSC_ERROR, FDSC_INSTANTIATE_NAME ": the instance name must not be NULL");
        return NULL;
    }
    if (!guid || strcmp(guid, FDSC_GUID) != 0) {
        fdsc_log(&probe, FDSC_ERROR,
                 FDSC_INSTANTIATE_NAME ": " FDSC_TOKEN_NAME " %s does not match %s's " FDSC_TOKEN_NAME
                          " %s (a modelDescription.xml of another build?)",
                 guid ? guid : "NULL", FDSC_MODEL_NAME, FDSC_GUID);
        return NULL;
    }
    instance = (FdscInstance *)calloc(1, sizeof *instance);
    if (!instance) {
        fdsc_log(&probe, FDSC_ERROR, FDSC_INSTANTIATE_NAME ": out of memory");
        return NULL;
    }
    instance->sink = sink;
    instance->logger = logger;
    instance->environment = environment;
    instance->logging_on = logging_on;
    instance->name = copy_text(name);
    instance->resource_dir = uri_to_path(resource_location);
    instance->model_state = (unsigned char *)calloc(1, state_size ? state_size : 1);
    instance->saved_model_state = (unsigned char *)calloc(1, state_size ? state_size : 1);
    if (!instance->name || !instance->model_state || !instance->saved_model_state || start_values(instance)) {
        fdsc_log(&probe, FDSC_ERROR, FDSC_INSTANTIATE_NAME ": out of memory");
        fdsc_instance_free(instance);
        return NULL;
    }
    return instance;
}

void fdsc_instance_free(FdscInstance *instance) {
    if (!instance) {
        return;
    }
    fdsc_model_release(instance);
    clear_values(instance);
    free(instance->model_state);
    free(instance->saved_model_state);
    free(instance->resource_dir);
    free(instance->name);
    free(instance);
}

FdscStatus fdsc_instance_reset(FdscInstance *instance) {
    fdsc_model_release(instance);
    clear_values(instance);
    if (start_values(instance)) {
        return fail(instance, FDSC_API "Reset: out of memory");
    }
    return FDSC_OK;
}

FdscStatus fdsc_setup_experiment(FdscInstance *instance, double start_time) {
    char repr[FDSC_REPR_SIZE];
    char message[FDSC_MESSAGE_SIZE];
    if (instance->mode != FDSC_INSTANTIATED) {
        fdsc_log(instance, FDSC_ERROR, FDSC_API "SetupExperiment is only allowed after instantiation, not in %s",
                 fdsc_mode_name(instance->mode));
        return FDSC_ERROR;
    }
    if (!isfinite(start_time)) {
        snprintf(message, sizeof message, "startTime must be finite, got %s", fdsc_repr(start_time, repr));
        return fail(instance, message);
    }
    instance->time = start_time;
    return FDSC_OK;
}

FdscStatus fdsc_enter_initialization(FdscInstance *instance) {
    if (instance->mode != FDSC_INSTANTIATED) {
        fdsc_log(instance, FDSC_ERROR, FDSC_API "EnterInitializationMode is not allowed in %s",
                 fdsc_mode_name(instance->mode));
        return FDSC_ERROR;
    }
    instance->mode = FDSC_INITIALIZATION;
    instance->provisional_stale = 1;
    return FDSC_OK;
}

/* The refusals joined with "; " in the order they were made (the Python flavour's dict order). */
static size_t join_invalid(const FdscInstance *instance, char *out, size_t size) {
    size_t count = 0, used = 0, vr;
    uint32_t last = 0;
    out[0] = '\0';
    for (;;) {
        size_t best = FDSC_N_VARIABLES;
        for (vr = 0; vr < FDSC_N_VARIABLES; vr++) {
            if (instance->invalid[vr] && instance->invalid_order[vr] >= last &&
                (best == FDSC_N_VARIABLES || instance->invalid_order[vr] < instance->invalid_order[best])) {
                best = vr;
            }
        }
        if (best == FDSC_N_VARIABLES) {
            break;
        }
        if (used < size) {
            used += (size_t)snprintf(out + used, size - used, "%s%s", count ? "; " : "", instance->invalid[best]);
        }
        count++;
        last = instance->invalid_order[best] + 1;
    }
    return count;
}

/* Bring outputs up to date before a get: the provisional model in initialization mode, the direct
 * feedthrough in step mode (FdscSlave._refresh). */
static FdscStatus refresh(FdscInstance *instance) {
    char message[FDSC_MESSAGE_SIZE];
    int rc;
    message[0] = '\0';
    if (instance->mode == FDSC_INITIALIZATION && instance->provisional_stale) {
        rc = fdsc_model_initialize(instance, instance->model_state, message, sizeof message);
        if (!rc) {
            rc = fdsc_model_refresh(instance, instance->model_state, message, sizeof message);
        }
        if (rc) {
            fdsc_log(instance, FDSC_ERROR, "computing the initial outputs of %s failed: %s", instance->name,
                     message);
            return FDSC_ERROR;
        }
        instance->provisional_stale = 0;
    } else if (instance->mode == FDSC_STEPPING && instance->inputs_changed) {
        instance->inputs_changed = 0;
        if (fdsc_model_refresh(instance, instance->model_state, message, sizeof message)) {
            fdsc_log(instance, FDSC_ERROR, "computing the outputs of %s failed: %s", instance->name, message);
            return FDSC_ERROR;
        }
    }
    return FDSC_OK;
}

FdscStatus fdsc_exit_initialization(FdscInstance *instance) {
    char message[FDSC_MESSAGE_SIZE];
    char reason[FDSC_MESSAGE_SIZE];
    if (instance->mode != FDSC_INITIALIZATION) {
        fdsc_log(instance, FDSC_ERROR, FDSC_API "ExitInitializationMode is not allowed in %s",
                 fdsc_mode_name(instance->mode));
        return FDSC_ERROR;
    }
    if (join_invalid(instance, message, sizeof message)) {
        return fail(instance, message);
    }
    reason[0] = '\0';
    if (fdsc_model_initialize(instance, instance->model_state, reason, sizeof reason)) {
        snprintf(message, sizeof message, "initialization of %s failed: %s", instance->name, reason);
        return fail(instance, message);
    }
    instance->mode = FDSC_STEPPING;
    instance->inputs_changed = 1;
    instance->provisional_stale = 0;
    return refresh(instance);
}

FdscStatus fdsc_do_step(FdscInstance *instance, double current_time, double step_size) {
    char message[FDSC_MESSAGE_SIZE];
    char a[FDSC_REPR_SIZE], b[FDSC_REPR_SIZE];
    double scale;
    size_t state_size;
    int inputs_changed;
    if (instance->mode != FDSC_STEPPING) {
        int failed = instance->mode == FDSC_FAILED && instance->failure;
        fdsc_log(instance, FDSC_ERROR, FDSC_API "DoStep is not allowed in %s%s%s", fdsc_mode_name(instance->mode),
                 failed ? ": " : "", failed ? instance->failure : "");
        return FDSC_ERROR;
    }
    if (!(isfinite(step_size) && step_size > 0.0)) {
        fdsc_log(instance, FDSC_ERROR, "communication step size must be > 0 s and finite, got %s",
                 fdsc_repr(step_size, a));
        return FDSC_ERROR;
    }
    scale = fabs(instance->time) > 1.0 ? fabs(instance->time) : 1.0; /* Python's max(1.0, abs(time)) */
    if (!(isfinite(current_time) && fabs(current_time - instance->time) <= TIME_TOLERANCE * scale)) {
        fdsc_log(instance, FDSC_ERROR, "doStep at t = %s s does not continue the FMU's time %s s",
                 fdsc_repr(current_time, a), fdsc_repr(instance->time, b));
        return FDSC_ERROR;
    }
    if (join_invalid(instance, message, sizeof message)) {
        fdsc_log(instance, FDSC_ERROR, "%s", message);
        return FDSC_DISCARD;
    }
    /* a failed step keeps the state: save what the adapter may change */
    state_size = fdsc_model_state_size();
    memcpy(instance->saved_model_state, instance->model_state, state_size);
    memcpy(instance->saved_values, instance->values, sizeof instance->values);
    inputs_changed = instance->inputs_changed;
    message[0] = '\0';
    if (step_size > FDSC_MAX_STEP) { /* fails like a refused step: the same path, state and message */
        snprintf(message, sizeof message,
                 "communication step size must be at most %s s (the largest this FMU accepts, so that a step "
                 "returns within a second)",
                 fdsc_repr(FDSC_MAX_STEP, a));
    }
    if (message[0] != '\0' ||
        fdsc_model_step(instance, instance->model_state, current_time, step_size, message, sizeof message)) {
        memcpy(instance->model_state, instance->saved_model_state, state_size);
        memcpy(instance->values, instance->saved_values, sizeof instance->values);
        instance->inputs_changed = inputs_changed;
        fdsc_log(instance, FDSC_ERROR, "step from t = %s s by %s s failed: %s", fdsc_repr(current_time, a),
                 fdsc_repr(step_size, b), message);
        return FDSC_DISCARD;
    }
    instance->time = current_time + step_size;
    instance->inputs_changed = 1;
    return FDSC_OK;
}

FdscStatus fdsc_terminate(FdscInstance *instance) {
    if (instance->mode != FDSC_STEPPING && instance->mode != FDSC_FAILED) {
        fdsc_log(instance, FDSC_ERROR, FDSC_API "Terminate is not allowed in %s", fdsc_mode_name(instance->mode));
        return FDSC_ERROR;
    }
    instance->mode = FDSC_TERMINATED;
    return FDSC_OK;
}

/* ------------------------------------------------------------------------------------------ get / set */
static int wrong_type(FdscInstance *instance, uint32_t vr, FdscType type) {
    if (vr < FDSC_N_VARIABLES && fdsc_variables[vr].type == type) {
        return 0;
    }
    fdsc_log(instance, FDSC_ERROR, "value reference %u is not a %s variable of %s", (unsigned)vr,
             TYPE_NAMES[type], FDSC_MODEL_NAME);
    return 1;
}

static FdscStatus null_arrays(FdscInstance *instance, const char *function, size_t n, const void *vr,
                              const void *value) {
    if (n > 0 && (!vr || !value)) {
        fdsc_log(instance, FDSC_ERROR, "%s: the value reference or value array is NULL", function);
        return FDSC_ERROR;
    }
    return FDSC_OK;
}

FdscStatus fdsc_get_real(FdscInstance *instance, const uint32_t vr[], size_t n, double value[]) {
    FdscStatus status = null_arrays(instance, FDSC_API "Get" FDSC_REAL_NAME, n, vr, value);
    size_t i;
    if (status != FDSC_OK || n == 0) {
        return status;
    }
    status = refresh(instance);
    for (i = 0; i < n; i++) {
        if (wrong_type(instance, vr[i], FDSC_REAL)) {
            value[i] = 0.0;
            status = FDSC_ERROR;
        } else {
            value[i] = instance->values[vr[i]].real;
        }
    }
    return status;
}

static FdscStatus get_integers(FdscInstance *instance, const uint32_t vr[], size_t n, int value[], FdscType type,
                               const char *function) {
    FdscStatus status = null_arrays(instance, function, n, vr, value);
    size_t i;
    if (status != FDSC_OK || n == 0) {
        return status;
    }
    status = refresh(instance);
    for (i = 0; i < n; i++) {
        if (wrong_type(instance, vr[i], type)) {
            value[i] = 0;
            status = FDSC_ERROR;
        } else {
            int32_t v = instance->values[vr[i]].integer;
            value[i] = type == FDSC_BOOLEAN ? (v != 0) : (int)v;
        }
    }
    return status;
}

FdscStatus fdsc_get_integer(FdscInstance *instance, const uint32_t vr[], size_t n, int value[]) {
    return get_integers(instance, vr, n, value, FDSC_INTEGER, FDSC_API "Get" FDSC_INTEGER_NAME);
}

FdscStatus fdsc_get_boolean(FdscInstance *instance, const uint32_t vr[], size_t n, int value[]) {
    return get_integers(instance, vr, n, value, FDSC_BOOLEAN, FDSC_API "GetBoolean");
}

FdscStatus fdsc_get_string(FdscInstance *instance, const uint32_t vr[], size_t n, const char *value[]) {
    FdscStatus status = null_arrays(instance, FDSC_API "GetString", n, vr, value);
    size_t i;
    if (status != FDSC_OK || n == 0) {
        return status;
    }
    status = refresh(instance);
    for (i = 0; i < n; i++) {
        if (wrong_type(instance, vr[i], FDSC_STRING)) {
            value[i] = "";
            status = FDSC_ERROR;
        } else {
            value[i] = instance->strings[vr[i]];
        }
    }
    return status;
}

/* The checks of FdscSlave._set for one value; 0 when it may be stored. */
static int refuse_set(FdscInstance *instance, uint32_t vr, FdscType type) {
    const FdscVariable *v;
    if (wrong_type(instance, vr, type)) {
        return 1;
    }
    v = &fdsc_variables[vr];
    if (v->causality == FDSC_OUTPUT || v->causality == FDSC_LOCAL) {
        fdsc_log(instance, FDSC_ERROR, "%s is an %s and cannot be set", v->name, CAUSALITY_NAMES[v->causality]);
        return 1;
    }
    if (instance->mode == FDSC_TERMINATED) {
        fdsc_log(instance, FDSC_ERROR, "cannot set %s after " FDSC_API "Terminate", v->name);
        return 1;
    }
    if (v->causality == FDSC_PARAMETER && v->variability == FDSC_FIXED && instance->mode != FDSC_INSTANTIATED &&
        instance->mode != FDSC_INITIALIZATION) {
        fdsc_log(instance, FDSC_ERROR, "%s is a fixed parameter and cannot be set in %s", v->name,
                 fdsc_mode_name(instance->mode));
        return 1;
    }
    return 0;
}

static void stored(FdscInstance *instance, uint32_t vr) {
    free(instance->invalid[vr]);
    instance->invalid[vr] = NULL;
    instance->provisional_stale = 1;
    if (fdsc_variables[vr].causality == FDSC_INPUT) {
        instance->inputs_changed = 1;
    }
}

FdscStatus fdsc_set_real(FdscInstance *instance, const uint32_t vr[], size_t n, const double value[]) {
    FdscStatus status = null_arrays(instance, FDSC_API "Set" FDSC_REAL_NAME, n, vr, value);
    size_t i;
    if (status != FDSC_OK) {
        return status;
    }
    for (i = 0; i < n; i++) {
        const FdscVariable *v;
        if (refuse_set(instance, vr[i], FDSC_REAL)) {
            status = FDSC_ERROR;
            continue;
        }
        v = &fdsc_variables[vr[i]];
        if (!isfinite(value[i])) {
            char text[FDSC_MESSAGE_SIZE];
            char repr[FDSC_REPR_SIZE];
            char *message;
            if (v->unit[0]) {
                snprintf(text, sizeof text, "%s = %s %s refused: the value must be finite", v->name,
                         fdsc_repr(value[i], repr), v->unit);
            } else {
                snprintf(text, sizeof text, "%s = %s refused: the value must be finite", v->name,
                         fdsc_repr(value[i], repr));
            }
            message = copy_text(text);
            if (message) {
                if (!instance->invalid[vr[i]]) {
                    instance->invalid_order[vr[i]] = instance->invalid_count++;
                }
                free(instance->invalid[vr[i]]);
                instance->invalid[vr[i]] = message;
            }
            fdsc_log(instance, FDSC_ERROR, "%s", text);
            status = FDSC_ERROR;
            continue;
        }
        instance->values[vr[i]].real = value[i];
        stored(instance, vr[i]);
    }
    return status;
}

static FdscStatus set_integers(FdscInstance *instance, const uint32_t vr[], size_t n, const int value[],
                               FdscType type, const char *function) {
    FdscStatus status = null_arrays(instance, function, n, vr, value);
    size_t i;
    if (status != FDSC_OK) {
        return status;
    }
    for (i = 0; i < n; i++) {
        if (refuse_set(instance, vr[i], type)) {
            status = FDSC_ERROR;
            continue;
        }
        instance->values[vr[i]].integer = type == FDSC_BOOLEAN ? (value[i] != 0) : (int32_t)value[i];
        stored(instance, vr[i]);
    }
    return status;
}

FdscStatus fdsc_set_integer(FdscInstance *instance, const uint32_t vr[], size_t n, const int value[]) {
    return set_integers(instance, vr, n, value, FDSC_INTEGER, FDSC_API "Set" FDSC_INTEGER_NAME);
}

FdscStatus fdsc_set_boolean(FdscInstance *instance, const uint32_t vr[], size_t n, const int value[]) {
    return set_integers(instance, vr, n, value, FDSC_BOOLEAN, FDSC_API "SetBoolean");
}

FdscStatus fdsc_set_string(FdscInstance *instance, const uint32_t vr[], size_t n, const char *const value[]) {
    FdscStatus status = null_arrays(instance, FDSC_API "SetString", n, vr, value);
    size_t i;
    if (status != FDSC_OK) {
        return status;
    }
    for (i = 0; i < n; i++) {
        char *copy;
        if (refuse_set(instance, vr[i], FDSC_STRING)) {
            status = FDSC_ERROR;
            continue;
        }
        if (!value[i]) {
            fdsc_log(instance, FDSC_ERROR, "%s = NULL refused: a string is expected", fdsc_variables[vr[i]].name);
            status = FDSC_ERROR;
            continue;
        }
        copy = copy_text(value[i]);
        if (!copy) {
            fdsc_log(instance, FDSC_ERROR, "%s: out of memory", fdsc_variables[vr[i]].name);
            status = FDSC_ERROR;
            continue;
        }
        free(instance->strings[vr[i]]);
        instance->strings[vr[i]] = copy;
        stored(instance, vr[i]);
    }
    return status;
}

int fdsc_publish(FdscInstance *instance, const uint32_t vr[], const double value[], size_t n, char *message,
                 size_t message_size) {
    size_t i;
    for (i = 0; i < n; i++) {
        if (!isfinite(value[i])) {
            char repr[FDSC_REPR_SIZE];
            snprintf(message, message_size, "output %s would be %s; the outputs keep their last values",
                     fdsc_variables[vr[i]].name, fdsc_repr(value[i], repr));
            return 1;
        }
    }
    for (i = 0; i < n; i++) {
        instance->values[vr[i]].real = value[i];
    }
    return 0;
}

void fdsc_publish_count(FdscInstance *instance, uint32_t vr, double count) {
    instance->values[vr].integer = (int32_t)(count > 2147483647.0 ? 2147483647.0 : count);
}

int fdsc_refuse_new_parameters(const FdscInstance *instance, uint32_t last_known_vr, char *message,
                               size_t message_size) {
    uint32_t vr;
    for (vr = last_known_vr + 1; vr < FDSC_N_VARIABLES; vr++) {
        const FdscVariable *v = &fdsc_variables[vr];
        char value[FDSC_MESSAGE_SIZE / 4], start[FDSC_MESSAGE_SIZE / 4], repr[FDSC_REPR_SIZE];
        int same;
        if (v->causality != FDSC_PARAMETER) {
            continue;
        }
        switch (v->type) {
        case FDSC_REAL:
            same = instance->values[vr].real == v->real_start;
            snprintf(value, sizeof value, "%s%s%s", fdsc_repr(instance->values[vr].real, repr), v->unit[0] ? " " : "",
                     v->unit);
            snprintf(start, sizeof start, "%s", fdsc_repr(v->real_start, repr));
            break;
        case FDSC_STRING:
            same = strcmp(instance->strings[vr], v->string_start ? v->string_start : "") == 0;
            snprintf(value, sizeof value, "'%s'", instance->strings[vr]);
            snprintf(start, sizeof start, "'%s'", v->string_start ? v->string_start : "");
            break;
        case FDSC_BOOLEAN:
            same = (instance->values[vr].integer != 0) == (v->integer_start != 0);
            snprintf(value, sizeof value, "%s", instance->values[vr].integer ? "True" : "False");
            snprintf(start, sizeof start, "%s", v->integer_start ? "True" : "False");
            break;
        default:
            same = instance->values[vr].integer == v->integer_start;
            snprintf(value, sizeof value, "%d", (int)instance->values[vr].integer);
            snprintf(start, sizeof start, "%d", v->integer_start);
            break;
        }
        if (!same) {
            snprintf(message, message_size, "%s = %s is not supported by the native %s yet: it runs with %s = %s only",
                     v->name, value, FDSC_MODEL_NAME, v->name, start);
            return 1;
        }
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------- state */
/* Blob layout (native byte order; a state is for the same build of the same FMU on the same platform):
 *   "FDSCSTAT" | u32 format version | u32 0 | u64 total size | u64 FNV-1a checksum of everything else |
 *   u32 length + GUID | u32 number of variables | u64 model state size |
 *   i32 mode | i32 inputs_changed | i32 provisional_stale | u32 invalid_count | f64 time |
 *   the values (8 bytes each) | per variable: u32 refusal order, u32 length + refusal text (0xffffffff: none) |
 *   per String variable: u32 length + text | u32 length + failure (0xffffffff: none) | the model state. */
#define STATE_MAGIC "FDSCSTAT"
#define STATE_VERSION 1u
#define STATE_HEADER 32u
#define NO_TEXT 0xffffffffu

typedef struct {
    unsigned char *data; /* NULL: only count */
    size_t size;
} Writer;

static void put(Writer *w, const void *bytes, size_t n) {
    if (w->data) {
        memcpy(w->data + w->size, bytes, n);
    }
    w->size += n;
}

static void put_u32(Writer *w, uint32_t x) { put(w, &x, sizeof x); }

static void put_text(Writer *w, const char *text) {
    if (!text) {
        put_u32(w, NO_TEXT);
        return;
    }
    put_u32(w, (uint32_t)strlen(text));
    put(w, text, strlen(text));
}

static uint64_t fnv1a(uint64_t hash, const unsigned char *bytes, size_t n) {
    size_t i;
    for (i = 0; i < n; i++) {
        hash ^= bytes[i];
        hash *= 1099511628211ull;
    }
    return hash;
}

static uint64_t checksum(const unsigned char *blob, size_t size) {
    uint64_t hash = fnv1a(14695981039346656037ull, blob, 24);
    return fnv1a(hash, blob + STATE_HEADER, size - STATE_HEADER);
}

static void write_state(FdscInstance *instance, Writer *w) {
    uint64_t total = 0, sum = 0, model_size = fdsc_model_state_size();
    int32_t flags[3];
    uint32_t vr;
    put(w, STATE_MAGIC, 8);
    put_u32(w, STATE_VERSION);
    put_u32(w, 0);
    put(w, &total, 8);
    put(w, &sum, 8);
    put_text(w, FDSC_GUID);
    put_u32(w, FDSC_N_VARIABLES);
    put(w, &model_size, 8);
    flags[0] = (int32_t)instance->mode;
    flags[1] = instance->inputs_changed;
    flags[2] = instance->provisional_stale;
    put(w, flags, sizeof flags);
    put_u32(w, instance->invalid_count);
    put(w, &instance->time, 8);
    for (vr = 0; vr < FDSC_N_VARIABLES; vr++) {
        put(w, &instance->values[vr], 8);
    }
    for (vr = 0; vr < FDSC_N_VARIABLES; vr++) {
        put_u32(w, instance->invalid_order[vr]);
        put_text(w, instance->invalid[vr]);
    }
    for (vr = 0; vr < FDSC_N_VARIABLES; vr++) {
        if (fdsc_variables[vr].type == FDSC_STRING) {
            put_text(w, instance->strings[vr]);
        }
    }
    put_text(w, instance->failure);
    put(w, instance->model_state, (size_t)model_size);
}

FdscStatus fdsc_state_save(FdscInstance *instance, unsigned char **blob, size_t *size) {
    Writer w = {NULL, 0};
    uint64_t total, sum;
    write_state(instance, &w);
    w.data = (unsigned char *)malloc(w.size);
    if (!w.data) {
        fdsc_log(instance, FDSC_ERROR, FDSC_API "Get" FDSC_STATE_NAME ": out of memory");
        return FDSC_ERROR;
    }
    total = w.size;
    w.size = 0;
    write_state(instance, &w);
    memcpy(w.data + 16, &total, 8);
    sum = checksum(w.data, w.size);
    memcpy(w.data + 24, &sum, 8);
    *blob = w.data;
    *size = w.size;
    return FDSC_OK;
}

typedef struct {
    const unsigned char *data;
    size_t size, at;
    int bad;
} Reader;

static void get(Reader *r, void *out, size_t n) {
    if (r->bad || r->at > r->size || n > r->size - r->at) {
        r->bad = 1;
        memset(out, 0, n);
        return;
    }
    memcpy(out, r->data + r->at, n);
    r->at += n;
}

static uint32_t get_u32(Reader *r) {
    uint32_t x;
    get(r, &x, sizeof x);
    return x;
}

/* A text of the blob: *text points into the blob (not terminated), *length its bytes; NO_TEXT for none. */
static uint32_t get_text(Reader *r, const unsigned char **text) {
    uint32_t n = get_u32(r);
    *text = NULL;
    if (r->bad || n == NO_TEXT) {
        return n;
    }
    if (r->at > r->size || n > r->size - r->at || memchr(r->data + r->at, 0, n)) {
        r->bad = 1;
        return 0;
    }
    *text = r->data + r->at;
    r->at += n;
    return n;
}

static char *text_copy(const unsigned char *text, uint32_t n) {
    char *out = (char *)malloc((size_t)n + 1);
    if (out) {
        memcpy(out, text, n);
        out[n] = '\0';
    }
    return out;
}

FdscStatus fdsc_state_check(FdscInstance *instance, const unsigned char *blob, size_t size, const char *caller) {
    Reader r;
    uint32_t version, n, vr;
    uint64_t total, sum, model_size;
    int32_t flags[3];
    const unsigned char *text;
    double t;
    if (!blob || size < STATE_HEADER || memcmp(blob, STATE_MAGIC, 8) != 0) {
        fdsc_log(instance, FDSC_ERROR, "%s: the state does not belong to this FMU", caller);
        return FDSC_ERROR;
    }
    r.data = blob;
    r.size = size;
    r.at = 8;
    r.bad = 0;
    version = get_u32(&r);
    (void)get_u32(&r);
    get(&r, &total, 8);
    get(&r, &sum, 8);
    if (version != STATE_VERSION) {
        fdsc_log(instance, FDSC_ERROR, "%s: state format %u, this FMU reads format %u", caller, (unsigned)version,
                 STATE_VERSION);
        return FDSC_ERROR;
    }
    if (total != size || sum != checksum(blob, size)) {
        fdsc_log(instance, FDSC_ERROR, "%s: the state is damaged (size or checksum)", caller);
        return FDSC_ERROR;
    }
    n = get_text(&r, &text);
    if (r.bad || !text || n != strlen(FDSC_GUID) || memcmp(text, FDSC_GUID, n) != 0) {
        fdsc_log(instance, FDSC_ERROR, "%s: the state does not belong to this FMU", caller);
        return FDSC_ERROR;
    }
    n = get_u32(&r);
    get(&r, &model_size, 8);
    get(&r, flags, sizeof flags);
    (void)get_u32(&r);
    get(&r, &t, 8);
    if (r.bad || n != FDSC_N_VARIABLES || model_size != fdsc_model_state_size() || flags[0] < FDSC_INSTANTIATED ||
        flags[0] > FDSC_FAILED || !isfinite(t)) {
        fdsc_log(instance, FDSC_ERROR, "%s: the state does not belong to this FMU", caller);
        return FDSC_ERROR;
    }
    if (r.size - r.at < 8u * FDSC_N_VARIABLES) {
        fdsc_log(instance, FDSC_ERROR, "%s: the state is damaged (layout)", caller);
        return FDSC_ERROR;
    }
    r.at += 8u * FDSC_N_VARIABLES;
    for (vr = 0; vr < FDSC_N_VARIABLES && !r.bad; vr++) {
        (void)get_u32(&r);
        (void)get_text(&r, &text);
    }
    for (vr = 0; vr < FDSC_N_VARIABLES && !r.bad; vr++) {
        if (fdsc_variables[vr].type == FDSC_STRING && get_text(&r, &text) == NO_TEXT) {
            r.bad = 1;
        }
    }
    (void)get_text(&r, &text);
    if (r.bad || r.at > r.size || r.size - r.at != model_size) {
        fdsc_log(instance, FDSC_ERROR, "%s: the state is damaged (layout)", caller);
        return FDSC_ERROR;
    }
    return FDSC_OK;
}

FdscStatus fdsc_state_restore(FdscInstance *instance, const unsigned char *blob, size_t size) {
    Reader r;
    uint32_t n, vr, invalid_count;
    int32_t flags[3];
    double t;
    const unsigned char *text;
    char *strings[FDSC_N_VARIABLES];
    char *invalid[FDSC_N_VARIABLES];
    uint32_t order[FDSC_N_VARIABLES];
    char *failure = NULL;
    int short_of_memory = 0;
    char message[FDSC_MESSAGE_SIZE];
    if (fdsc_state_check(instance, blob, size, FDSC_API "Set" FDSC_STATE_NAME) != FDSC_OK) {
        return FDSC_ERROR;
    }
    r.data = blob;
    r.size = size;
    r.at = STATE_HEADER;
    r.bad = 0;
    (void)get_text(&r, &text);
    r.at += 4 + 8;
    get(&r, flags, sizeof flags);
    invalid_count = get_u32(&r);
    get(&r, &t, 8);
    /* copy the texts first, so that a failed allocation leaves the instance as it was */
    r.at += 8u * FDSC_N_VARIABLES;
    for (vr = 0; vr < FDSC_N_VARIABLES; vr++) {
        order[vr] = get_u32(&r);
        n = get_text(&r, &text);
        invalid[vr] = text ? text_copy(text, n) : NULL;
        short_of_memory |= text && !invalid[vr];
    }
    for (vr = 0; vr < FDSC_N_VARIABLES; vr++) {
        strings[vr] = NULL;
        if (fdsc_variables[vr].type == FDSC_STRING) {
            n = get_text(&r, &text);
            strings[vr] = text_copy(text, n);
            short_of_memory |= !strings[vr];
        }
    }
    n = get_text(&r, &text);
    if (text) {
        failure = text_copy(text, n);
        short_of_memory |= !failure;
    }
    if (short_of_memory) {
        for (vr = 0; vr < FDSC_N_VARIABLES; vr++) {
            free(strings[vr]);
            free(invalid[vr]);
        }
        free(failure);
        fdsc_log(instance, FDSC_ERROR, FDSC_API "Set" FDSC_STATE_NAME ": out of memory");
        return FDSC_ERROR;
    }
    clear_values(instance);
    memcpy(instance->model_state, r.data + r.at, fdsc_model_state_size());
    r.at = STATE_HEADER;
    (void)get_text(&r, &text);
    r.at += 4 + 8 + sizeof flags + 4 + 8;
    for (vr = 0; vr < FDSC_N_VARIABLES; vr++) {
        get(&r, &instance->values[vr], 8);
        instance->strings[vr] = strings[vr];
        instance->invalid[vr] = invalid[vr];
        instance->invalid_order[vr] = order[vr];
    }
    instance->failure = failure;
    instance->invalid_count = invalid_count;
    instance->mode = (FdscMode)flags[0];
    instance->inputs_changed = flags[1];
    instance->provisional_stale = flags[2];
    instance->time = t;
    if (instance->mode == FDSC_INITIALIZATION) {
        instance->provisional_stale = 1;
    }
    if (instance->mode == FDSC_STEPPING) {
        message[0] = '\0';
        if (fdsc_model_restore(instance, instance->model_state, message, sizeof message)) {
            char text_[FDSC_MESSAGE_SIZE];
            snprintf(text_, sizeof text_, FDSC_API "Set" FDSC_STATE_NAME ": restoring %s failed: %s", instance->name, message);
            return fail(instance, text_);
        }
    }
    return FDSC_OK;
}

/* ---------------------------------------------------------------------------- FMU state handles */
/* An FMU state as handed to the host: a tag and the serialized blob above. */
typedef struct {
    uint32_t tag;
    size_t size;
    unsigned char *blob;
} FdscFmuState;

#define STATE_TAG                                                                                            \
    ((uint32_t)(unsigned char)FDSC_STATE_TAG[0] << 24 | (uint32_t)(unsigned char)FDSC_STATE_TAG[1] << 16 |   \
     (uint32_t)(unsigned char)FDSC_STATE_TAG[2] << 8 | (uint32_t)(unsigned char)FDSC_STATE_TAG[3])
#define GET_STATE FDSC_API "Get" FDSC_STATE_NAME
#define SET_STATE FDSC_API "Set" FDSC_STATE_NAME
#define FREE_STATE FDSC_API "Free" FDSC_STATE_NAME
#define STATE_SIZE FDSC_API "Serialized" FDSC_STATE_NAME "Size"
#define SERIALIZE_STATE FDSC_API "Serialize" FDSC_STATE_NAME
#define DESERIALIZE_STATE FDSC_API FDSC_DESERIALIZE_NAME FDSC_STATE_NAME

static FdscFmuState *as_state(FdscInstance *instance, void *state, const char *function) {
    FdscFmuState *s = (FdscFmuState *)state;
    if (!s || s->tag != STATE_TAG) {
        fdsc_log(instance, FDSC_ERROR, "%s: the state does not belong to this FMU", function);
        return NULL;
    }
    return s;
}

static void free_state(FdscFmuState *s) {
    if (s) {
        s->tag = 0;
        free(s->blob);
        free(s);
    }
}

FdscStatus fdsc_state_get(FdscInstance *instance, void **state) {
    FdscFmuState *s;
    unsigned char *blob;
    size_t size;
    if (!state) {
        fdsc_log(instance, FDSC_ERROR, GET_STATE ": " FDSC_STATE_NAME " is NULL");
        return FDSC_ERROR;
    }
    if (fdsc_state_save(instance, &blob, &size) != FDSC_OK) {
        return FDSC_ERROR;
    }
    s = (FdscFmuState *)*state;
    if (s && s->tag == STATE_TAG) { /* reuse the host's earlier state */
        free(s->blob);
    } else {
        s = (FdscFmuState *)malloc(sizeof *s);
        if (!s) {
            free(blob);
            fdsc_log(instance, FDSC_ERROR, GET_STATE ": out of memory");
            return FDSC_ERROR;
        }
    }
    s->tag = STATE_TAG;
    s->blob = blob;
    s->size = size;
    *state = s;
    return FDSC_OK;
}

FdscStatus fdsc_state_set(FdscInstance *instance, void *state) {
    FdscFmuState *s = as_state(instance, state, SET_STATE);
    if (!s) {
        return FDSC_ERROR;
    }
    return fdsc_state_restore(instance, s->blob, s->size);
}

FdscStatus fdsc_state_free(FdscInstance *instance, void **state) {
    if (!state) {
        fdsc_log(instance, FDSC_ERROR, FREE_STATE ": " FDSC_STATE_NAME " is NULL");
        return FDSC_ERROR;
    }
    if (*state && !as_state(instance, *state, FREE_STATE)) {
        return FDSC_ERROR;
    }
    free_state((FdscFmuState *)*state);
    *state = NULL;
    return FDSC_OK;
}

FdscStatus fdsc_state_size(FdscInstance *instance, void *state, size_t *size) {
    FdscFmuState *s = as_state(instance, state, STATE_SIZE);
    if (!s || !size) {
        return FDSC_ERROR;
    }
    *size = s->size;
    return FDSC_OK;
}

FdscStatus fdsc_state_serialize(FdscInstance *instance, void *state, unsigned char *buffer, size_t size) {
    FdscFmuState *s = as_state(instance, state, SERIALIZE_STATE);
    if (!s) {
        return FDSC_ERROR;
    }
    if (!buffer || size < s->size) {
        fdsc_log(instance, FDSC_ERROR, SERIALIZE_STATE ": the buffer holds %lu bytes, the state needs %lu",
                 (unsigned long)(buffer ? size : 0), (unsigned long)s->size);
        return FDSC_ERROR;
    }
    memcpy(buffer, s->blob, s->size);
    return FDSC_OK;
}

FdscStatus fdsc_state_deserialize(FdscInstance *instance, const unsigned char *buffer, size_t size, void **state) {
    FdscFmuState *s;
    unsigned char *blob;
    if (!state) {
        fdsc_log(instance, FDSC_ERROR, DESERIALIZE_STATE ": " FDSC_STATE_NAME " is NULL");
        return FDSC_ERROR;
    }
    if (fdsc_state_check(instance, buffer, size, DESERIALIZE_STATE) != FDSC_OK) {
        return FDSC_ERROR;
    }
    blob = (unsigned char *)malloc(size);
    s = (FdscFmuState *)malloc(sizeof *s);
    if (!blob || !s) {
        free(blob);
        free(s);
        fdsc_log(instance, FDSC_ERROR, DESERIALIZE_STATE ": out of memory");
        return FDSC_ERROR;
    }
    memcpy(blob, buffer, size);
    s->tag = STATE_TAG;
    s->blob = blob;
    s->size = size;
    *state = s;
    return FDSC_OK;
}
