/* qsscore.h: the one native core of qsslap's QSSVehicle FMU, shared by the FMI 2.0 entry file
 * (qssfmu.c) and the FMI 3.0 entry file (qssfmu3.c).
 *
 * Everything that does not depend on the FMI version lives here, once: the instance, the
 * co-simulation state machine, logging (errors always, the rest with logging on), the mapping of a
 * Python exception to an error status, the value-reference lists and value conversions, the FMU
 * state (get, set, free, serialise, with the state machine's state in it), and the step semantics
 * (an invalid step is an error with the error state; a step the slave cannot take whole is a
 * discard with the last successful time).  The entry files only translate their FMI version's
 * signatures, types and status enum to these functions (docs/fmu.md, "The native layer").
 *
 * Statuses are the values both standards share: OK 0, Warning 1, Discard 2, Error 3, Fatal 4
 * (fmi2Status and fmi3Status have the same numbers).  Fatal is never returned.
 *
 * Before including it the entry file defines (besides what qsspython.h needs):
 *   QSS_FMI            2 or 3 (the prefix of the function names in messages: "fmi2" / "fmi3")
 *   STATE_MAGIC        8 characters, the head of a serialized FMU state
 *   INSTANCE_MAGIC     an unsigned marker of a live instance
 *   qss_bool, qss_int  the version's Boolean and Integer/Int32 types
 * and after including it the function
 *   static void host_log(void *logger, void *env, const char *name, int status, const char *category,
 *                        const char *text);
 * which calls the host's logger callback of its version (declared below).
 */
#ifndef QSSCORE_H
#define QSSCORE_H

#include <math.h>

#include "qsspython.h"

#define Q_OK 0
#define Q_WARNING 1
#define Q_DISCARD 2
#define Q_ERROR 3
#define Q_FATAL 4

#if QSS_FMI == 3
#define FMI_NAME(f) "fmi3" f
#else
#define FMI_NAME(f) "fmi2" f
#endif

static void host_log(void *logger, void *env, const char *name, int status, const char *category, const char *text);

/* ------------------------------------------------------------------ instances */

enum {
    S_INSTANTIATED = 1, S_INIT = 2, S_STEP = 4, S_TERMINATED = 8, S_ERROR = 16,
    S_ANY = 31,
};
#define GET_STATES (S_INIT | S_STEP | S_TERMINATED | S_ERROR)
#define SET_STATES (S_INSTANTIATED | S_INIT | S_STEP)

typedef struct {
    unsigned magic;
    char *name;
    char *resources;
    void *logger; /* the host's logger callback (fmi2CallbackLogger or fmi3LogMessageCallback) */
    void *env;    /* its first argument */
    int logging_on;
    int state;
    double last_successful_time; /* after a discarded step: the time the slave got to */
    PyObject *cls, *obj, *queue, *strings;
} Instance;

typedef struct {
    unsigned magic;
    int mstate;      /* the state machine's state when the FMU state was taken */
    double last_successful_time;
    PyObject *obj;   /* what _get_fmu_state returned */
    PyObject *bytes; /* its serialisation, made by the size query */
} State;
#define STATE_OBJ_MAGIC (INSTANCE_MAGIC ^ 0x00000f0fu)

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

static const char *status_category(int s)
{
    switch (s) {
    case Q_WARNING: return "logStatusWarning";
    case Q_DISCARD: return "logStatusDiscard";
    case Q_ERROR: return "logStatusError";
    case Q_FATAL: return "logStatusFatal";
    default: return "logAll";
    }
}

/* Pass a message to the host's logger: errors and warnings always, the rest with logging on. */
static void emit(void *logger, void *env, const char *name, int logging_on, int status, const char *category,
                 const char *text)
{
    if (!logger) return;
    if (status < Q_WARNING && !logging_on) return;
    host_log(logger, env, name ? name : "", status, category ? category : status_category(status), text);
}

static void logf_(Instance *in, int status, const char *fmt, ...)
{
    char text[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    emit(in->logger, in->env, in->name, in->logging_on, status, NULL, text);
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
            if (s < Q_OK || s > Q_FATAL) s = Q_OK;
            if (c && t) emit(in->logger, in->env, in->name, in->logging_on, (int)s, c, t);
        }
        if (st) py.DecRef(st);
        if (cat) py.DecRef(cat);
        if (msg) py.DecRef(msg);
        py.DecRef(it);
        py.ErrClear();
    }
    py.DecRef(items);
}

