/* qssfmu3.c: the FMI 3.0 co-simulation native layer of qsslap's QSSVehicle FMU (build(..., fmi=3)).
 *
 * A small C library in front of the FMI 3.0 Python slave (the QSSVehicle class of
 * fmu_src/QSSVehicle3.py, a pythonfmu3 Fmi3Slave that answers every call through the FMI 2.0
 * slave).  It replaces pythonfmu3 0.3.4's prebuilt x86_64-linux library, which needs a Python host
 * (it does not load a libpython: a C host crashes in it), and keeps its Python protocol:
 *
 *   cls(instance_name=..., resources=..., visible=..., logger=<int>)   fmi3InstantiateCoSimulation
 *   setup_experiment(start), enter_initialization_mode()               fmi3EnterInitializationMode
 *   exit_initialization_mode()                                         fmi3ExitInitializationMode
 *   do_step(t, h) -> Fmi3StepResult (.status, .terminateSimulation)    fmi3DoStep
 *   terminate(), reset()                                               fmi3Terminate, fmi3Reset
 *   get_float64/get_int32/get_boolean/get_string(vrs) -> sequence      fmi3Get* (arrays expanded)
 *   set_float64/set_int32/set_boolean/set_string(vrs, values)          fmi3Set*
 *   _get_fmu_state(), _set_fmu_state(s), _fmu_state_to_bytes(s),       fmi3Get/Set/FreeFMUState,
 *   _fmu_state_from_bytes(b)                                           fmi3(De)SerializeFMUState
 *   _get_log_queue() -> list of messages with .status, .category, .msg (drained after every call)
 *
 * Behaves as the FMI 2.0 layer qssfmu.c (docs/fmu.md, "The native layer" and "FMI 3.0 build"):
 *   - Python is found, loaded (RTLD_GLOBAL) and started by qsspython.h (shared with qssfmu.c):
 *     no LD_PRELOAD, PYTHONHOME or PYTHONPATH needed; without a usable Python,
 *     fmi3InstantiateCoSimulation returns NULL and logs what was tried;
 *   - the instantiationToken is compared; a call in the wrong state returns fmi3Error with a message;
 *   - a Python exception gives fmi3Error (never fmi3Fatal), its text always reaches the logger
 *     (category logStatusError); a refused fmi3Set* leaves the instance in its state (it can be
 *     set again), a refused initialisation or step puts it in the error state (fmi3Reset or
 *     fmi3FreeInstance then); a step the slave reports as an error (Fmi3StepResult.status) is
 *     fmi3Error with the instance kept in step mode, as with pythonfmu3's binary;
 *   - what this FMU does not provide (Model Exchange, Scheduled Execution, event mode, clocks,
 *     the types other than Float64/Int32/Boolean/String, configuration mode, derivatives,
 *     variable dependencies) returns fmi3Error with a logged "not supported";
 *   - the slave's objects are released once (fmi3FreeInstance); the interpreter is never finalized.
 *
 * Build constants (-D): QSS_GUID (the instantiationToken), QSS_MODEL_IDENTIFIER, QSS_PREFIX
 * ("qssfmu3_<digest>_"), QSS_MIN_MINOR (11).
 *
 * This file is the thin FMI 3.0 entry layer: the FMI 3.0 signatures, types and statuses over the one
 * native core qsscore.h (instance, state machine, logging, Python errors, values, FMU state, steps),
 * shared with the FMI 2.0 entry file qssfmu.c; finding and starting Python is qsspython.h.
 */
#define _GNU_SOURCE
#include <stdbool.h>
#include <stdint.h>

#include "fmi3/fmi3Functions.h"

#ifndef QSS_GUID
#define QSS_GUID "{00000000-0000-0000-0000-000000000000}"
#endif
#ifndef QSS_MODEL_IDENTIFIER
#define QSS_MODEL_IDENTIFIER "QSSVehicle"
#endif
#ifndef QSS_PREFIX
#define QSS_PREFIX "qssfmu3_unbuilt_"
#endif
#define QSS_FMI 3
#define STATE_MAGIC "QSSFMU3S"
#define QSS_SLAVE_BASE "Fmi3Slave"
#define INSTANCE_MAGIC 0x51535333u /* "QSS3" */
typedef fmi3Boolean qss_bool;
typedef fmi3Int32 qss_int;

