/* qssfmu.c: the FMI 2.0 co-simulation native layer of qsslap's QSSVehicle FMU.
 *
 * A small C library in front of a Python slave written against pythonfmu's Fmi2Slave API.
 * It replaces pythonfmu 0.7.0's prebuilt linux64 library and keeps its Python protocol
 * (docs/fmu.md, "The native layer"):
 *
 *   cls(instance_name=..., resources=..., visible=..., logger=<int>)   fmi2Instantiate
 *   setup_experiment(start, stop|None, tolerance|None)                 fmi2SetupExperiment
 *   enter_initialization_mode(), exit_initialization_mode()            fmi2Enter/ExitInitializationMode
 *   do_step(t, h) -> truthy (fmi2OK) / falsy (fmi2Discard)             fmi2DoStep
 *   terminate()                                                        fmi2Terminate
 *   reset() if the slave has one, else a new instance of the class     fmi2Reset
 *   get_real/get_integer/get_boolean/get_string(vrs) -> sequence      fmi2Get*
 *   set_real/set_integer/set_boolean/set_string(vrs, values)           fmi2Set*
 *   _get_fmu_state() -> state, _set_fmu_state(state),                  fmi2Get/Set/FreeFMUstate
 *   _fmu_state_to_bytes(state) -> bytes, _fmu_state_from_bytes(bytes)  fmi2(De)SerializeFMUstate
 *   _get_log_queue() -> list of messages with .status, .category, .msg (drained after every call)
 *
 * What it adds over pythonfmu's library:
 *   - it loads a libpython itself (dlopen RTLD_GLOBAL) when the process has none, and starts
 *     the interpreter with that Python's home and site-packages (search order in find_python);
 *   - Python >= 3.11 and numpy are checked at instantiation, with one logged line if missing;
 *   - the FMI 2.0 state machine: a call in the wrong state returns fmi2Error with a message;
 *   - the GUID is compared in fmi2Instantiate;
 *   - a Python exception gives fmi2Error (never fmi2Fatal) and its message always reaches the
 *     logger callback (category logStatusError), whether or not debug logging is on;
 *   - the slave's Python objects are released exactly once (in fmi2FreeInstance);
 *   - nothing runs at library unload or process exit: the interpreter is never finalized
 *     (an interpreter the layer did not start belongs to the host; one it started is left
 *     running, as numpy cannot be re-initialised), no destructor touches Python.
 *
 * No Python header is included: the C-API is reached through function pointers resolved with
 * dlsym and only functions (no macros, no struct fields) are used, so one binary works with
 * every CPython >= 3.11.
 *
 * Build constants (-D): QSS_GUID, QSS_MODEL_IDENTIFIER, QSS_PREFIX ("qssfmu_<digest>_"),
 * QSS_MIN_MINOR (11).
 *
 * This file is the thin FMI 2.0 entry layer: the FMI 2.0 signatures, types and statuses over the one
 * native core qsscore.h (instance, state machine, logging, Python errors, values, FMU state, steps),
 * which the FMI 3.0 entry file qssfmu3.c shares; finding and starting Python is qsspython.h.
 */
#define _GNU_SOURCE
#include "fmi2/fmi2Functions.h"

#ifndef QSS_GUID
#define QSS_GUID "{00000000-0000-0000-0000-000000000000}"
#endif
#ifndef QSS_MODEL_IDENTIFIER
#define QSS_MODEL_IDENTIFIER "QSSVehicle"
#endif
#define QSS_FMI 2
#define STATE_MAGIC "QSSFMUS1"
#define QSS_SLAVE_BASE "Fmi2Slave"
#define INSTANCE_MAGIC 0x51535346u /* "QSSF" */
typedef fmi2Boolean qss_bool;
typedef fmi2Integer qss_int;

/* the one core (and through it qsspython.h: finding, loading and starting Python) */
#include "qsscore.h"

/* FMI 2.0's logger takes a printf format: '%' is doubled. */
static void host_log(void *logger, void *env, const char *name, int status, const char *category, const char *text)
{
    size_t n = strlen(text), k = 0;
    char *buf = malloc(2 * n + 1);
    if (!buf) return;
    for (size_t i = 0; i < n; i++) {
        buf[k++] = text[i];
        if (text[i] == '%') buf[k++] = '%';
    }
    buf[k] = 0;
    ((fmi2CallbackLogger)logger)((fmi2ComponentEnvironment)env, name, (fmi2Status)status, category, buf);
    free(buf);
}

#define S(x) ((fmi2Status)(x))

/* ------------------------------------------------------------------ common functions */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    return S(core_set_debug_logging(c, loggingOn));
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    void *logger = functions ? (void *)functions->logger : NULL;
    void *env = functions ? functions->componentEnvironment : NULL;
    if (fmuType != fmi2CoSimulation) {
        if (logger)
            host_log(logger, env, instanceName ? instanceName : "", Q_ERROR, "logStatusError",
                     QSS_MODEL_IDENTIFIER " is a co-simulation FMU: fmi2Instantiate with fmuType fmi2ModelExchange "
                     "refused");
        return NULL;
    }
    return core_instantiate(instanceName, fmuGUID, fmuResourceLocation, visible, loggingOn, logger, env,
                            "fmi2Instantiate", "GUID", "fmuResourceLocation");
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) { core_free(c); }

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    return S(core_setup_experiment(c, "fmi2SetupExperiment", 3, startTime, stopTimeDefined, stopTime,
                                   toleranceDefined, tolerance));
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return S(core_transition(c, S_INSTANTIATED, "enter_initialization_mode", "fmi2EnterInitializationMode", 0,
                             S_INIT));
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return S(core_transition(c, S_INIT, "exit_initialization_mode", "fmi2ExitInitializationMode", 1, S_STEP));
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) { return S(core_terminate(c, "fmi2Terminate")); }
FMI2_Export fmi2Status fmi2Reset(fmi2Component c) { return S(core_reset(c, "fmi2Reset")); }