/* After a failed Python call: log the slave's messages and the exception, return Q_ERROR. */
static int python_error(Instance *in, const char *what, int to_error_state)
{
    char text[1536];
    exception_text(text, sizeof text);
    drain_log(in);
    char line[1700];
    snprintf(line, sizeof line, "%s: %s", what, text);
    emit(in->logger, in->env, in->name, in->logging_on, Q_ERROR, "logStatusError", line);
    if (to_error_state) in->state = S_ERROR;
    return Q_ERROR;
}

static Instance *as_instance(void *c)
{
    Instance *in = (Instance *)c;
    return in && in->magic == INSTANCE_MAGIC ? in : NULL;
}

static Instance *check(void *c, int allowed, const char *fname)
{
    Instance *in = as_instance(c);
    if (!in) return NULL;
    if (!(in->state & allowed)) {
        logf_(in, Q_ERROR, "%s: not allowed in state %s", fname, state_name(in->state));
        return NULL;
    }
    if (!python_usable()) {
        logf_(in, Q_ERROR, "%s: the process's Python is not running", fname);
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
static int simple_call(Instance *in, const char *method, PyObject *args, const char *fname, int error_state)
{
    PyObject *r = call_method(in, method, args);
    if (!r) return python_error(in, fname, error_state);
    py.DecRef(r);
    drain_log(in);
    return Q_OK;
}

static PyObject *vr_list(const unsigned int vr[], size_t nvr)
{
    PyObject *l = py.ListNew((Py_ssize_t)nvr);
    if (!l) return NULL;
    for (size_t i = 0; i < nvr; i++) py.ListSetItem(l, (Py_ssize_t)i, py.LongFromUnsignedLong(vr[i]));
    return l;
}

#define GIL_ENTER PyGILState_STATE gil_ = py.GILEnsure()
#define GIL_LEAVE(st) do { int r_ = (st); py.GILRelease(gil_); return r_; } while (0)

/* What this FMU does not provide: an error with a logged reason (any state, any instance). */
static int core_unsupported(void *c, const char *fname, const char *why)
{
    Instance *in = as_instance(c);
    if (in) logf_(in, Q_ERROR, "%s: not supported by " QSS_MODEL_IDENTIFIER " (%s)", fname, why);
    return Q_ERROR;
}

static int core_set_debug_logging(void *c, int on)
{
    Instance *in = as_instance(c);
    if (!in) return Q_ERROR;
    in->logging_on = on ? 1 : 0;
    return Q_OK;
}

/* ------------------------------------------------------------------ life cycle */

/* A new instance: token (GUID / instantiationToken) compared, Python found and started, the slave class
 * imported from the resources and instantiated.  NULL with the reason logged. */
static Instance *core_instantiate(const char *instance_name, const char *token, const char *resource_uri,
                                  int visible, int logging_on, void *logger, void *env, const char *fname,
                                  const char *token_word, const char *resource_word)
{
    const char *name = instance_name ? instance_name : "";
    char why[4096] = "";
#define FAIL(...)                                                                            \
    do {                                                                                     \
        char m_[4600];                                                                       \
        snprintf(m_, sizeof m_, __VA_ARGS__);                                                \
        emit(logger, env, name, 1, Q_ERROR, "logStatusError", m_);                           \
        return NULL;                                                                         \
    } while (0)
    if (!token || strcmp(token, QSS_GUID) != 0)
        FAIL("%s: wrong %s %s: this " QSS_MODEL_IDENTIFIER " binary has " QSS_GUID
             " (modelDescription.xml and binaries/ are from different builds)", fname, token_word,
             token ? token : "(null)");
    if (!resource_uri || !*resource_uri)
        FAIL("%s: no %s (the FMU's resources folder is needed)", fname, resource_word);
    char *resources = uri_to_path(resource_uri);
    if (!resources) FAIL("%s: out of memory", fname);

    pthread_mutex_lock(&g_lock);
    if (!ensure_python(resources, why, sizeof why)) {
        pthread_mutex_unlock(&g_lock);
        free(resources);
        FAIL(QSS_MODEL_IDENTIFIER " %s", why);
    }
    Instance *in = calloc(1, sizeof *in);
    if (!in) { pthread_mutex_unlock(&g_lock); free(resources); FAIL("%s: out of memory", fname); }
    in->magic = INSTANCE_MAGIC;
    in->name = strdup(name);
    in->resources = resources;
    in->logger = logger;
    in->env = env;
    in->logging_on = logging_on ? 1 : 0;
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
        if (*g_info) logf_(in, Q_OK, QSS_MODEL_IDENTIFIER " %s", g_info);
        drain_log(in);
        g_instances++;
    }
    if (g_instances == 0) release_modules(); /* a failed first instance leaves nothing behind */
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

static void core_free(void *c)
{
    Instance *in = as_instance(c);
    if (!in) return;
    in->magic = 0;
    pthread_mutex_lock(&g_lock);
    if (python_usable()) {
        PyGILState_STATE gil = py.GILEnsure();
        release_objects(in);
        if (--g_instances == 0) release_modules();
        py.GILRelease(gil);
    } else {
        g_instances--; /* Python is gone (process exit): its objects go with it */
    }
    pthread_mutex_unlock(&g_lock);
    free(in->name);
    free(in->resources);
    free(in);
}

/* setup_experiment(start[, stop|None, tolerance|None]): nargs 3 (FMI 2.0) or 1 (FMI 3.0). */
static int core_setup_experiment(void *c, const char *fname, int nargs, double start, int stop_defined,
                                 double stop, int tol_defined, double tol)
{
    Instance *in = check(c, S_INSTANTIATED, fname);
    if (!in) return Q_ERROR;
    GIL_ENTER;
    PyObject *args = nargs == 1 ? tuple(1, py.FloatFromDouble(start))
                                : tuple(3, py.FloatFromDouble(start), stop_defined ? py.FloatFromDouble(stop) : none(),
                                        tol_defined ? py.FloatFromDouble(tol) : none());
    GIL_LEAVE(simple_call(in, "setup_experiment", args, fname, 0));
}

/* A state-machine transition: from `allowed`, obj.<method>() and then `next` (an exception: the error
 * state when `error_state`). */
static int core_transition(void *c, int allowed, const char *method, const char *fname, int error_state, int next)
{
    Instance *in = check(c, allowed, fname);
    if (!in) return Q_ERROR;
    GIL_ENTER;
    int s = simple_call(in, method, NULL, fname, error_state);
    if (s == Q_OK) in->state = next;
    GIL_LEAVE(s);
}

/* fmi*Terminate.  Called while the process's Python is already finalizing (a host that terminates its
 * instances from an exit handler, as libcosim does), there is nothing left to do in Python: the instance
 * is terminated quietly (the slave's terminate only ends step mode). */
static int core_terminate(void *c, const char *fname)
{
    Instance *in = as_instance(c);
    if (in && in->state == S_STEP && g_python_ready && !python_usable()) {
        in->state = S_TERMINATED;
        return Q_OK;
    }
    return core_transition(c, S_STEP, "terminate", fname, 1, S_TERMINATED);
}

static int core_reset(void *c, const char *fname)
{
    Instance *in = check(c, S_ANY, fname);
    if (!in) return Q_ERROR;
    GIL_ENTER;
    int s;
    if (py.HasAttrString(in->obj, "reset")) {
        s = simple_call(in, "reset", NULL, fname, 1);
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
            s = python_error(in, fname, 1);
        } else {
            drain_log(in);
            py.DecRef(in->obj);
            py.DecRef(in->queue);
            in->obj = obj;
            in->queue = queue;
            drain_log(in);
            s = Q_OK;
        }
    }
    if (s == Q_OK) {
        in->state = S_INSTANTIATED;
        in->last_successful_time = 0.0;
    }
    GIL_LEAVE(s);
}

/* An attribute of a Python object as a long / a double (dflt when it has none). */
static long attr_long(PyObject *r, const char *name, long dflt)
{
    if (!py.HasAttrString(r, name)) return dflt;
    PyObject *a = py.GetAttrString(r, name);
    if (!a) { py.ErrClear(); return dflt; }
    long v = py.LongAsLong(a);
    py.DecRef(a);
    if (py.ErrOccurred()) { py.ErrClear(); return dflt; }
    return v;
}

static double attr_double(PyObject *r, const char *name, double dflt)
{
    if (!py.HasAttrString(r, name)) return dflt;
    PyObject *a = py.GetAttrString(r, name);
    if (!a) { py.ErrClear(); return dflt; }
    double v = py.FloatAsDouble(a);
    py.DecRef(a);
    if (py.ErrOccurred()) { py.ErrClear(); return dflt; }
    return v;
}

/* do_step(t, h).  The slave answers truthy (OK), falsy (discard: it got as far as its attribute
 * last_successful_time) or a step result with .status (FMI 3.0: Fmi3StepResult; an error there puts the
 * instance in the error state as an exception does).  An invalid step (h <= 0, not finite, or t not finite)
 * is refused here: Q_ERROR and the error state (the standard's), from which a saved FMU state or reset
 * recovers. *last_time: where the instance is after the call; *terminate: the slave asked to end. */
static int core_do_step(void *c, const char *fname, double t, double h, int *terminate, double *last_time)
{
    if (terminate) *terminate = 0;
    if (last_time) *last_time = t;
    Instance *in = check(c, S_STEP, fname);
    if (!in) return Q_ERROR;
    in->last_successful_time = t;
    if (!(isfinite(h) && h > 0.0) || !isfinite(t) || !isfinite(t + h)) {
        logf_(in, Q_ERROR, "%s: invalid step: communicationStepSize must be a finite number > 0 and "
              "currentCommunicationPoint finite, got %g at %g (the instance is in the error state: "
              "set an FMU state taken before, or reset)", fname, h, t);
        in->state = S_ERROR;
        return Q_ERROR;
    }
    GIL_ENTER;
    PyObject *r = call_method(in, "do_step", tuple(2, py.FloatFromDouble(t), py.FloatFromDouble(h)));
    if (!r) GIL_LEAVE(python_error(in, fname, 1));
    long status;
    if (py.HasAttrString(r, "status")) { /* a step result */
        status = attr_long(r, "status", Q_ERROR);
        if (status < Q_OK || status > Q_ERROR) status = Q_ERROR; /* never fatal */
        if (terminate) *terminate = attr_long(r, "terminateSimulation", 0) != 0;
    } else {
        int ok = py.IsTrue(r);
        if (ok < 0) { py.DecRef(r); GIL_LEAVE(python_error(in, fname, 1)); }
        status = ok ? Q_OK : Q_DISCARD;
    }
    py.DecRef(r);
    if (status <= Q_WARNING) in->last_successful_time = t + h;
    else if (status == Q_DISCARD) in->last_successful_time = attr_double(in->obj, "last_successful_time", t);
    else in->state = S_ERROR;
    if (last_time) *last_time = in->last_successful_time;
    drain_log(in);
    GIL_LEAVE((int)status);
}

/* ------------------------------------------------------------------ get and set */

enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING };

