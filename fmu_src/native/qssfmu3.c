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
#define STATE_MAGIC "QSSFMU3S"
#define QSS_SLAVE_BASE "Fmi3Slave"

/* finding, loading and starting Python; the C-API; the helper module (shared with qssfmu.c) */
#include "qsspython.h"

/* ------------------------------------------------------------------ instances */

enum {
    S_INSTANTIATED = 1, S_INIT = 2, S_STEP = 4, S_TERMINATED = 8, S_ERROR = 16,
    S_ANY = 31,
};
#define INSTANCE_MAGIC 0x51535333u /* "QSS3" */

typedef struct {
    unsigned magic;
    char *name;
    char *resources;
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
    int logging_on;
    int state;
    PyObject *cls, *obj, *queue, *strings;
} Instance;

typedef struct {
    unsigned magic;
    PyObject *obj;   /* what _get_fmu_state returned */
    PyObject *bytes; /* its serialisation, made by fmi3SerializedFMUStateSize */
} State;
#define STATE_OBJ_MAGIC 0x51535354u

static const char *state_name(int s)
{
    switch (s) {
    case S_INSTANTIATED: return "instantiated";
    case S_INIT: return "initialization mode";
    case S_STEP: return "step mode";
    case S_TERMINATED: return "terminated";
    default: return "error";
    }
}

