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
 * QSS_MIN_MINOR (11).  The Python part (finding and starting it, the C-API, the helper module) is
 * qsspython.h, shared with the FMI 3.0 layer qssfmu3.c.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fmi2/fmi2Functions.h"

#ifndef QSS_GUID
#define QSS_GUID "{00000000-0000-0000-0000-000000000000}"
#endif
#ifndef QSS_MODEL_IDENTIFIER
#define QSS_MODEL_IDENTIFIER "QSSVehicle"
#endif
#define STATE_MAGIC "QSSFMUS1"
#define QSS_SLAVE_BASE "Fmi2Slave"

/* finding, loading and starting Python; the C-API; the helper module (shared with qssfmu3.c) */
#include "qsspython.h"

/* ------------------------------------------------------------------ instances */

enum {
    S_INSTANTIATED = 1, S_INIT = 2, S_STEP = 4, S_TERMINATED = 8, S_ERROR = 16, S_FATAL = 32,
    S_ANY = 63, S_NOT_FATAL = 31,
};
#define INSTANCE_MAGIC 0x51535346u /* "QSSF" */

typedef struct {
    unsigned magic;
    char *name;
    char *resources;
    fmi2CallbackFunctions cb;
    int logging_on;
    int state;
    PyObject *cls, *obj, *queue, *strings;
} Instance;

typedef struct {
    unsigned magic;
    PyObject *obj;   /* what _get_fmu_state returned */
    PyObject *bytes; /* its serialisation, made by fmi2SerializedFMUstateSize */
} State;
#define STATE_OBJ_MAGIC 0x51535353u

static const char *state_name(int s)
{
    switch (s) {
    case S_INSTANTIATED: return "instantiated";
    case S_INIT: return "initialization mode";
    case S_STEP: return "step mode";
    case S_TERMINATED: return "terminated";
    case S_ERROR: return "error";
    default: return "fatal";
    }
}

