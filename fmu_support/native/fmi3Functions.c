/* FMI 3.0 co-simulation API of the native fdsc FMUs, over the same instance as fmi2Functions.c.
 *
 * Only the fmi3* functions are exported (build with -fvisibility=hidden; fmi3Functions.h marks them
 * default). The FMU is a co-simulation FMU without event mode, clocks, arrays, intermediate updates or
 * structural parameters, with Float64, Int32, Boolean and String variables: every other function of
 * fmi3Functions.h logs why it does not apply and returns fmi3Error (as the Reference-FMUs do). The
 * independent variable `time` has the value reference FDSC_TIME_VR (after the table's) and can be read.
 * fdsc_config.h of an FMI 3.0 build names the FMI 3.0 words the shared layer uses in its messages.
 */
#include "fdsc_fp.h"

#include "fdsc_instance.h"
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wstrict-prototypes" /* fmi3FunctionTypes.h: the preemption callbacks' () */
#endif
#include "fmi3Functions.h"
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#define INSTANCE(c) ((FdscInstance *)(c))
#define CHUNK 64 /* Booleans converted per call of the layer (fmi3Boolean is bool, the layer's int) */

/* fmi3Int32 arrays are handed to the layer's int arrays as they are */
typedef char fdsc_int32_is_int[sizeof(fmi3Int32) == sizeof(int) ? 1 : -1];

static fmi3Status unsupported(fmi3Instance c, const char *function, const char *why) {
    return c ? (fmi3Status)fdsc_unsupported(INSTANCE(c), function, why) : fmi3Error;
}

/* The layer's messages to the FMI 3.0 logger (no instance name, no format). */
static void log_sink(FdscHostLogger logger, void *environment, const char *instance_name, int status,
                     const char *category, const char *message) {
    (void)instance_name;
    ((fmi3LogMessageCallback)logger)(environment, (fmi3Status)status, category, message);
}

/* nValues must equal nValueReferences: every variable is a scalar. */
static int not_scalars(fmi3Instance c, const char *function, size_t nvr, size_t nValues) {
    if (nvr == nValues) {
        return 0;
    }
    fdsc_log(INSTANCE(c), FDSC_ERROR, "%s: nValues = %lu but nValueReferences = %lu (%s has no array variables)",
             function, (unsigned long)nValues, (unsigned long)nvr, FDSC_MODEL_NAME);
    return 1;
}

static fmi3Status no_such_type(fmi3Instance c, const char *function, size_t nvr, const char *type) {
    if (c && nvr == 0) {
        return fmi3OK;
    }
    if (c) {
        fdsc_log(INSTANCE(c), FDSC_ERROR, "%s: %s has no %s variables", function, FDSC_MODEL_NAME, type);
    }
    return fmi3Error;
}

/* ------------------------------------------------------------------------------- common functions */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    return c ? (fmi3Status)fdsc_set_debug_logging(INSTANCE(c), loggingOn ? 1 : 0, nCategories, categories)
             : fmi3Error;
}

static void refuse_interface(fmi3LogMessageCallback logMessage, fmi3InstanceEnvironment environment,
                             const char *message) {
    if (logMessage) {
        logMessage(environment, fmi3Error, "logStatusError", message);
    }
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    refuse_interface(logMessage, instanceEnvironment,
                     "fmi3InstantiateModelExchange: " FDSC_MODEL_NAME " is a co-simulation FMU "
                     "(fmi3InstantiateCoSimulation)");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)visible;
    (void)earlyReturnAllowed; /* it never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) {
        refuse_interface(logMessage, instanceEnvironment,
                         "fmi3InstantiateCoSimulation: " FDSC_MODEL_NAME " has no event mode (hasEventMode is "
                         "false): eventModeUsed must be false");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        refuse_interface(logMessage, instanceEnvironment,
                         "fmi3InstantiateCoSimulation: " FDSC_MODEL_NAME " provides no intermediate updates "
                         "(providesIntermediateUpdate is false)");
        return NULL;
    }
    return (fmi3Instance)fdsc_instance_new(instanceName, instantiationToken, resourcePath, log_sink,
                                           (FdscHostLogger)logMessage, instanceEnvironment, loggingOn);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    refuse_interface(logMessage, instanceEnvironment,
                     "fmi3InstantiateScheduledExecution: " FDSC_MODEL_NAME " is a co-simulation FMU "
                     "(fmi3InstantiateCoSimulation)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { fdsc_instance_free(INSTANCE(c)); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    FdscStatus status;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!c) {
        return fmi3Error;
    }
    /* FMI 2.0's fmi2SetupExperiment and fmi2EnterInitializationMode in one; misuse is refused by the latter */
    if (INSTANCE(c)->mode == FDSC_INSTANTIATED) {
        status = fdsc_setup_experiment(INSTANCE(c), startTime);
        if (status != FDSC_OK) {
            return (fmi3Status)status;
        }
    }
    return (fmi3Status)fdsc_enter_initialization(INSTANCE(c));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    return c ? (fmi3Status)fdsc_exit_initialization(INSTANCE(c)) : fmi3Error;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    return unsupported(c, "fmi3EnterEventMode", "it has no event mode (hasEventMode is false)");
}