static const char *status_category(fmi3Status s)
{
    switch (s) {
    case fmi3Warning: return "logStatusWarning";
    case fmi3Discard: return "logStatusDiscard";
    case fmi3Error: return "logStatusError";
    case fmi3Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

/* Pass a message to the host's logger: errors and warnings always, the rest with logging on
 * (FMI 3.0's logger takes the message as it is: no printf format). */
static void emit(fmi3LogMessageCallback logger, fmi3InstanceEnvironment env, int logging_on, fmi3Status status,
                 const char *category, const char *text)
{
    if (!logger) return;
    if (status < fmi3Warning && !logging_on) return;
    logger(env, status, category ? category : status_category(status), text);
}

static void logf_(Instance *in, fmi3Status status, const char *fmt, ...)
{
    char text[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    emit(in->logger, in->env, in->logging_on, status, NULL, text);
}

/* Forward what the slave logged (its log queue) to the host. */
static void drain_log(Instance *in)
{
    if (!in->queue) return;
    Py_ssize_t n = py.ListSize(in->queue);
    if (n <= 0) { if (n < 0) py.ErrClear(); return; }
    py.IncRef(in->queue);
    PyObject *items = helper_call("drain", tuple(1, in->queue));
    if (!items) { py.ErrClear(); return; }
    Py_ssize_t m = py.SeqSize(items);
    for (Py_ssize_t i = 0; i < m; i++) {
        PyObject *it = py.SeqGetItem(items, i);
        if (!it) { py.ErrClear(); continue; }
        PyObject *st = py.SeqGetItem(it, 0), *cat = py.SeqGetItem(it, 1), *msg = py.SeqGetItem(it, 2);
        if (st && cat && msg) {
            long s = py.LongAsLong(st);
            const char *c = py.UnicodeAsUTF8AndSize(cat, NULL);
            const char *t = py.UnicodeAsUTF8AndSize(msg, NULL);
            if (s < fmi3OK || s > fmi3Fatal) s = fmi3OK;
            if (c && t) emit(in->logger, in->env, in->logging_on, (fmi3Status)s, c, t);
        }
        if (st) py.DecRef(st);
        if (cat) py.DecRef(cat);
        if (msg) py.DecRef(msg);
        py.DecRef(it);
        py.ErrClear();
    }
    py.DecRef(items);
}

/* After a failed Python call: log the slave's messages and the exception, return fmi3Error. */
static fmi3Status python_error(Instance *in, const char *what, int to_error_state)
{
    char text[1536];
    exception_text(text, sizeof text);
    drain_log(in);
    char line[1700];
    snprintf(line, sizeof line, "%s: %s", what, text);
    emit(in->logger, in->env, in->logging_on, fmi3Error, "logStatusError", line);
    if (to_error_state) in->state = S_ERROR;
    return fmi3Error;
}

static Instance *as_instance(fmi3Instance c)
{
    Instance *in = (Instance *)c;
    return in && in->magic == INSTANCE_MAGIC ? in : NULL;
}

static Instance *check(fmi3Instance c, int allowed, const char *fname)
{
    Instance *in = as_instance(c);
    if (!in) return NULL;
    if (!(in->state & allowed)) {
        logf_(in, fmi3Error, "%s: not allowed in state %s", fname, state_name(in->state));
        return NULL;
    }
    if (!python_usable()) {
        logf_(in, fmi3Error, "%s: the process's Python is not running", fname);
        return NULL;
    }
    return in;
}

static void release_objects(Instance *in)
{
    if (in->strings) py.DecRef(in->strings);
    if (in->queue) py.DecRef(in->queue);
    if (in->obj) py.DecRef(in->obj);
    if (in->cls) py.DecRef(in->cls);
    in->strings = in->queue = in->obj = in->cls = NULL;
}

/* obj.<method>(*args) (args stolen); NULL with a Python error pending */
static PyObject *call_method(Instance *in, const char *method, PyObject *args)
{
    PyObject *f = py.GetAttrString(in->obj, method);
    if (!f) { if (args) py.DecRef(args); return NULL; }
    PyObject *r = py.CallObject(f, args);
    py.DecRef(f);
    if (args) py.DecRef(args);
    return r;
}

/* A call without a result beyond success: obj.<method>(*args). */
static fmi3Status simple_call(Instance *in, const char *method, PyObject *args, const char *fname, int error_state)
{
    PyObject *r = call_method(in, method, args);
    if (!r) return python_error(in, fname, error_state);
    py.DecRef(r);
    drain_log(in);
    return fmi3OK;
}

static PyObject *vr_list(const fmi3ValueReference vr[], size_t nvr)
{
    PyObject *l = py.ListNew((Py_ssize_t)nvr);
    if (!l) return NULL;
    for (size_t i = 0; i < nvr; i++) py.ListSetItem(l, (Py_ssize_t)i, py.LongFromUnsignedLong(vr[i]));
    return l;
}

#define GIL_ENTER PyGILState_STATE gil_ = py.GILEnsure()
#define GIL_LEAVE(st) do { fmi3Status r_ = (st); py.GILRelease(gil_); return r_; } while (0)

/* What this FMU does not provide: fmi3Error with a logged reason (any state, any instance). */
static fmi3Status unsupported(fmi3Instance c, const char *fname, const char *why)
{
    Instance *in = as_instance(c);
    if (in) logf_(in, fmi3Error, "%s: not supported by " QSS_MODEL_IDENTIFIER " (%s)", fname, why);
    return fmi3Error;
}

/* ------------------------------------------------------------------ common functions */

FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                                           const fmi3String categories[])
{
    (void)nCategories;
    (void)categories;
    Instance *in = as_instance(c);
    if (!in) return fmi3Error;
    in->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String token, fmi3String resourcePath,
                                fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                fmi3LogMessageCallback logger)
{
    const char *name = instanceName ? instanceName : "";
    char why[4096] = "";
#define FAIL(...)                                                                            \
    do {                                                                                     \
        char m_[4600];                                                                       \
        snprintf(m_, sizeof m_, __VA_ARGS__);                                                \
        emit(logger, env, 1, fmi3Error, "logStatusError", m_);                               \
        return NULL;                                                                         \
    } while (0)
    if (!token || strcmp(token, QSS_GUID) != 0)
        FAIL("fmi3InstantiateCoSimulation: wrong instantiationToken %s: this " QSS_MODEL_IDENTIFIER " binary has "
             QSS_GUID " (modelDescription.xml and binaries/ are from different builds)", token ? token : "(null)");
    if (!resourcePath || !*resourcePath)
        FAIL("fmi3InstantiateCoSimulation: no resourcePath (the FMU's resources folder is needed)");
    char *resources = uri_to_path(resourcePath);
    if (!resources) FAIL("fmi3InstantiateCoSimulation: out of memory");

    pthread_mutex_lock(&g_lock);
    if (!ensure_python(resources, why, sizeof why)) {
        pthread_mutex_unlock(&g_lock);
        free(resources);
        FAIL(QSS_MODEL_IDENTIFIER " %s", why);
    }
    Instance *in = calloc(1, sizeof *in);
    if (!in) { pthread_mutex_unlock(&g_lock); free(resources); FAIL("fmi3InstantiateCoSimulation: out of memory"); }
    in->magic = INSTANCE_MAGIC;
    in->name = strdup(name);
    in->resources = resources;
    in->logger = logger;
    in->env = env;
    in->logging_on = loggingOn ? 1 : 0;
    in->state = S_INSTANTIATED;

    PyGILState_STATE gil = py.GILEnsure();
    int ok = 0;
    PyObject *cls = helper_call("load", tuple(3, py.UnicodeFromString(resources),
                                              py.UnicodeFromString(QSS_PREFIX "slave"),
                                              py.UnicodeFromString(QSS_MODEL_IDENTIFIER)));
    if (cls) {
        in->cls = cls;
        PyObject *pair = helper_call("new", tuple(5, (py.IncRef(cls), cls), py.UnicodeFromString(name),
                                                  py.UnicodeFromString(resources), py.BoolFromLong(visible),
                                                  py.LongFromVoidPtr(in)));
        if (pair) {
            in->obj = py.SeqGetItem(pair, 0);
            in->queue = py.SeqGetItem(pair, 1);
            py.DecRef(pair);
            ok = in->obj && in->queue;
        }
    }
    if (!ok) {
        char text[1536];
        exception_text(text, sizeof text);
        drain_log(in);
        release_objects(in);
        snprintf(why, sizeof why, "could not create the slave: %s", text);
    } else {
        drain_log(in);
        g_instances++;
    }
    py.GILRelease(gil);
    pthread_mutex_unlock(&g_lock);
    if (!ok) {
        free(in->name);
        free(in->resources);
        in->magic = 0;
        free(in);
        FAIL(QSS_MODEL_IDENTIFIER " %s", why);
    }
    return in;
#undef FAIL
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
    return instantiate(instanceName, instantiationToken, resourcePath, visible, loggingOn, instanceEnvironment,
                       logMessage);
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

FMI3_Export void fmi3FreeInstance(fmi3Instance c)
{
    Instance *in = as_instance(c);
    if (!in) return;
    in->magic = 0;
    pthread_mutex_lock(&g_lock);
    if (python_usable()) {
        PyGILState_STATE gil = py.GILEnsure();
        release_objects(in);
        if (--g_instances == 0 && g_helper) {
            PyObject *r = helper_call("release", py.TupleNew(0));
            if (r) py.DecRef(r); else py.ErrClear();
            py.DecRef(g_helper);
            g_helper = NULL; /* made again by the next instance */
            g_checked = 0;
        }
        py.GILRelease(gil);
    } else {
        g_instances--; /* Python is gone (process exit): its objects go with it */
    }
    pthread_mutex_unlock(&g_lock);
    free(in->name);
    free(in->resources);
    free(in);
}

FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    Instance *in = check(c, S_INSTANTIATED, "fmi3EnterInitializationMode");
    if (!in) return fmi3Error;
    GIL_ENTER;
    fmi3Status s = simple_call(in, "setup_experiment", tuple(1, py.FloatFromDouble(startTime)),
                               "fmi3EnterInitializationMode", 0);
    if (s == fmi3OK) s = simple_call(in, "enter_initialization_mode", NULL, "fmi3EnterInitializationMode", 0);
    if (s == fmi3OK) in->state = S_INIT;
    GIL_LEAVE(s);
}

FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    Instance *in = check(c, S_INIT, "fmi3ExitInitializationMode");
    if (!in) return fmi3Error;
    GIL_ENTER;
    fmi3Status s = simple_call(in, "exit_initialization_mode", NULL, "fmi3ExitInitializationMode", 1);
    if (s == fmi3OK) in->state = S_STEP;
    GIL_LEAVE(s);
}

FMI3_Export fmi3Status fmi3Terminate(fmi3Instance c)
{
    Instance *in = check(c, S_STEP, "fmi3Terminate");
    if (!in) return fmi3Error;
    GIL_ENTER;
    fmi3Status s = simple_call(in, "terminate", NULL, "fmi3Terminate", 1);
    if (s == fmi3OK) in->state = S_TERMINATED;
    GIL_LEAVE(s);
}

FMI3_Export fmi3Status fmi3Reset(fmi3Instance c)
{
    Instance *in = check(c, S_ANY, "fmi3Reset");
    if (!in) return fmi3Error;
    GIL_ENTER;
    fmi3Status s = simple_call(in, "reset", NULL, "fmi3Reset", 1);
    if (s == fmi3OK) in->state = S_INSTANTIATED;
    GIL_LEAVE(s);
}

/* ------------------------------------------------------------------ get and set */

#define GET_STATES (S_INIT | S_STEP | S_TERMINATED | S_ERROR)
#define SET_STATES (S_INSTANTIATED | S_INIT | S_STEP)

enum { T_FLOAT64, T_INT32, T_BOOLEAN, T_STRING };

static fmi3Status get_values(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, void *values,
                             size_t nValues, int type, const char *method, const char *fname)
{
    Instance *in = check(c, GET_STATES, fname);
    if (!in) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    if (!vr || !values) { logf_(in, fmi3Error, "%s: null argument", fname); return fmi3Error; }
    GIL_ENTER;
    PyObject *r = call_method(in, method, tuple(1, vr_list(vr, nvr)));
    if (!r) GIL_LEAVE(python_error(in, fname, 0));
    Py_ssize_t n = py.SeqSize(r);
    if (n != (Py_ssize_t)nValues) {
        py.DecRef(r);
        py.ErrClear();
        drain_log(in);
        logf_(in, fmi3Error, "%s: the %lu value references have %ld values, nValues is %lu", fname,
              (unsigned long)nvr, (long)n, (unsigned long)nValues);
        GIL_LEAVE(fmi3Error);
    }
    PyObject *keep = NULL;
    if (type == T_STRING) keep = py.ListNew((Py_ssize_t)nValues);
    for (size_t i = 0; i < nValues; i++) {
        PyObject *it = py.SeqGetItem(r, (Py_ssize_t)i);
        if (!it) break;
        switch (type) {
        case T_FLOAT64: ((fmi3Float64 *)values)[i] = py.FloatAsDouble(it); break;
        case T_INT32: ((fmi3Int32 *)values)[i] = (fmi3Int32)py.LongAsLong(it); break;
        case T_BOOLEAN: ((fmi3Boolean *)values)[i] = py.IsTrue(it) > 0; break;
        default: {
            const char *s = py.UnicodeAsUTF8AndSize(it, NULL);
            ((fmi3String *)values)[i] = s;
            if (keep) { py.IncRef(it); py.ListSetItem(keep, (Py_ssize_t)i, it); }
        }
        }
        py.DecRef(it);
        if (py.ErrOccurred()) break;
    }
    py.DecRef(r);
    if (py.ErrOccurred()) {
        if (keep) py.DecRef(keep);
        GIL_LEAVE(python_error(in, fname, 0));
    }
    if (type == T_STRING) {
        if (in->strings) py.DecRef(in->strings); /* the strings of the previous fmi3GetString */
        in->strings = keep;
    }
    drain_log(in);
    GIL_LEAVE(fmi3OK);
}

static fmi3Status set_values(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const void *values,
                             size_t nValues, int type, const char *method, const char *fname)
{
    Instance *in = check(c, SET_STATES, fname);
    if (!in) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    if (!vr || (!values && nValues)) { logf_(in, fmi3Error, "%s: null argument", fname); return fmi3Error; }
    GIL_ENTER;
    PyObject *vals = py.ListNew((Py_ssize_t)nValues);
    for (size_t i = 0; vals && i < nValues; i++) {
        PyObject *o;
        switch (type) {
        case T_FLOAT64: o = py.FloatFromDouble(((const fmi3Float64 *)values)[i]); break;
        case T_INT32: o = py.LongFromLong(((const fmi3Int32 *)values)[i]); break;
        case T_BOOLEAN: o = py.BoolFromLong(((const fmi3Boolean *)values)[i] ? 1 : 0); break;
        default: {
            const char *s = ((const fmi3String *)values)[i];
            o = py.UnicodeFromString(s ? s : "");
        }
        }
        py.ListSetItem(vals, (Py_ssize_t)i, o);
    }
    /* the slave checks that the values fit the value references (arrays: one value per entry) */
    GIL_LEAVE(simple_call(in, method, tuple(2, vr_list(vr, nvr), vals), fname, 0));
}

FMI3_Export fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[],
                                      size_t nValues)
{
    return get_values(c, vr, nvr, v, nValues, T_FLOAT64, "get_float64", "fmi3GetFloat64");
}
FMI3_Export fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[],
                                    size_t nValues)
{
    return get_values(c, vr, nvr, v, nValues, T_INT32, "get_int32", "fmi3GetInt32");
}
FMI3_Export fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean v[],
                                      size_t nValues)
{
    return get_values(c, vr, nvr, v, nValues, T_BOOLEAN, "get_boolean", "fmi3GetBoolean");
}
FMI3_Export fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String v[],
                                     size_t nValues)
{
    return get_values(c, vr, nvr, v, nValues, T_STRING, "get_string", "fmi3GetString");
}
FMI3_Export fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                      const fmi3Float64 v[], size_t nValues)
{
    return set_values(c, vr, nvr, v, nValues, T_FLOAT64, "set_float64", "fmi3SetFloat64");
}
FMI3_Export fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 v[],
                                    size_t nValues)
{
    return set_values(c, vr, nvr, v, nValues, T_INT32, "set_int32", "fmi3SetInt32");
}
FMI3_Export fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                      const fmi3Boolean v[], size_t nValues)
{
    return set_values(c, vr, nvr, v, nValues, T_BOOLEAN, "set_boolean", "fmi3SetBoolean");
}
FMI3_Export fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String v[],
                                     size_t nValues)
{
    return set_values(c, vr, nvr, v, nValues, T_STRING, "set_string", "fmi3SetString");
}