static const char *status_category(fmi2Status s)
{
    switch (s) {
    case fmi2OK: return "logAll";
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

/* Pass a message to the host's logger: errors and warnings always, the rest with logging on.
 * '%' is doubled: FMI's logger takes a printf format. */
static void emit(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char *name, int logging_on,
                 fmi2Status status, const char *category, const char *text)
{
    if (!logger) return;
    if (status < fmi2Warning && !logging_on) return;
    size_t n = strlen(text), k = 0;
    char *buf = malloc(2 * n + 1);
    if (!buf) return;
    for (size_t i = 0; i < n; i++) {
        buf[k++] = text[i];
        if (text[i] == '%') buf[k++] = '%';
    }
    buf[k] = 0;
    logger(env, name ? name : "", status, category ? category : status_category(status), buf);
    free(buf);
}

static void logf_(Instance *in, fmi2Status status, const char *fmt, ...)
{
    char text[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    emit(in->cb.logger, in->cb.componentEnvironment, in->name, in->logging_on, status, NULL, text);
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
            if (s < fmi2OK || s > fmi2Pending) s = fmi2OK;
            if (c && t) emit(in->cb.logger, in->cb.componentEnvironment, in->name, in->logging_on,
                             (fmi2Status)s, c, t);
        }
        if (st) py.DecRef(st);
        if (cat) py.DecRef(cat);
        if (msg) py.DecRef(msg);
        py.DecRef(it);
        py.ErrClear();
    }
    py.DecRef(items);
}

/* After a failed Python call: log the slave's messages and the exception, return fmi2Error. */
static fmi2Status python_error(Instance *in, const char *what, int to_error_state)
{
    char text[1536];
    exception_text(text, sizeof text);
    drain_log(in);
    char line[1700];
    snprintf(line, sizeof line, "%s: %s", what, text);
    emit(in->cb.logger, in->cb.componentEnvironment, in->name, in->logging_on, fmi2Error, "logStatusError", line);
    if (to_error_state) in->state = S_ERROR;
    return fmi2Error;
}

/* ------------------------------------------------------------------ helpers for the calls */

static Instance *check(fmi2Component c, int allowed, const char *fname)
{
    Instance *in = (Instance *)c;
    if (!in || in->magic != INSTANCE_MAGIC) return NULL;
    if (!(in->state & allowed)) {
        logf_(in, fmi2Error, "%s: not allowed in state %s", fname, state_name(in->state));
        return NULL;
    }
    if (!python_usable()) {
        logf_(in, fmi2Error, "%s: the process's Python is not running", fname);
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

static PyObject *vr_list(const fmi2ValueReference vr[], size_t nvr)
{
    PyObject *l = py.ListNew((Py_ssize_t)nvr);
    if (!l) return NULL;
    for (size_t i = 0; i < nvr; i++) py.ListSetItem(l, (Py_ssize_t)i, py.LongFromUnsignedLong(vr[i]));
    return l;
}

#define GIL_ENTER PyGILState_STATE gil_ = py.GILEnsure()
#define GIL_LEAVE(st) do { fmi2Status r_ = (st); py.GILRelease(gil_); return r_; } while (0)

/* ------------------------------------------------------------------ common functions */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[])
{
    Instance *in = (Instance *)c;
    (void)nCategories;
    (void)categories;
    if (!in || in->magic != INSTANCE_MAGIC) return fmi2Error;
    in->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    fmi2ComponentEnvironment env = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName ? instanceName : "";
    char why[4096] = "";
#define FAIL(...)                                                                            \
    do {                                                                                     \
        char m_[4600];                                                                       \
        snprintf(m_, sizeof m_, __VA_ARGS__);                                                \
        emit(logger, env, name, 1, fmi2Error, "logStatusError", m_);                         \
        return NULL;                                                                         \
    } while (0)
    if (fmuType != fmi2CoSimulation)
        FAIL(QSS_MODEL_IDENTIFIER " is a co-simulation FMU: fmi2Instantiate with fmuType fmi2ModelExchange refused");
    if (!fmuGUID || strcmp(fmuGUID, QSS_GUID) != 0)
        FAIL("fmi2Instantiate: wrong GUID %s: this " QSS_MODEL_IDENTIFIER " binary has " QSS_GUID
             " (modelDescription.xml and binaries/ are from different builds)", fmuGUID ? fmuGUID : "(null)");
    if (!fmuResourceLocation || !*fmuResourceLocation)
        FAIL("fmi2Instantiate: no fmuResourceLocation (the FMU's resources folder is needed)");
    char *resources = uri_to_path(fmuResourceLocation);
    if (!resources) FAIL("fmi2Instantiate: out of memory");

    pthread_mutex_lock(&g_lock);
    if (!ensure_python(resources, why, sizeof why)) {
        pthread_mutex_unlock(&g_lock);
        free(resources);
        FAIL(QSS_MODEL_IDENTIFIER " %s", why);
    }
    Instance *in = calloc(1, sizeof *in);
    if (!in) { pthread_mutex_unlock(&g_lock); free(resources); FAIL("fmi2Instantiate: out of memory"); }
    in->magic = INSTANCE_MAGIC;
    in->name = strdup(name);
    in->resources = resources;
    if (functions) in->cb = *functions;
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

FMI2_Export void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = (Instance *)c;
    if (!in || in->magic != INSTANCE_MAGIC) return;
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

/* A call without a result beyond success: obj.<method>(*args). */
static fmi2Status simple_call(Instance *in, const char *method, PyObject *args, const char *fname,
                              int error_state)
{
    PyObject *r = call_method(in, method, args);
    if (!r) return python_error(in, fname, error_state);
    py.DecRef(r);
    drain_log(in);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *in = check(c, S_INSTANTIATED, "fmi2SetupExperiment");
    if (!in) return fmi2Error;
    GIL_ENTER;
    PyObject *args = tuple(3, py.FloatFromDouble(startTime), stopTimeDefined ? py.FloatFromDouble(stopTime) : none(),
                           toleranceDefined ? py.FloatFromDouble(tolerance) : none());
    GIL_LEAVE(simple_call(in, "setup_experiment", args, "fmi2SetupExperiment", 0));
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *in = check(c, S_INSTANTIATED, "fmi2EnterInitializationMode");
    if (!in) return fmi2Error;
    GIL_ENTER;
    fmi2Status s = simple_call(in, "enter_initialization_mode", NULL, "fmi2EnterInitializationMode", 0);
    if (s == fmi2OK) in->state = S_INIT;
    GIL_LEAVE(s);
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *in = check(c, S_INIT, "fmi2ExitInitializationMode");
    if (!in) return fmi2Error;
    GIL_ENTER;
    fmi2Status s = simple_call(in, "exit_initialization_mode", NULL, "fmi2ExitInitializationMode", 1);
    if (s == fmi2OK) in->state = S_STEP;
    GIL_LEAVE(s);
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *in = check(c, S_STEP, "fmi2Terminate");
    if (!in) return fmi2Error;
    GIL_ENTER;
    fmi2Status s = simple_call(in, "terminate", NULL, "fmi2Terminate", 1);
    if (s == fmi2OK) in->state = S_TERMINATED;
    GIL_LEAVE(s);
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *in = check(c, S_NOT_FATAL, "fmi2Reset");
    if (!in) return fmi2Error;
    GIL_ENTER;
    fmi2Status s;
    if (py.HasAttrString(in->obj, "reset")) {
        s = simple_call(in, "reset", NULL, "fmi2Reset", 1);
    } else {
        /* pythonfmu's reset: a new instance of the class */
        py.IncRef(in->cls);
        PyObject *pair = helper_call("new", tuple(5, in->cls, py.UnicodeFromString(in->name),
                                                  py.UnicodeFromString(in->resources), py.BoolFromLong(0),
                                                  py.LongFromVoidPtr(in)));
        PyObject *obj = pair ? py.SeqGetItem(pair, 0) : NULL;
        PyObject *queue = pair ? py.SeqGetItem(pair, 1) : NULL;
        if (pair) py.DecRef(pair);
        if (!obj || !queue) {
            if (obj) py.DecRef(obj);
            if (queue) py.DecRef(queue);
            s = python_error(in, "fmi2Reset", 1);
        } else {
            drain_log(in);
            py.DecRef(in->obj);
            py.DecRef(in->queue);
            in->obj = obj;
            in->queue = queue;
            drain_log(in);
            s = fmi2OK;
        }
    }
    if (s == fmi2OK) in->state = S_INSTANTIATED;
    GIL_LEAVE(s);
}

/* ------------------------------------------------------------------ get and set */

#define GET_STATES (S_INIT | S_STEP | S_TERMINATED | S_ERROR)
#define SET_STATES (S_INSTANTIATED | S_INIT | S_STEP)

enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING };

static fmi2Status get_values(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, void *values, int type,
                             const char *method, const char *fname)
{
    Instance *in = check(c, GET_STATES, fname);
    if (!in) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !values) { logf_(in, fmi2Error, "%s: null argument", fname); return fmi2Error; }
    GIL_ENTER;
    PyObject *r = call_method(in, method, tuple(1, vr_list(vr, nvr)));
    if (!r) GIL_LEAVE(python_error(in, fname, 0));
    Py_ssize_t n = py.SeqSize(r);
    if (n != (Py_ssize_t)nvr) {
        py.DecRef(r);
        py.ErrClear();
        logf_(in, fmi2Error, "%s: %s returned %ld values for %lu value references", fname, method, (long)n,
              (unsigned long)nvr);
        GIL_LEAVE(fmi2Error);
    }
    PyObject *keep = NULL;
    if (type == T_STRING) keep = py.ListNew((Py_ssize_t)nvr);
    for (size_t i = 0; i < nvr; i++) {
        PyObject *it = py.SeqGetItem(r, (Py_ssize_t)i);
        if (!it) break;
        switch (type) {
        case T_REAL: ((fmi2Real *)values)[i] = py.FloatAsDouble(it); break;
        case T_INTEGER: ((fmi2Integer *)values)[i] = (fmi2Integer)py.LongAsLong(it); break;
        case T_BOOLEAN: ((fmi2Boolean *)values)[i] = py.IsTrue(it) > 0 ? fmi2True : fmi2False; break;
        default: {
            const char *s = py.UnicodeAsUTF8AndSize(it, NULL);
            ((fmi2String *)values)[i] = s;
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
        if (in->strings) py.DecRef(in->strings); /* the strings of the previous fmi2GetString */
        in->strings = keep;
    }
    drain_log(in);
    GIL_LEAVE(fmi2OK);
}

static fmi2Status set_values(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const void *values,
                             int type, const char *method, const char *fname)
{
    Instance *in = check(c, SET_STATES, fname);
    if (!in) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !values) { logf_(in, fmi2Error, "%s: null argument", fname); return fmi2Error; }
    GIL_ENTER;
    PyObject *vals = py.ListNew((Py_ssize_t)nvr);
    for (size_t i = 0; vals && i < nvr; i++) {
        PyObject *o;
        switch (type) {
        case T_REAL: o = py.FloatFromDouble(((const fmi2Real *)values)[i]); break;
        case T_INTEGER: o = py.LongFromLong(((const fmi2Integer *)values)[i]); break;
        case T_BOOLEAN: o = py.BoolFromLong(((const fmi2Boolean *)values)[i] != fmi2False); break;
        default: {
            const char *s = ((const fmi2String *)values)[i];
            o = py.UnicodeFromString(s ? s : "");
        }
        }
        py.ListSetItem(vals, (Py_ssize_t)i, o);
    }
    GIL_LEAVE(simple_call(in, method, tuple(2, vr_list(vr, nvr), vals), fname, 0));
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return get_values(c, vr, nvr, value, T_REAL, "get_real", "fmi2GetReal");
}
FMI2_Export fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Integer value[])
{
    return get_values(c, vr, nvr, value, T_INTEGER, "get_integer", "fmi2GetInteger");
}
FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Boolean value[])
{
    return get_values(c, vr, nvr, value, T_BOOLEAN, "get_boolean", "fmi2GetBoolean");
}
FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    return get_values(c, vr, nvr, value, T_STRING, "get_string", "fmi2GetString");
}
FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[])
{
    return set_values(c, vr, nvr, value, T_REAL, "set_real", "fmi2SetReal");
}
FMI2_Export fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Integer value[])
{
    return set_values(c, vr, nvr, value, T_INTEGER, "set_integer", "fmi2SetInteger");
}
FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[])
{
    return set_values(c, vr, nvr, value, T_BOOLEAN, "set_boolean", "fmi2SetBoolean");
}
FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[])
{
    return set_values(c, vr, nvr, value, T_STRING, "set_string", "fmi2SetString");
}

