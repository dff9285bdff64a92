/* FMI 2.0 co-simulation API of the native fdsc FMUs, over the shared instance of fdsc_instance.c.
 *
 * Only the fmi2* functions are exported (build with -fvisibility=hidden; fmi2Functions.h marks them
 * default). Model exchange is not provided; the co-simulation extras an FMU without input/output
 * derivatives and asynchronous steps cannot honour (fmi2SetRealInputDerivatives,
 * fmi2GetRealOutputDerivatives, fmi2CancelStep, fmi2GetDirectionalDerivative, most status queries) log why
 * and return fmi2Error.
 */
#include "fdsc_fp.h"

#include "fdsc_instance.h"
#include "fmi2Functions.h"

#define INSTANCE(c) ((FdscInstance *)(c))

static fmi2Status unsupported(fmi2Component c, const char *function, const char *why) {
    return c ? (fmi2Status)fdsc_unsupported(INSTANCE(c), function, why) : fmi2Error;
}

/* ------------------------------------------------------------------------------- common functions */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    return c ? (fmi2Status)fdsc_set_debug_logging(INSTANCE(c), loggingOn != fmi2False ? 1 : 0, nCategories, categories)
             : fmi2Error;
}

/* The layer's messages to the FMI 2.0 logger: the message is data, never the format. */
static void log_sink(FdscHostLogger logger, void *environment, const char *instance_name, int status,
                     const char *category, const char *message) {
    ((fmi2CallbackLogger)logger)(environment, instance_name, (fmi2Status)status, category, "%s", message);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    void *environment = functions ? functions->componentEnvironment : NULL;
    (void)visible;
    if (fmuType != fmi2CoSimulation) {
        if (logger) {
            logger(environment, instanceName ? instanceName : "?", fmi2Error, "logStatusError", "%s",
                   "fmi2Instantiate: " FDSC_MODEL_NAME " is a co-simulation FMU (fmuType fmi2CoSimulation)");
        }
        return NULL;
    }
    return (fmi2Component)fdsc_instance_new(instanceName, fmuGUID, fmuResourceLocation, log_sink,
                                            (FdscHostLogger)logger, environment, loggingOn != fmi2False);
}

void fmi2FreeInstance(fmi2Component c) { fdsc_instance_free(INSTANCE(c)); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    return c ? (fmi2Status)fdsc_setup_experiment(INSTANCE(c), startTime) : fmi2Error;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return c ? (fmi2Status)fdsc_enter_initialization(INSTANCE(c)) : fmi2Error;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return c ? (fmi2Status)fdsc_exit_initialization(INSTANCE(c)) : fmi2Error;
}

fmi2Status fmi2Terminate(fmi2Component c) { return c ? (fmi2Status)fdsc_terminate(INSTANCE(c)) : fmi2Error; }

fmi2Status fmi2Reset(fmi2Component c) { return c ? (fmi2Status)fdsc_instance_reset(INSTANCE(c)) : fmi2Error; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return c ? (fmi2Status)fdsc_get_real(INSTANCE(c), vr, nvr, value) : fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return c ? (fmi2Status)fdsc_get_integer(INSTANCE(c), vr, nvr, value) : fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    return c ? (fmi2Status)fdsc_get_boolean(INSTANCE(c), vr, nvr, value) : fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return c ? (fmi2Status)fdsc_get_string(INSTANCE(c), vr, nvr, value) : fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return c ? (fmi2Status)fdsc_set_real(INSTANCE(c), vr, nvr, value) : fmi2Error;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return c ? (fmi2Status)fdsc_set_integer(INSTANCE(c), vr, nvr, value) : fmi2Error;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    return c ? (fmi2Status)fdsc_set_boolean(INSTANCE(c), vr, nvr, value) : fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return c ? (fmi2Status)fdsc_set_string(INSTANCE(c), vr, nvr, value) : fmi2Error;
}

/* ----------------------------------------------------------------------------------------- state */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return c ? (fmi2Status)fdsc_state_get(INSTANCE(c), (void **)FMUstate) : fmi2Error;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return c ? (fmi2Status)fdsc_state_set(INSTANCE(c), FMUstate) : fmi2Error;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return c ? (fmi2Status)fdsc_state_free(INSTANCE(c), (void **)FMUstate) : fmi2Error;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    return c ? (fmi2Status)fdsc_state_size(INSTANCE(c), FMUstate, size) : fmi2Error;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    return c ? (fmi2Status)fdsc_state_serialize(INSTANCE(c), FMUstate, (unsigned char *)serializedState, size)
             : fmi2Error;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    return c ? (fmi2Status)fdsc_state_deserialize(INSTANCE(c), (const unsigned char *)serializedState, size,
                                                   (void **)FMUstate)
             : fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

/* ------------------------------------------------------------------------------------ co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "the inputs are held over a step (canInterpolateInputs "
                                                         "is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return c ? (fmi2Status)fdsc_do_step(INSTANCE(c), currentCommunicationPoint, communicationStepSize)
             : fmi2Error;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending");
}

/* A status getter that answers no kind: logs "<function> is not supported by <model>: <why>", fmi2Error. */
#define UNSUPPORTED_STATUS(function, Value, why)                                                           \
    fmi2Status function(fmi2Component c, const fmi2StatusKind s, Value *value) {                         \
        (void)s;                                                                                         \
        (void)value;                                                                                     \
        return unsupported(c, #function, why);                                                           \
    }

UNSUPPORTED_STATUS(fmi2GetStatus, fmi2Status, "fmi2DoStep never returns fmi2Pending")

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (c && s == fmi2LastSuccessfulTime && value) {
        *value = INSTANCE(c)->time;
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is answered");
}

UNSUPPORTED_STATUS(fmi2GetIntegerStatus, fmi2Integer, "there is no Integer status")

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (c && s == fmi2Terminated && value) {
        *value = fmi2False; /* the FMU never asks to end the simulation */
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetBooleanStatus", "only fmi2Terminated is answered");
}

UNSUPPORTED_STATUS(fmi2GetStringStatus, fmi2String, "fmi2DoStep never returns fmi2Pending")