/* ------------------------------------------------------------------ get and set */

#define GETSET(N, T, KIND, M)                                                                                  \
    FMI2_Export fmi2Status fmi2Get##N(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, T value[])   \
    {                                                                                                          \
        return S(core_get(c, vr, nvr, (void *)value, nvr, KIND, "get_" M, "fmi2Get" #N));                    \
    }                                                                                                          \
    FMI2_Export fmi2Status fmi2Set##N(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,             \
                                      const T value[])                                                         \
    {                                                                                                          \
        return S(core_set(c, vr, nvr, (const void *)value, nvr, KIND, "set_" M, "fmi2Set" #N));              \
    }
GETSET(Real, fmi2Real, T_REAL, "real")
GETSET(Integer, fmi2Integer, T_INTEGER, "integer")
GETSET(Boolean, fmi2Boolean, T_BOOLEAN, "boolean")
GETSET(String, fmi2String, T_STRING, "string")
#undef GETSET

/* ------------------------------------------------------------------ FMU state (rollback) */

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return S(core_get_state(c, FMUstate, "fmi2GetFMUstate"));
}
FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    return S(core_set_state(c, FMUstate, "fmi2SetFMUstate"));
}
FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return S(core_free_state(c, FMUstate, "fmi2FreeFMUstate"));
}
FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    return S(core_state_size(c, FMUstate, size, "fmi2SerializedFMUstateSize"));
}
FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                             size_t size)
{
    return S(core_serialize(c, FMUstate, (unsigned char *)serializedState, size, "fmi2SerializeFMUstate",
                            "fmi2SerializedFMUstateSize"));
}
FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate)
{
    return S(core_deserialize(c, (const unsigned char *)serializedState, size, FMUstate, "fmi2DeSerializeFMUstate",
                              "GUID"));
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return S(core_unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative=false"));
}

/* ------------------------------------------------------------------ co-simulation */

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return S(core_unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs=false"));
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return S(core_unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder=0"));
}

/* An invalid step (h <= 0, not finite) is fmi2Error and the error state; a step the slave cannot take whole
 * is fmi2Discard, with the time it got to in fmi2GetRealStatus(fmi2LastSuccessfulTime). */
FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return S(core_do_step(c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize, NULL, NULL));
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c)
{
    return S(core_unsupported(c, "fmi2CancelStep", "doStep is synchronous, there is nothing to cancel"));
}

/* The status queries: fmi2LastSuccessfulTime (after a discarded step: the time the instance got to) and
 * fmi2Terminated (false: the FMU never asks to end); the rest has no asynchronous status (fmi2Discard). */
static fmi2Status no_status(fmi2Component c, const char *fname)
{
    Instance *in = check(c, S_ANY, fname);
    if (!in) return fmi2Error;
    logf_(in, Q_DISCARD, "%s: no asynchronous status (doStep is synchronous)", fname);
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStatus");
}
FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *in = as_instance(c);
    if (in && s == fmi2LastSuccessfulTime && value && in->state & (S_STEP | S_ERROR | S_TERMINATED)) {
        *value = in->last_successful_time;
        return fmi2OK;
    }
    return no_status(c, "fmi2GetRealStatus");
}
FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}
FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *in = as_instance(c);
    if (in && s == fmi2Terminated && value && in->state & (S_STEP | S_ERROR | S_TERMINATED)) {
        *value = fmi2False;
        return fmi2OK;
    }
    return no_status(c, "fmi2GetBooleanStatus");
}
FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStringStatus");
}

/* ------------------------------------------------------------------ model exchange: not provided
 * Exported as stubs for hosts that bind every FMI 2.0 function (fmi2Instantiate refuses
 * fmi2ModelExchange, so they are never reached with an instance of this FMU). */

#define NO_ME(decl, fname, ...)                                                                                \
    FMI2_Export fmi2Status decl                                                                                \
    {                                                                                                          \
        __VA_ARGS__;                                                                                           \
        return S(core_unsupported(c, fname, "a co-simulation FMU, no model exchange"));                       \
    }
NO_ME(fmi2EnterEventMode(fmi2Component c), "fmi2EnterEventMode", (void)0)
NO_ME(fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info), "fmi2NewDiscreteStates", (void)info)
NO_ME(fmi2EnterContinuousTimeMode(fmi2Component c), "fmi2EnterContinuousTimeMode", (void)0)
NO_ME(fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean *enterEventMode,
                                  fmi2Boolean *terminateSimulation),
      "fmi2CompletedIntegratorStep", (void)noSet; (void)enterEventMode; (void)terminateSimulation)
NO_ME(fmi2SetTime(fmi2Component c, fmi2Real time), "fmi2SetTime", (void)time)
NO_ME(fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx), "fmi2SetContinuousStates",
      (void)x; (void)nx)
NO_ME(fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx), "fmi2GetDerivatives",
      (void)derivatives; (void)nx)
NO_ME(fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni), "fmi2GetEventIndicators",
      (void)eventIndicators; (void)ni)
NO_ME(fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx), "fmi2GetContinuousStates",
      (void)x; (void)nx)
NO_ME(fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx),
      "fmi2GetNominalsOfContinuousStates", (void)x_nominal; (void)nx)
#undef NO_ME