/* Values of `nvr` value references into `values` (nValues of them: FMI 3.0 arrays expanded). */
static int core_get(void *c, const unsigned int vr[], size_t nvr, void *values, size_t nValues, int type,
                    const char *method, const char *fname)
{
    Instance *in = check(c, GET_STATES, fname);
    if (!in) return Q_ERROR;
    if (nvr == 0) return Q_OK;
    if (!vr || !values) { logf_(in, Q_ERROR, "%s: null argument", fname); return Q_ERROR; }
    GIL_ENTER;
    PyObject *r = call_method(in, method, tuple(1, vr_list(vr, nvr)));
    if (!r) GIL_LEAVE(python_error(in, fname, 0));
    Py_ssize_t n = py.SeqSize(r);
    if (n != (Py_ssize_t)nValues) {
        py.DecRef(r);
        py.ErrClear();
        drain_log(in);
        logf_(in, Q_ERROR, "%s: the %lu value references have %ld values, %lu expected", fname, (unsigned long)nvr,
              (long)n, (unsigned long)nValues);
        GIL_LEAVE(Q_ERROR);
    }
    PyObject *keep = NULL;
    if (type == T_STRING) keep = py.ListNew((Py_ssize_t)nValues);
    for (size_t i = 0; i < nValues; i++) {
        PyObject *it = py.SeqGetItem(r, (Py_ssize_t)i);
        if (!it) break;
        switch (type) {
        case T_REAL: ((double *)values)[i] = py.FloatAsDouble(it); break;
        case T_INTEGER: ((qss_int *)values)[i] = (qss_int)py.LongAsLong(it); break;
        case T_BOOLEAN: ((qss_bool *)values)[i] = py.IsTrue(it) > 0; break;
        default: {
            const char *s = py.UnicodeAsUTF8AndSize(it, NULL);
            ((const char **)values)[i] = s;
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
        if (in->strings) py.DecRef(in->strings); /* the strings of the previous string getter */
        in->strings = keep;
    }
    drain_log(in);
    GIL_LEAVE(Q_OK);
}

/* The slave checks that the values fit the value references (FMI 3.0 arrays: one value per entry);
 * a refused value leaves the instance in its state. */
static int core_set(void *c, const unsigned int vr[], size_t nvr, const void *values, size_t nValues, int type,
                    const char *method, const char *fname)
{
    Instance *in = check(c, SET_STATES, fname);
    if (!in) return Q_ERROR;
    if (nvr == 0) return Q_OK;
    if (!vr || (!values && nValues)) { logf_(in, Q_ERROR, "%s: null argument", fname); return Q_ERROR; }
    GIL_ENTER;
    PyObject *vals = py.ListNew((Py_ssize_t)nValues);
    for (size_t i = 0; vals && i < nValues; i++) {
        PyObject *o;
        switch (type) {
        case T_REAL: o = py.FloatFromDouble(((const double *)values)[i]); break;
        case T_INTEGER: o = py.LongFromLong(((const qss_int *)values)[i]); break;
        case T_BOOLEAN: o = py.BoolFromLong(((const qss_bool *)values)[i] ? 1 : 0); break;
        default: {
            const char *s = ((const char *const *)values)[i];
            o = py.UnicodeFromString(s ? s : "");
        }
        }
        py.ListSetItem(vals, (Py_ssize_t)i, o);
    }
    GIL_LEAVE(simple_call(in, method, tuple(2, vr_list(vr, nvr), vals), fname, 0));
}

/* ------------------------------------------------------------------ FMU state (rollback) */

static State *as_state(Instance *in, void *s, const char *fname)
{
    State *st = (State *)s;
    if (!st || st->magic != STATE_OBJ_MAGIC) {
        logf_(in, Q_ERROR, "%s: not an FMU state of " QSS_MODEL_IDENTIFIER, fname);
        return NULL;
    }
    return st;
}

/* *slot: NULL (a new state) or a state to overwrite. */
static int core_get_state(void *c, void **slot, const char *fname)
{
    Instance *in = check(c, S_ANY, fname);
    if (!in) return Q_ERROR;
    if (!slot) { logf_(in, Q_ERROR, "%s: null argument", fname); return Q_ERROR; }
    State *st = NULL;
    if (*slot) {
        st = as_state(in, *slot, fname);
        if (!st) return Q_ERROR;
    }
    GIL_ENTER;
    PyObject *obj = call_method(in, "_get_fmu_state", NULL);
    if (!obj) GIL_LEAVE(python_error(in, fname, 0));
    if (!st) {
        st = calloc(1, sizeof *st);
        if (!st) { py.DecRef(obj); logf_(in, Q_ERROR, "%s: out of memory", fname); GIL_LEAVE(Q_ERROR); }
        st->magic = STATE_OBJ_MAGIC;
        *slot = st;
    }
    if (st->obj) py.DecRef(st->obj);
    if (st->bytes) py.DecRef(st->bytes);
    st->obj = obj;
    st->bytes = NULL;
    st->mstate = in->state;
    st->last_successful_time = in->last_successful_time;
    drain_log(in);
    GIL_LEAVE(Q_OK);
}

/* Restores the slave's state and the state machine's (also out of the error state). */
static int core_set_state(void *c, void *s, const char *fname)
{
    Instance *in = check(c, S_ANY, fname);
    if (!in) return Q_ERROR;
    State *st = as_state(in, s, fname);
    if (!st) return Q_ERROR;
    GIL_ENTER;
    py.IncRef(st->obj);
    int r = simple_call(in, "_set_fmu_state", tuple(1, st->obj), fname, 0);
    if (r == Q_OK) {
        in->state = st->mstate;
        in->last_successful_time = st->last_successful_time;
    }
    GIL_LEAVE(r);
}

static int core_free_state(void *c, void **slot, const char *fname)
{
    Instance *in = check(c, S_ANY, fname);
    if (!in) return Q_ERROR;
    if (!slot || !*slot) return Q_OK;
    State *st = as_state(in, *slot, fname);
    if (!st) return Q_ERROR;
    GIL_ENTER;
    if (st->obj) py.DecRef(st->obj);
    if (st->bytes) py.DecRef(st->bytes);
    st->magic = 0;
    free(st);
    *slot = NULL;
    GIL_LEAVE(Q_OK);
}

/* serialized form: STATE_MAGIC (8), the GUID, the state machine's state (1 byte), the slave's bytes */
static const size_t HEADER = sizeof(STATE_MAGIC) - 1 + sizeof(QSS_GUID) - 1 + 1;

static int core_state_size(void *c, void *s, size_t *size, const char *fname)
{
    Instance *in = check(c, S_ANY, fname);
    if (!in) return Q_ERROR;
    State *st = as_state(in, s, fname);
    if (!st || !size) return Q_ERROR;
    GIL_ENTER;
    if (!st->bytes) {
        py.IncRef(st->obj);
        PyObject *b = call_method(in, "_fmu_state_to_bytes", tuple(1, st->obj));
        if (!b) GIL_LEAVE(python_error(in, fname, 0));
        if (!py.BytesAsString(b)) { py.DecRef(b); GIL_LEAVE(python_error(in, fname, 0)); }
        st->bytes = b;
    }
    *size = HEADER + (size_t)py.BytesSize(st->bytes);
    drain_log(in);
    GIL_LEAVE(Q_OK);
}

static int core_serialize(void *c, void *s, unsigned char *out, size_t size, const char *fname,
                          const char *size_fname)
{
    size_t need = 0;
    int r = core_state_size(c, s, &need, size_fname);
    if (r != Q_OK) return r;
    Instance *in = (Instance *)c;
    State *st = (State *)s;
    if (!out || size < need) {
        logf_(in, Q_ERROR, "%s: buffer of %lu bytes, %lu needed", fname, (unsigned long)size, (unsigned long)need);
        return Q_ERROR;
    }
    GIL_ENTER;
    memcpy(out, STATE_MAGIC, sizeof(STATE_MAGIC) - 1);
    memcpy(out + sizeof(STATE_MAGIC) - 1, QSS_GUID, sizeof(QSS_GUID) - 1);
    out[HEADER - 1] = (unsigned char)st->mstate;
    memcpy(out + HEADER, py.BytesAsString(st->bytes), need - HEADER);
    GIL_LEAVE(Q_OK);
}

static int core_deserialize(void *c, const unsigned char *data, size_t size, void **slot, const char *fname,
                            const char *token_word)
{
    Instance *in = check(c, S_ANY, fname);
    if (!in) return Q_ERROR;
    int mstate = data && size >= HEADER ? data[HEADER - 1] : 0;
    if (!data || !slot || size < HEADER || memcmp(data, STATE_MAGIC, 8) != 0
        || memcmp(data + 8, QSS_GUID, HEADER - 9) != 0 || !(mstate & S_ANY) || (mstate & (mstate - 1))) {
        logf_(in, Q_ERROR, "%s: not a serialized state of this " QSS_MODEL_IDENTIFIER " build (%s " QSS_GUID ")",
              fname, token_word);
        return Q_ERROR;
    }
    GIL_ENTER;
    PyObject *b = py.BytesFromStringAndSize((const char *)data + HEADER, (Py_ssize_t)(size - HEADER));
    PyObject *obj = b ? call_method(in, "_fmu_state_from_bytes", tuple(1, b)) : NULL;
    if (!obj) GIL_LEAVE(python_error(in, fname, 0));
    State *st = calloc(1, sizeof *st);
    if (!st) { py.DecRef(obj); GIL_LEAVE(Q_ERROR); }
    st->magic = STATE_OBJ_MAGIC;
    st->obj = obj;
    st->mstate = mstate;
    *slot = st;
    drain_log(in);
    GIL_LEAVE(Q_OK);
}

#endif /* QSSCORE_H */