/* ------------------------------------------------------------------ FMU state (rollback) */

static State *as_state(Instance *in, fmi2FMUstate s, const char *fname)
{
    State *st = (State *)s;
    if (!st || st->magic != STATE_OBJ_MAGIC) {
        logf_(in, fmi2Error, "%s: not an FMU state of " QSS_MODEL_IDENTIFIER, fname);
        return NULL;
    }
    return st;
}

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *in = check(c, S_NOT_FATAL, "fmi2GetFMUstate");
    if (!in) return fmi2Error;
    if (!FMUstate) { logf_(in, fmi2Error, "fmi2GetFMUstate: null argument"); return fmi2Error; }
    State *st = NULL;
    if (*FMUstate) {
        st = as_state(in, *FMUstate, "fmi2GetFMUstate");
        if (!st) return fmi2Error;
    }
    GIL_ENTER;
    PyObject *obj = call_method(in, "_get_fmu_state", NULL);
    if (!obj) GIL_LEAVE(python_error(in, "fmi2GetFMUstate", 0));
    if (!st) {
        st = calloc(1, sizeof *st);
        if (!st) { py.DecRef(obj); logf_(in, fmi2Error, "fmi2GetFMUstate: out of memory"); GIL_LEAVE(fmi2Error); }
        st->magic = STATE_OBJ_MAGIC;
        *FMUstate = st;
    }
    if (st->obj) py.DecRef(st->obj);
    if (st->bytes) py.DecRef(st->bytes);
    st->obj = obj;
    st->bytes = NULL;
    drain_log(in);
    GIL_LEAVE(fmi2OK);
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    Instance *in = check(c, S_NOT_FATAL, "fmi2SetFMUstate");
    if (!in) return fmi2Error;
    State *st = as_state(in, FMUstate, "fmi2SetFMUstate");
    if (!st) return fmi2Error;
    GIL_ENTER;
    py.IncRef(st->obj);
    fmi2Status s = simple_call(in, "_set_fmu_state", tuple(1, st->obj), "fmi2SetFMUstate", 0);
    GIL_LEAVE(s);
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *in = check(c, S_ANY, "fmi2FreeFMUstate");
    if (!in) return fmi2Error;
    if (!FMUstate || !*FMUstate) return fmi2OK;
    State *st = as_state(in, *FMUstate, "fmi2FreeFMUstate");
    if (!st) return fmi2Error;
    GIL_ENTER;
    if (st->obj) py.DecRef(st->obj);
    if (st->bytes) py.DecRef(st->bytes);
    st->magic = 0;
    free(st);
    *FMUstate = NULL;
    GIL_LEAVE(fmi2OK);
}