/* the one core (and through it qsspython.h: finding, loading and starting Python) */
#include "qsscore.h"

/* FMI 3.0's logger takes the message as it is (no printf format, no instance name). */
static void host_log(void *logger, void *env, const char *name, int status, const char *category, const char *text)
{
    (void)name;
    ((fmi3LogMessageCallback)logger)((fmi3InstanceEnvironment)env, (fmi3Status)status, category, text);
}

#define S(x) ((fmi3Status)(x))

/* ------------------------------------------------------------------ common functions */

FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                                           const fmi3String categories[])
{
    (void)nCategories;
    (void)categories;
    return S(core_set_debug_logging(c, loggingOn));
}

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference requiredIntermediateVariables[], size_t nRequiredIntermediateVariables,
    fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)earlyReturnAllowed; (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: eventModeUsed refused: " QSS_MODEL_IDENTIFIER
                       " has no event mode (hasEventMode=false)");
        return NULL;
    }
    return core_instantiate(instanceName, instantiationToken, resourcePath, visible, loggingOn, (void *)logMessage,
                            instanceEnvironment, "fmi3InstantiateCoSimulation", "instantiationToken",
                            "resourcePath");
}

FMI3_Export fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                                      fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(env, fmi3Error, "logStatusError", "fmi3InstantiateModelExchange: not supported: "
                   QSS_MODEL_IDENTIFIER " is a co-simulation FMU");
    return NULL;
}

FMI3_Export fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(env, fmi3Error, "logStatusError", "fmi3InstantiateScheduledExecution: not supported: "
                   QSS_MODEL_IDENTIFIER " is a co-simulation FMU");
    return NULL;
}

FMI3_Export void fmi3FreeInstance(fmi3Instance c) { core_free(c); }

FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    int s = core_setup_experiment(c, "fmi3EnterInitializationMode", 1, startTime, 0, 0.0, 0, 0.0);
    if (s != Q_OK) return S(s);
    return S(core_transition(c, S_INSTANTIATED, "enter_initialization_mode", "fmi3EnterInitializationMode", 0,
                             S_INIT));
}

FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    return S(core_transition(c, S_INIT, "exit_initialization_mode", "fmi3ExitInitializationMode", 1, S_STEP));
}

FMI3_Export fmi3Status fmi3Terminate(fmi3Instance c) { return S(core_terminate(c, "fmi3Terminate")); }
FMI3_Export fmi3Status fmi3Reset(fmi3Instance c) { return S(core_reset(c, "fmi3Reset")); }

/* ------------------------------------------------------------------ get and set (arrays: nValues entries) */