/* The types this FMU has no variables of: fmi3Error, "not supported". */
#define NO_TYPE(T, N)                                                                                          \
    FMI3_Export fmi3Status fmi3Get##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T v[],        \
                                      size_t nValues)                                                          \
    {                                                                                                          \
        (void)vr; (void)nvr; (void)v; (void)nValues;                                                           \
        return unsupported(c, "fmi3Get" #N, "no variables of type " #N);                                      \
    }                                                                                                          \
    FMI3_Export fmi3Status fmi3Set##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T v[],  \
                                      size_t nValues)                                                          \
    {                                                                                                          \
        (void)vr; (void)nvr; (void)v; (void)nValues;                                                           \
        return unsupported(c, "fmi3Set" #N, "no variables of type " #N);                                      \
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
    return unsupported(c, "fmi3GetBinary", "no variables of type Binary");
}
FMI3_Export fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                     const size_t sizes[], const fmi3Binary v[], size_t nValues)
{
    (void)vr; (void)nvr; (void)sizes; (void)v; (void)nValues;
    return unsupported(c, "fmi3SetBinary", "no variables of type Binary");
}
FMI3_Export fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock v[])
{
    (void)vr; (void)nvr; (void)v;
    return unsupported(c, "fmi3GetClock", "no clocks");
}
FMI3_Export fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock v[])
{
    (void)vr; (void)nvr; (void)v;
    return unsupported(c, "fmi3SetClock", "no clocks");
}