static const size_t HEADER = sizeof(STATE_MAGIC) - 1 + sizeof(QSS_GUID) - 1;

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    Instance *in = check(c, S_NOT_FATAL, "fmi2SerializedFMUstateSize");
    if (!in) return fmi2Error;
    State *st = as_state(in, FMUstate, "fmi2SerializedFMUstateSize");
    if (!st || !size) return fmi2Error;
    GIL_ENTER;
    if (!st->bytes) {
        py.IncRef(st->obj);
        PyObject *b = call_method(in, "_fmu_state_to_bytes", tuple(1, st->obj));
        if (!b) GIL_LEAVE(python_error(in, "fmi2SerializedFMUstateSize", 0));
        if (!py.BytesAsString(b)) { py.DecRef(b); GIL_LEAVE(python_error(in, "fmi2SerializedFMUstateSize", 0)); }
        st->bytes = b;
    }
    *size = HEADER + (size_t)py.BytesSize(st->bytes);
    drain_log(in);
    GIL_LEAVE(fmi2OK);
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                             size_t size)
{
    size_t need = 0;
    fmi2Status s = fmi2SerializedFMUstateSize(c, FMUstate, &need);
    if (s != fmi2OK) return s;
    Instance *in = (Instance *)c;
    State *st = (State *)FMUstate;
    if (!serializedState || size < need) {
        logf_(in, fmi2Error, "fmi2SerializeFMUstate: buffer of %lu bytes, %lu needed", (unsigned long)size,
              (unsigned long)need);
        return fmi2Error;
    }
    GIL_ENTER;
    memcpy(serializedState, STATE_MAGIC, sizeof(STATE_MAGIC) - 1);
    memcpy(serializedState + sizeof(STATE_MAGIC) - 1, QSS_GUID, sizeof(QSS_GUID) - 1);
    memcpy(serializedState + HEADER, py.BytesAsString(st->bytes), need - HEADER);
    GIL_LEAVE(fmi2OK);
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate)
{
    Instance *in = check(c, S_NOT_FATAL, "fmi2DeSerializeFMUstate");
    if (!in) return fmi2Error;
    if (!serializedState || !FMUstate || size < HEADER || memcmp(serializedState, STATE_MAGIC, 8) != 0
        || memcmp(serializedState + 8, QSS_GUID, HEADER - 8) != 0) {
        logf_(in, fmi2Error, "fmi2DeSerializeFMUstate: not a serialized state of this " QSS_MODEL_IDENTIFIER
              " build (GUID " QSS_GUID ")");
        return fmi2Error;
    }
    GIL_ENTER;
    PyObject *b = py.BytesFromStringAndSize(serializedState + HEADER, (Py_ssize_t)(size - HEADER));
    PyObject *obj = b ? call_method(in, "_fmu_state_from_bytes", tuple(1, b)) : NULL;
    if (!obj) GIL_LEAVE(python_error(in, "fmi2DeSerializeFMUstate", 0));
    State *st = calloc(1, sizeof *st);
    if (!st) { py.DecRef(obj); GIL_LEAVE(fmi2Error); }
    st->magic = STATE_OBJ_MAGIC;
    st->obj = obj;
    *FMUstate = st;
    drain_log(in);
    GIL_LEAVE(fmi2OK);
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    Instance *in = check(c, S_ANY, "fmi2GetDirectionalDerivative");
    if (in) logf_(in, fmi2Error, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)");
    return fmi2Error;
}