#define GETSET(N, T, KIND, M)                                                                                  \
    FMI3_Export fmi3Status fmi3Get##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T v[],        \
                                      size_t nValues)                                                          \
    {                                                                                                          \
        return S(core_get(c, vr, nvr, (void *)v, nValues, KIND, "get_" M, "fmi3Get" #N));                    \
    }                                                                                                          \
    FMI3_Export fmi3Status fmi3Set##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T v[],  \
                                      size_t nValues)                                                          \
    {                                                                                                          \
        return S(core_set(c, vr, nvr, (const void *)v, nValues, KIND, "set_" M, "fmi3Set" #N));              \
    }
GETSET(Float64, fmi3Float64, T_REAL, "float64")
GETSET(Int32, fmi3Int32, T_INTEGER, "int32")
GETSET(Boolean, fmi3Boolean, T_BOOLEAN, "boolean")
GETSET(String, fmi3String, T_STRING, "string")
#undef GETSET

/* The types this FMU has no variables of: fmi3Error, "not supported". */
#define NO_TYPE(T, N)                                                                                          \
    FMI3_Export fmi3Status fmi3Get##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T v[],        \
                                      size_t nValues)                                                          \
    {                                                                                                          \
        (void)vr; (void)nvr; (void)v; (void)nValues;                                                           \
        return S(core_unsupported(c, "fmi3Get" #N, "no variables of type " #N));                                      \
    }                                                                                                          \
    FMI3_Export fmi3Status fmi3Set##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T v[],  \
                                      size_t nValues)                                                          \
    {                                                                                                          \
        (void)vr; (void)nvr; (void)v; (void)nValues;                                                           \
        return S(core_unsupported(c, "fmi3Set" #N, "no variables of type " #N));                                      \
    }
NO_TYPE(fmi3Float32, Float32)
NO_TYPE(fmi3Int8, Int8)
NO_TYPE(fmi3UInt8, UInt8)
NO_TYPE(fmi3Int16, Int16)
NO_TYPE(fmi3UInt16, UInt16)
NO_TYPE(fmi3UInt32, UInt32)
NO_TYPE(fmi3Int64, Int64)
NO_TYPE(fmi3UInt64, UInt64)
#undef NO_TYPE

FMI3_Export fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                                     fmi3Binary v[], size_t nValues)
{
    (void)vr; (void)nvr; (void)sizes; (void)v; (void)nValues;
    return S(core_unsupported(c, "fmi3GetBinary", "no variables of type Binary"));
}
FMI3_Export fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                     const size_t sizes[], const fmi3Binary v[], size_t nValues)
{
    (void)vr; (void)nvr; (void)sizes; (void)v; (void)nValues;
    return S(core_unsupported(c, "fmi3SetBinary", "no variables of type Binary"));
}
FMI3_Export fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock v[])
{
    (void)vr; (void)nvr; (void)v;
    return S(core_unsupported(c, "fmi3GetClock", "no clocks"));
}
FMI3_Export fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock v[])
{
    (void)vr; (void)nvr; (void)v;
    return S(core_unsupported(c, "fmi3SetClock", "no clocks"));
}

/* ------------------------------------------------------------------ variable dependencies, derivatives */

FMI3_Export fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n)
{
    (void)vr; (void)n;
    return S(core_unsupported(c, "fmi3GetNumberOfVariableDependencies", "the dependencies are in modelDescription.xml"));
}
FMI3_Export fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                                   size_t elementIndicesOfDependent[],
                                                   fmi3ValueReference independents[],
                                                   size_t elementIndicesOfIndependents[],
                                                   fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return S(core_unsupported(c, "fmi3GetVariableDependencies", "the dependencies are in modelDescription.xml"));
}
FMI3_Export fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return S(core_unsupported(c, "fmi3GetDirectionalDerivative", "providesDirectionalDerivative=false"));
}
FMI3_Export fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                                size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                                const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                                size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return S(core_unsupported(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives=false"));
}
FMI3_Export fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                                const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return S(core_unsupported(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder=0"));
}

/* ------------------------------------------------------------------ configuration, event and clock modes */

FMI3_Export fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    return S(core_unsupported(c, "fmi3EnterConfigurationMode", "no structural parameters"));
}
FMI3_Export fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    return S(core_unsupported(c, "fmi3ExitConfigurationMode", "no structural parameters"));
}
FMI3_Export fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    return S(core_unsupported(c, "fmi3EnterEventMode", "no event mode"));
}
FMI3_Export fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    return S(core_unsupported(c, "fmi3EnterStepMode", "no event mode: fmi3ExitInitializationMode enters step mode"));
}
FMI3_Export fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    return S(core_unsupported(c, "fmi3EvaluateDiscreteStates", "no event mode"));
}
FMI3_Export fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                                fmi3Boolean *terminateSimulation,
                                                fmi3Boolean *nominalsOfContinuousStatesChanged,
                                                fmi3Boolean *valuesOfContinuousStatesChanged,
                                                fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return S(core_unsupported(c, "fmi3UpdateDiscreteStates", "no event mode"));
}