/* ------------------------------------------------------------------ variable dependencies, derivatives */

FMI3_Export fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n)
{
    (void)vr; (void)n;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies", "the dependencies are in modelDescription.xml");
}
FMI3_Export fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                                   size_t elementIndicesOfDependent[],
                                                   fmi3ValueReference independents[],
                                                   size_t elementIndicesOfIndependents[],
                                                   fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return unsupported(c, "fmi3GetVariableDependencies", "the dependencies are in modelDescription.xml");
}
FMI3_Export fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(c, "fmi3GetDirectionalDerivative", "providesDirectionalDerivative=false");
}
FMI3_Export fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                                size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                                const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                                size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives=false");
}
FMI3_Export fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                                const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return unsupported(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder=0");
}

/* ------------------------------------------------------------------ configuration, event and clock modes */

FMI3_Export fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterConfigurationMode", "no structural parameters");
}
FMI3_Export fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    return unsupported(c, "fmi3ExitConfigurationMode", "no structural parameters");
}
FMI3_Export fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterEventMode", "no event mode");
}
FMI3_Export fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterStepMode", "no event mode: fmi3ExitInitializationMode enters step mode");
}
FMI3_Export fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    return unsupported(c, "fmi3EvaluateDiscreteStates", "no event mode");
}
FMI3_Export fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                                fmi3Boolean *terminateSimulation,
                                                fmi3Boolean *nominalsOfContinuousStatesChanged,
                                                fmi3Boolean *valuesOfContinuousStatesChanged,
                                                fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return unsupported(c, "fmi3UpdateDiscreteStates", "no event mode");
}