/* ------------------------------------------------------------------ co-simulation */

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    Instance *in = check(c, S_ANY, "fmi2SetRealInputDerivatives");
    if (in) logf_(in, fmi2Error, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false)");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    Instance *in = check(c, S_ANY, "fmi2GetRealOutputDerivatives");
    if (in) logf_(in, fmi2Error, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *in = check(c, S_STEP, "fmi2DoStep");
    if (!in) return fmi2Error;
    GIL_ENTER;
    PyObject *r = call_method(in, "do_step", tuple(2, py.FloatFromDouble(currentCommunicationPoint),
                                                   py.FloatFromDouble(communicationStepSize)));
    if (!r) GIL_LEAVE(python_error(in, "fmi2DoStep", 1));
    int ok = py.IsTrue(r);
    py.DecRef(r);
    if (ok < 0) GIL_LEAVE(python_error(in, "fmi2DoStep", 1));
    drain_log(in);
    GIL_LEAVE(ok ? fmi2OK : fmi2Discard);
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c)
{
    Instance *in = check(c, S_ANY, "fmi2CancelStep");
    if (in) logf_(in, fmi2Error, "fmi2CancelStep: doStep is synchronous, there is nothing to cancel");
    return fmi2Error;
}

static fmi2Status no_status(fmi2Component c, const char *fname)
{
    Instance *in = check(c, S_ANY, fname);
    if (!in) return fmi2Error;
    logf_(in, fmi2Discard, "%s: no asynchronous status (doStep is synchronous)", fname);
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStatus");
}
FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetRealStatus");
}
FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}
FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s; (void)value;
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