#define NO_CLOCK_GET(N, ...)                                                                                   \
    FMI3_Export fmi3Status fmi3Get##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, __VA_ARGS__)  \
    {                                                                                                          \
        (void)vr; (void)nvr;                                                                                   \
        return S(core_unsupported(c, "fmi3Get" #N, "no clocks"));                                                     \
    }
#define NO_CLOCK_SET(N, ...)                                                                                   \
    FMI3_Export fmi3Status fmi3Set##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, __VA_ARGS__)  \
    {                                                                                                          \
        (void)vr; (void)nvr;                                                                                   \
        return S(core_unsupported(c, "fmi3Set" #N, "no clocks"));                                                     \
    }
NO_CLOCK_GET(IntervalDecimal, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
NO_CLOCK_GET(IntervalFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
NO_CLOCK_GET(ShiftDecimal, fmi3Float64 shifts[])
NO_CLOCK_GET(ShiftFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
NO_CLOCK_SET(IntervalDecimal, const fmi3Float64 intervals[])
NO_CLOCK_SET(IntervalFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
NO_CLOCK_SET(ShiftDecimal, const fmi3Float64 shifts[])
NO_CLOCK_SET(ShiftFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
#undef NO_CLOCK_GET
#undef NO_CLOCK_SET

FMI3_Export fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                                  fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return S(core_unsupported(c, "fmi3ActivateModelPartition", "no scheduled execution"));
}

/* ------------------------------------------------------------------ model exchange: not provided */

#define NO_ME(decl, fname, ...)                                                                                \
    FMI3_Export fmi3Status decl                                                                                \
    {                                                                                                          \
        __VA_ARGS__;                                                                                           \
        return S(core_unsupported(c, fname, "a co-simulation FMU, no model exchange"));                               \
    }
NO_ME(fmi3EnterContinuousTimeMode(fmi3Instance c), "fmi3EnterContinuousTimeMode", (void)0)
NO_ME(fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSet, fmi3Boolean *enterEventMode,
                                  fmi3Boolean *terminateSimulation),
      "fmi3CompletedIntegratorStep", (void)noSet; (void)enterEventMode; (void)terminateSimulation)
NO_ME(fmi3SetTime(fmi3Instance c, fmi3Float64 time), "fmi3SetTime", (void)time)
NO_ME(fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx), "fmi3SetContinuousStates",
      (void)x; (void)nx)
NO_ME(fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx),
      "fmi3GetContinuousStateDerivatives", (void)dx; (void)nx)
NO_ME(fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz), "fmi3GetEventIndicators",
      (void)z; (void)nz)
NO_ME(fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx), "fmi3GetContinuousStates",
      (void)x; (void)nx)
NO_ME(fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx),
      "fmi3GetNominalsOfContinuousStates", (void)x; (void)nx)
NO_ME(fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n), "fmi3GetNumberOfEventIndicators", (void)n)
NO_ME(fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n), "fmi3GetNumberOfContinuousStates", (void)n)
#undef NO_ME


/* ------------------------------------------------------------------ FMU state (rollback) */

FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    return S(core_get_state(c, FMUState, "fmi3GetFMUState"));
}
FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    return S(core_set_state(c, FMUState, "fmi3SetFMUState"));
}
FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    return S(core_free_state(c, FMUState, "fmi3FreeFMUState"));
}
FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    return S(core_state_size(c, FMUState, size, "fmi3SerializedFMUStateSize"));
}
FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                             size_t size)
{
    return S(core_serialize(c, FMUState, serializedState, size, "fmi3SerializeFMUState",
                            "fmi3SerializedFMUStateSize"));
}
FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState *FMUState)
{
    return S(core_deserialize(c, serializedState, size, FMUState, "fmi3DeserializeFMUState",
                              "instantiationToken"));
}

/* ------------------------------------------------------------------ co-simulation */

/* An invalid step (h <= 0, not finite) is fmi3Error and the error state; a step the slave cannot take whole is
 * fmi3Discard with *lastSuccessfulTime the time it got to. */
FMI3_Export fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                                  fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    int terminate = 0;
    double last = currentCommunicationPoint;
    int s = core_do_step(c, "fmi3DoStep", currentCommunicationPoint, communicationStepSize, &terminate, &last);
    if (terminateSimulation) *terminateSimulation = terminate ? fmi3True : fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = last;
    return S(s);
}