#define NO_CLOCK_GET(N, ...)                                                                                   \
    FMI3_Export fmi3Status fmi3Get##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, __VA_ARGS__)  \
    {                                                                                                          \
        (void)vr; (void)nvr;                                                                                   \
        return unsupported(c, "fmi3Get" #N, "no clocks");                                                     \
    }
#define NO_CLOCK_SET(N, ...)                                                                                   \
    FMI3_Export fmi3Status fmi3Set##N(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, __VA_ARGS__)  \
    {                                                                                                          \
        (void)vr; (void)nvr;                                                                                   \
        return unsupported(c, "fmi3Set" #N, "no clocks");                                                     \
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
    return unsupported(c, "fmi3ActivateModelPartition", "no scheduled execution");
}

/* ------------------------------------------------------------------ model exchange: not provided */

#define NO_ME(decl, fname, ...)                                                                                \
    FMI3_Export fmi3Status decl                                                                                \
    {                                                                                                          \
        __VA_ARGS__;                                                                                           \
        return unsupported(c, fname, "a co-simulation FMU, no model exchange");                               \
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

static State *as_state(Instance *in, fmi3FMUState s, const char *fname)
{
    State *st = (State *)s;
    if (!st || st->magic != STATE_OBJ_MAGIC) {
        logf_(in, fmi3Error, "%s: not an FMU state of " QSS_MODEL_IDENTIFIER, fname);
        return NULL;
    }
    return st;
}

FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    Instance *in = check(c, S_ANY, "fmi3GetFMUState");
    if (!in) return fmi3Error;
    if (!FMUState) { logf_(in, fmi3Error, "fmi3GetFMUState: null argument"); return fmi3Error; }
    State *st = NULL;
    if (*FMUState) {
        st = as_state(in, *FMUState, "fmi3GetFMUState");
        if (!st) return fmi3Error;
    }
    GIL_ENTER;
    PyObject *obj = call_method(in, "_get_fmu_state", NULL);
    if (!obj) GIL_LEAVE(python_error(in, "fmi3GetFMUState", 0));
    if (!st) {
        st = calloc(1, sizeof *st);
        if (!st) { py.DecRef(obj); logf_(in, fmi3Error, "fmi3GetFMUState: out of memory"); GIL_LEAVE(fmi3Error); }
        st->magic = STATE_OBJ_MAGIC;
        *FMUState = st;
    }
    if (st->obj) py.DecRef(st->obj);
    if (st->bytes) py.DecRef(st->bytes);
    st->obj = obj;
    st->bytes = NULL;
    drain_log(in);
    GIL_LEAVE(fmi3OK);
}

FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    Instance *in = check(c, S_ANY, "fmi3SetFMUState");
    if (!in) return fmi3Error;
    State *st = as_state(in, FMUState, "fmi3SetFMUState");
    if (!st) return fmi3Error;
    GIL_ENTER;
    py.IncRef(st->obj);
    fmi3Status s = simple_call(in, "_set_fmu_state", tuple(1, st->obj), "fmi3SetFMUState", 0);
    GIL_LEAVE(s);
}

FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    Instance *in = check(c, S_ANY, "fmi3FreeFMUState");
    if (!in) return fmi3Error;
    if (!FMUState || !*FMUState) return fmi3OK;
    State *st = as_state(in, *FMUState, "fmi3FreeFMUState");
    if (!st) return fmi3Error;
    GIL_ENTER;
    if (st->obj) py.DecRef(st->obj);
    if (st->bytes) py.DecRef(st->bytes);
    st->magic = 0;
    free(st);
    *FMUState = NULL;
    GIL_LEAVE(fmi3OK);
}