fmi3Status fmi3Terminate(fmi3Instance c) { return c ? (fmi3Status)fdsc_terminate(INSTANCE(c)) : fmi3Error; }

fmi3Status fmi3Reset(fmi3Instance c) { return c ? (fmi3Status)fdsc_instance_reset(INSTANCE(c)) : fmi3Error; }

/* ------------------------------------------------------------------------------------------ get / set */
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    size_t i;
    FdscStatus status = FDSC_OK, one;
    if (!c || not_scalars(c, "fmi3GetFloat64", nvr, nValues)) {
        return fmi3Error;
    }
    for (i = 0; vr && values && i < nvr; i++) {
        if (vr[i] == FDSC_TIME_VR) {
            break;
        }
    }
    if (!vr || !values || i == nvr) {
        return (fmi3Status)fdsc_get_real(INSTANCE(c), vr, nvr, values);
    }
    for (i = 0; i < nvr; i++) { /* the time among them: value by value */
        if (vr[i] == FDSC_TIME_VR) {
            values[i] = INSTANCE(c)->time;
            continue;
        }
        one = fdsc_get_real(INSTANCE(c), &vr[i], 1, &values[i]);
        status = one > status ? one : status;
    }
    return (fmi3Status)status;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    if (!c || not_scalars(c, "fmi3SetFloat64", nvr, nValues)) {
        return fmi3Error;
    }
    return (fmi3Status)fdsc_set_real(INSTANCE(c), vr, nvr, values);
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    if (!c || not_scalars(c, "fmi3GetInt32", nvr, nValues)) {
        return fmi3Error;
    }
    return (fmi3Status)fdsc_get_integer(INSTANCE(c), vr, nvr, (int *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    if (!c || not_scalars(c, "fmi3SetInt32", nvr, nValues)) {
        return fmi3Error;
    }
    return (fmi3Status)fdsc_set_integer(INSTANCE(c), vr, nvr, (const int *)values);
}

/* fmi3Boolean (bool) arrays through the layer's int arrays, CHUNK at a time: get into got[] or set from put[] */
static fmi3Status booleans(fmi3Instance c, int get, const char *function, const fmi3ValueReference vr[], size_t nvr,
                           fmi3Boolean got[], const fmi3Boolean put[], size_t nValues) {
    int buffer[CHUNK];
    size_t at, k, n;
    FdscStatus status = FDSC_OK, one;
    if (!c || not_scalars(c, function, nvr, nValues)) {
        return fmi3Error;
    }
    if (nvr > 0 && (!vr || (get ? !got : !put))) { /* the layer's refusal */
        return (fmi3Status)(get ? fdsc_get_boolean(INSTANCE(c), vr, nvr, NULL)
                                : fdsc_set_boolean(INSTANCE(c), vr, nvr, NULL));
    }
    for (at = 0; at < nvr; at += n) {
        n = nvr - at < CHUNK ? nvr - at : CHUNK;
        for (k = 0; !get && k < n; k++) {
            buffer[k] = put[at + k] ? 1 : 0;
        }
        one = get ? fdsc_get_boolean(INSTANCE(c), vr + at, n, buffer)
                  : fdsc_set_boolean(INSTANCE(c), vr + at, n, buffer);
        status = one > status ? one : status;
        for (k = 0; get && k < n; k++) {
            got[at + k] = buffer[k] != 0;
        }
    }
    return (fmi3Status)status;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    return booleans(c, 1, "fmi3GetBoolean", vr, nvr, values, NULL, nValues);
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues) {
    return booleans(c, 0, "fmi3SetBoolean", vr, nvr, NULL, values, nValues);
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues) {
    if (!c || not_scalars(c, "fmi3GetString", nvr, nValues)) {
        return fmi3Error;
    }
    return (fmi3Status)fdsc_get_string(INSTANCE(c), vr, nvr, values);
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues) {
    if (!c || not_scalars(c, "fmi3SetString", nvr, nValues)) {
        return fmi3Error;
    }
    return (fmi3Status)fdsc_set_string(INSTANCE(c), vr, nvr, values);
}

/* the types the FMU has no variables of: nothing to get or set */
#define NO_SUCH_TYPE(function, type, ctype, constness)                                                       \
    fmi3Status function(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, constness ctype values[],  \
                        size_t nValues) {                                                                     \
        (void)vr;                                                                                             \
        (void)values;                                                                                         \
        (void)nValues;                                                                                        \
        return no_such_type(c, #function, nvr, type);                                                         \
    }
#define CONST const
#define MUTABLE

NO_SUCH_TYPE(fmi3GetFloat32, "Float32", fmi3Float32, MUTABLE)
NO_SUCH_TYPE(fmi3GetInt8, "Int8", fmi3Int8, MUTABLE)
NO_SUCH_TYPE(fmi3GetUInt8, "UInt8", fmi3UInt8, MUTABLE)
NO_SUCH_TYPE(fmi3GetInt16, "Int16", fmi3Int16, MUTABLE)
NO_SUCH_TYPE(fmi3GetUInt16, "UInt16", fmi3UInt16, MUTABLE)
NO_SUCH_TYPE(fmi3GetUInt32, "UInt32", fmi3UInt32, MUTABLE)
NO_SUCH_TYPE(fmi3GetInt64, "Int64", fmi3Int64, MUTABLE)
NO_SUCH_TYPE(fmi3GetUInt64, "UInt64", fmi3UInt64, MUTABLE)
NO_SUCH_TYPE(fmi3SetFloat32, "Float32", fmi3Float32, CONST)
NO_SUCH_TYPE(fmi3SetInt8, "Int8", fmi3Int8, CONST)
NO_SUCH_TYPE(fmi3SetUInt8, "UInt8", fmi3UInt8, CONST)
NO_SUCH_TYPE(fmi3SetInt16, "Int16", fmi3Int16, CONST)
NO_SUCH_TYPE(fmi3SetUInt16, "UInt16", fmi3UInt16, CONST)
NO_SUCH_TYPE(fmi3SetUInt32, "UInt32", fmi3UInt32, CONST)
NO_SUCH_TYPE(fmi3SetInt64, "Int64", fmi3Int64, CONST)
NO_SUCH_TYPE(fmi3SetUInt64, "UInt64", fmi3UInt64, CONST)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_such_type(c, "fmi3GetBinary", nvr, "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_such_type(c, "fmi3SetBinary", nvr, "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr;
    (void)values;
    return no_such_type(c, "fmi3GetClock", nvr, "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr;
    (void)values;
    return no_such_type(c, "fmi3SetClock", nvr, "Clock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies",
                       "the dependencies are in modelDescription.xml (ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return unsupported(c, "fmi3GetVariableDependencies",
                       "the dependencies are in modelDescription.xml (ModelStructure)");
}

/* ----------------------------------------------------------------------------------------- state */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    return c ? (fmi3Status)fdsc_state_get(INSTANCE(c), (void **)FMUState) : fmi3Error;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    return c ? (fmi3Status)fdsc_state_set(INSTANCE(c), FMUState) : fmi3Error;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    return c ? (fmi3Status)fdsc_state_free(INSTANCE(c), (void **)FMUState) : fmi3Error;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    return c ? (fmi3Status)fdsc_state_size(INSTANCE(c), FMUState, size) : fmi3Error;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return c ? (fmi3Status)fdsc_state_serialize(INSTANCE(c), FMUState, (unsigned char *)serializedState, size)
             : fmi3Error;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return c ? (fmi3Status)fdsc_state_deserialize(INSTANCE(c), (const unsigned char *)serializedState, size,
                                                   (void **)FMUState)
             : fmi3Error;
}

/* ------------------------------------------------------------------------------------ derivatives */
#define NO_DERIVATIVES(function, why)                                                                        \
    fmi3Status function(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,               \
                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],         \
                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {                      \
        (void)unknowns;                                                                                       \
        (void)nUnknowns;                                                                                      \
        (void)knowns;                                                                                         \
        (void)nKnowns;                                                                                        \
        (void)seed;                                                                                           \
        (void)nSeed;                                                                                          \
        (void)sensitivity;                                                                                    \
        (void)nSensitivity;                                                                                   \
        return unsupported(c, #function, why);                                                                \
    }

NO_DERIVATIVES(fmi3GetDirectionalDerivative, "providesDirectionalDerivatives is false")
NO_DERIVATIVES(fmi3GetAdjointDerivative, "providesAdjointDerivatives is false")

/* ---------------------------------------------------------------------- configuration and clocks */
/* the functions of one argument, the instance, that do not apply */
#define REFUSED(function, why)                                                                               \
    fmi3Status function(fmi3Instance c) { return unsupported(c, #function, why); }
#define NO_EVENT_MODE "it has no event mode (hasEventMode is false)"
#define NO_CLOCKS "it has no clocks"

REFUSED(fmi3EnterConfigurationMode, "it has no structural parameters")
REFUSED(fmi3ExitConfigurationMode, "it has no structural parameters")

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr;
    (void)nvr;
    (void)intervals;
    (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalFraction", NO_CLOCKS);
}

/* the clock functions of one array of Float64 (decimal) or two of UInt64 (fraction) */
#define NO_CLOCK_DECIMAL(function, constness)                                                                \
    fmi3Status function(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,                           \
                        constness fmi3Float64 values[]) {                                                     \
        (void)vr;                                                                                             \
        (void)nvr;                                                                                            \
        (void)values;                                                                                         \
        return unsupported(c, #function, NO_CLOCKS);                                                          \
    }
#define NO_CLOCK_FRACTION(function, constness)                                                               \
    fmi3Status function(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,                           \
                        constness fmi3UInt64 counters[], constness fmi3UInt64 resolutions[]) {                \
        (void)vr;                                                                                             \
        (void)nvr;                                                                                            \
        (void)counters;                                                                                       \
        (void)resolutions;                                                                                    \
        return unsupported(c, #function, NO_CLOCKS);                                                          \
    }

NO_CLOCK_DECIMAL(fmi3GetShiftDecimal, MUTABLE)
NO_CLOCK_FRACTION(fmi3GetShiftFraction, MUTABLE)
NO_CLOCK_DECIMAL(fmi3SetIntervalDecimal, CONST)
NO_CLOCK_FRACTION(fmi3SetIntervalFraction, CONST)
NO_CLOCK_DECIMAL(fmi3SetShiftDecimal, CONST)
NO_CLOCK_FRACTION(fmi3SetShiftFraction, CONST)

REFUSED(fmi3EvaluateDiscreteStates, NO_EVENT_MODE)

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return unsupported(c, "fmi3UpdateDiscreteStates", NO_EVENT_MODE);
}

/* ------------------------------------------------------------------------------- model exchange */
#define NOT_MODEL_EXCHANGE "it is a co-simulation FMU (no model exchange)"
/* the model-exchange functions of one Float64 array, or of one count */
#define NO_STATE_ARRAY(function, constness)                                                                  \
    fmi3Status function(fmi3Instance c, constness fmi3Float64 values[], size_t nValues) {                    \
        (void)values;                                                                                         \
        (void)nValues;                                                                                        \
        return unsupported(c, #function, NOT_MODEL_EXCHANGE);                                                 \
    }
#define NO_COUNT(function)                                                                                   \
    fmi3Status function(fmi3Instance c, size_t *count) {                                                     \
        (void)count;                                                                                          \
        return unsupported(c, #function, NOT_MODEL_EXCHANGE);                                                 \
    }

REFUSED(fmi3EnterContinuousTimeMode, NOT_MODEL_EXCHANGE)

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return unsupported(c, "fmi3CompletedIntegratorStep", NOT_MODEL_EXCHANGE);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    (void)time;
    return unsupported(c, "fmi3SetTime", NOT_MODEL_EXCHANGE);
}

NO_STATE_ARRAY(fmi3SetContinuousStates, CONST)
NO_STATE_ARRAY(fmi3GetContinuousStateDerivatives, MUTABLE)
NO_STATE_ARRAY(fmi3GetEventIndicators, MUTABLE)
NO_STATE_ARRAY(fmi3GetContinuousStates, MUTABLE)
NO_STATE_ARRAY(fmi3GetNominalsOfContinuousStates, MUTABLE)
NO_COUNT(fmi3GetNumberOfEventIndicators)
NO_COUNT(fmi3GetNumberOfContinuousStates)

/* ------------------------------------------------------------------------------------ co-simulation */
fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    return unsupported(c, "fmi3EnterStepMode",
                       "it has no event mode (hasEventMode is false): fmi3ExitInitializationMode enters step mode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr;
    (void)nvr;
    (void)orders;
    (void)values;
    (void)nValues;
    return unsupported(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    FdscStatus status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) {
        return fmi3Error;
    }
    status = fdsc_do_step(INSTANCE(c), currentCommunicationPoint, communicationStepSize);
    /* no events, never ends the simulation, never returns early; a discarded step keeps the time */
    if (eventHandlingNeeded) {
        *eventHandlingNeeded = fmi3False;
    }
    if (terminateSimulation) {
        *terminateSimulation = fmi3False;
    }
    if (earlyReturn) {
        *earlyReturn = fmi3False;
    }
    if (lastSuccessfulTime) {
        *lastSuccessfulTime = INSTANCE(c)->time;
    }
    return (fmi3Status)status;
}

/* -------------------------------------------------------------------------------- scheduled execution */
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return unsupported(c, "fmi3ActivateModelPartition", "it is a co-simulation FMU (no scheduled execution)");
}