static fmi2Status no_model_exchange(fmi2Component c, const char *fname)
{
    Instance *in = (Instance *)c;
    if (in && in->magic == INSTANCE_MAGIC)
        logf_(in, fmi2Error, "%s: " QSS_MODEL_IDENTIFIER " is a co-simulation FMU (no model exchange)", fname);
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2EnterEventMode(fmi2Component c) { return no_model_exchange(c, "fmi2EnterEventMode"); }
FMI2_Export fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    (void)info;
    return no_model_exchange(c, "fmi2NewDiscreteStates");
}
FMI2_Export fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    return no_model_exchange(c, "fmi2EnterContinuousTimeMode");
}
FMI2_Export fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return no_model_exchange(c, "fmi2CompletedIntegratorStep");
}
FMI2_Export fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    (void)time;
    return no_model_exchange(c, "fmi2SetTime");
}
FMI2_Export fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    (void)x; (void)nx;
    return no_model_exchange(c, "fmi2SetContinuousStates");
}
FMI2_Export fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    (void)derivatives; (void)nx;
    return no_model_exchange(c, "fmi2GetDerivatives");
}
FMI2_Export fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    (void)eventIndicators; (void)ni;
    return no_model_exchange(c, "fmi2GetEventIndicators");
}
FMI2_Export fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    (void)x; (void)nx;
    return no_model_exchange(c, "fmi2GetContinuousStates");
}
FMI2_Export fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    (void)x_nominal; (void)nx;
    return no_model_exchange(c, "fmi2GetNominalsOfContinuousStates");
}