static const size_t HEADER = sizeof(STATE_MAGIC) - 1 + sizeof(QSS_GUID) - 1;

FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    Instance *in = check(c, S_ANY, "fmi3SerializedFMUStateSize");
    if (!in) return fmi3Error;
    State *st = as_state(in, FMUState, "fmi3SerializedFMUStateSize");
    if (!st || !size) return fmi3Error;
    GIL_ENTER;
    if (!st->bytes) {
        py.IncRef(st->obj);
        PyObject *b = call_method(in, "_fmu_state_to_bytes", tuple(1, st->obj));
        if (!b) GIL_LEAVE(python_error(in, "fmi3SerializedFMUStateSize", 0));
        if (!py.BytesAsString(b)) { py.DecRef(b); GIL_LEAVE(python_error(in, "fmi3SerializedFMUStateSize", 0)); }
        st->bytes = b;
    }
    *size = HEADER + (size_t)py.BytesSize(st->bytes);
    drain_log(in);
    GIL_LEAVE(fmi3OK);
}

FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                             size_t size)
{
    size_t need = 0;
    fmi3Status s = fmi3SerializedFMUStateSize(c, FMUState, &need);
    if (s != fmi3OK) return s;
    Instance *in = (Instance *)c;
    State *st = (State *)FMUState;
    if (!serializedState || size < need) {
        logf_(in, fmi3Error, "fmi3SerializeFMUState: buffer of %lu bytes, %lu needed", (unsigned long)size,
              (unsigned long)need);
        return fmi3Error;
    }
    GIL_ENTER;
    memcpy(serializedState, STATE_MAGIC, sizeof(STATE_MAGIC) - 1);
    memcpy(serializedState + sizeof(STATE_MAGIC) - 1, QSS_GUID, sizeof(QSS_GUID) - 1);
    memcpy(serializedState + HEADER, py.BytesAsString(st->bytes), need - HEADER);
    GIL_LEAVE(fmi3OK);
}

FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState *FMUState)
{
    Instance *in = check(c, S_ANY, "fmi3DeserializeFMUState");
    if (!in) return fmi3Error;
    if (!serializedState || !FMUState || size < HEADER || memcmp(serializedState, STATE_MAGIC, 8) != 0
        || memcmp(serializedState + 8, QSS_GUID, HEADER - 8) != 0) {
        logf_(in, fmi3Error, "fmi3DeserializeFMUState: not a serialized state of this " QSS_MODEL_IDENTIFIER
              " build (instantiationToken " QSS_GUID ")");
        return fmi3Error;
    }
    GIL_ENTER;
    PyObject *b = py.BytesFromStringAndSize((const char *)serializedState + HEADER, (Py_ssize_t)(size - HEADER));
    PyObject *obj = b ? call_method(in, "_fmu_state_from_bytes", tuple(1, b)) : NULL;
    if (!obj) GIL_LEAVE(python_error(in, "fmi3DeserializeFMUState", 0));
    State *st = calloc(1, sizeof *st);
    if (!st) { py.DecRef(obj); GIL_LEAVE(fmi3Error); }
    st->magic = STATE_OBJ_MAGIC;
    st->obj = obj;
    *FMUState = st;
    drain_log(in);
    GIL_LEAVE(fmi3OK);
}

/* ------------------------------------------------------------------ co-simulation */

/* An attribute of the step result as a long (default when it has none). */
static long result_attr(PyObject *r, const char *name, long dflt)
{
    if (!py.HasAttrString(r, name)) return dflt;
    PyObject *a = py.GetAttrString(r, name);
    if (!a) { py.ErrClear(); return dflt; }
    long v = py.LongAsLong(a);
    py.DecRef(a);
    if (py.ErrOccurred()) { py.ErrClear(); return dflt; }
    return v;
}

FMI3_Export fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                                  fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = currentCommunicationPoint;
    Instance *in = check(c, S_STEP, "fmi3DoStep");
    if (!in) return fmi3Error;
    GIL_ENTER;
    PyObject *r = call_method(in, "do_step", tuple(2, py.FloatFromDouble(currentCommunicationPoint),
                                                   py.FloatFromDouble(communicationStepSize)));
    if (!r) GIL_LEAVE(python_error(in, "fmi3DoStep", 1));
    long status;
    if (py.HasAttrString(r, "status")) { /* an Fmi3StepResult */
        status = result_attr(r, "status", fmi3Error);
        if (status < fmi3OK || status > fmi3Error) status = fmi3Error; /* never fatal */
        if (terminateSimulation) *terminateSimulation = result_attr(r, "terminateSimulation", 0) != 0;
    } else {
        int ok = py.IsTrue(r);
        if (ok < 0) { py.DecRef(r); GIL_LEAVE(python_error(in, "fmi3DoStep", 1)); }
        status = ok ? fmi3OK : fmi3Discard;
    }
    py.DecRef(r);
    if (status <= fmi3Warning && lastSuccessfulTime)
        *lastSuccessfulTime = currentCommunicationPoint + communicationStepSize;
    drain_log(in);
    GIL_LEAVE((fmi3Status)status);
}
