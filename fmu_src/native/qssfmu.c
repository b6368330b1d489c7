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
#ifndef QSS_PREFIX
#define QSS_PREFIX "qssfmu_unbuilt_"
#endif
#ifndef QSS_MIN_MINOR
#define QSS_MIN_MINOR 11
#endif
#define QSS_MAX_MINOR 20
#define ENV_PYTHON "QSSFMU_PYTHON"
#define HINT_FILE "qssfmu_python.txt"
#define STATE_MAGIC "QSSFMUS1"

/* ------------------------------------------------------------------ the Python C-API */

typedef struct _object PyObject;
typedef long Py_ssize_t;
typedef int PyGILState_STATE;
#define PY_FILE_INPUT 257

static struct {
    int (*IsInitialized)(void);
    void (*InitializeEx)(int);
    const char *(*GetVersion)(void);
    void *(*EvalSaveThread)(void);
    PyGILState_STATE (*GILEnsure)(void);
    void (*GILRelease)(PyGILState_STATE);
    int (*IsFinalizing)(void); /* optional: Py_IsFinalizing (3.13) or _Py_IsFinalizing */
    void (*IncRef)(PyObject *);
    void (*DecRef)(PyObject *);
    PyObject *(*ErrOccurred)(void);
    void (*ErrFetch)(PyObject **, PyObject **, PyObject **);
    void (*ErrNormalize)(PyObject **, PyObject **, PyObject **);
    void (*ErrClear)(void);
    PyObject *(*ImportModule)(const char *);
    PyObject *(*GetAttrString)(PyObject *, const char *);
    int (*HasAttrString)(PyObject *, const char *);
    PyObject *(*Call)(PyObject *, PyObject *, PyObject *);
    PyObject *(*CallObject)(PyObject *, PyObject *);
    int (*IsTrue)(PyObject *);
    PyObject *(*TupleNew)(Py_ssize_t);
    int (*TupleSetItem)(PyObject *, Py_ssize_t, PyObject *);
    PyObject *(*ListNew)(Py_ssize_t);
    int (*ListSetItem)(PyObject *, Py_ssize_t, PyObject *);
    Py_ssize_t (*ListSize)(PyObject *);
    Py_ssize_t (*SeqSize)(PyObject *);
    PyObject *(*SeqGetItem)(PyObject *, Py_ssize_t);
    PyObject *(*LongFromLong)(long);
    PyObject *(*LongFromUnsignedLong)(unsigned long);
    PyObject *(*LongFromVoidPtr)(void *);
    long (*LongAsLong)(PyObject *);
    PyObject *(*FloatFromDouble)(double);
    double (*FloatAsDouble)(PyObject *);
    PyObject *(*BoolFromLong)(long);
    PyObject *(*UnicodeFromString)(const char *);
    const char *(*UnicodeAsUTF8AndSize)(PyObject *, Py_ssize_t *);
    PyObject *(*BytesFromStringAndSize)(const char *, Py_ssize_t);
    char *(*BytesAsString)(PyObject *);
    Py_ssize_t (*BytesSize)(PyObject *);
    PyObject *(*DictNew)(void);
    int (*DictSetItemString)(PyObject *, const char *, PyObject *);
    PyObject *(*CompileString)(const char *, const char *, int);
    PyObject *(*ExecCodeModule)(const char *, PyObject *);
    PyObject *None; /* &_Py_NoneStruct */
} py;

static void *sym(void *handle, const char *name)
{
    void *p = handle ? dlsym(handle, name) : NULL;
    return p ? p : dlsym(RTLD_DEFAULT, name);
}

/* Resolve every function; 0 when one is missing (its name in *missing). */
static int bind_python(void *h, const char **missing)
{
#define BIND(field, name)                                  \
    do {                                                   \
        *(void **)&py.field = sym(h, name);                \
        if (!py.field) { *missing = name; return 0; }      \
    } while (0)
    BIND(IsInitialized, "Py_IsInitialized");
    BIND(InitializeEx, "Py_InitializeEx");
    BIND(GetVersion, "Py_GetVersion");
    BIND(EvalSaveThread, "PyEval_SaveThread");
    BIND(GILEnsure, "PyGILState_Ensure");
    BIND(GILRelease, "PyGILState_Release");
    BIND(IncRef, "Py_IncRef");
    BIND(DecRef, "Py_DecRef");
    BIND(ErrOccurred, "PyErr_Occurred");
    BIND(ErrFetch, "PyErr_Fetch");
    BIND(ErrNormalize, "PyErr_NormalizeException");
    BIND(ErrClear, "PyErr_Clear");
    BIND(ImportModule, "PyImport_ImportModule");
    BIND(GetAttrString, "PyObject_GetAttrString");
    BIND(HasAttrString, "PyObject_HasAttrString");
    BIND(Call, "PyObject_Call");
    BIND(CallObject, "PyObject_CallObject");
    BIND(IsTrue, "PyObject_IsTrue");
    BIND(TupleNew, "PyTuple_New");
    BIND(TupleSetItem, "PyTuple_SetItem");
    BIND(ListNew, "PyList_New");
    BIND(ListSetItem, "PyList_SetItem");
    BIND(ListSize, "PyList_Size");
    BIND(SeqSize, "PySequence_Size");
    BIND(SeqGetItem, "PySequence_GetItem");
    BIND(LongFromLong, "PyLong_FromLong");
    BIND(LongFromUnsignedLong, "PyLong_FromUnsignedLong");
    BIND(LongFromVoidPtr, "PyLong_FromVoidPtr");
    BIND(LongAsLong, "PyLong_AsLong");
    BIND(FloatFromDouble, "PyFloat_FromDouble");
    BIND(FloatAsDouble, "PyFloat_AsDouble");
    BIND(BoolFromLong, "PyBool_FromLong");
    BIND(UnicodeFromString, "PyUnicode_FromString");
    BIND(UnicodeAsUTF8AndSize, "PyUnicode_AsUTF8AndSize");
    BIND(BytesFromStringAndSize, "PyBytes_FromStringAndSize");
    BIND(BytesAsString, "PyBytes_AsString");
    BIND(BytesSize, "PyBytes_Size");
    BIND(DictNew, "PyDict_New");
    BIND(DictSetItemString, "PyDict_SetItemString");
    BIND(CompileString, "Py_CompileString");
    BIND(ExecCodeModule, "PyImport_ExecCodeModule");
    BIND(None, "_Py_NoneStruct");
#undef BIND
    *(void **)&py.IsFinalizing = sym(h, "Py_IsFinalizing");
    if (!py.IsFinalizing) *(void **)&py.IsFinalizing = sym(h, "_Py_IsFinalizing");
    return 1;
}

/* The helper module: the parts that are simpler in Python (imports, checks, messages). */
static const char HELPER_SOURCE[] =
    "import importlib, os, sys\n"
    "PREFIX = " "'" QSS_PREFIX "'\n"
    "def check(minimum):\n"
    "    if sys.version_info[:2] < (3, minimum):\n"
    "        return ('needs CPython >= 3.%d; it runs in Python %s (%s)'\n"
    "                % (minimum, sys.version.split()[0], sys.executable or sys.prefix))\n"
    "    try:\n"
    "        import numpy  # noqa\n"
    "    except Exception as exc:\n"
    "        return ('needs numpy in the Python that runs it (Python %s, %s): %s: %s; '\n"
    "                'install numpy there (pip install numpy), or point " ENV_PYTHON " to a Python that has it'\n"
    "                % (sys.version.split()[0], sys.executable or sys.prefix, type(exc).__name__, exc))\n"
    "    return ''\n"
    "def add_site(dirs):\n"
    "    import site\n"
    "    for d in dirs.split(os.pathsep):\n"
    "        if d and os.path.isdir(d) and d not in sys.path:\n"
    "            site.addsitedir(d)\n"
    "def load(resources, module, identifier):\n"
    "    sys.path.insert(0, resources)\n"
    "    try:\n"
    "        mod = importlib.import_module(module)\n"
    "    finally:\n"
    "        while resources in sys.path:\n"
    "            sys.path.remove(resources)\n"
    "        importlib.invalidate_caches()\n"
    "    cls = getattr(mod, identifier, None)\n"
    "    if isinstance(cls, type):\n"
    "        return cls\n"
    "    found = [c for c in vars(mod).values() if isinstance(c, type)\n"
    "             and any(b.__name__ == 'Fmi2Slave' for b in c.__mro__[1:]) and not getattr(c, '__abstractmethods__', None)]\n"
    "    if not found:\n"
    "        raise ImportError('%s defines no class %s (nor a subclass of Fmi2Slave)' % (module, identifier))\n"
    "    return max(found, key=lambda c: len(c.__mro__))\n"
    "def new(cls, name, resources, visible, logger):\n"
    "    inst = cls(instance_name=name, resources=resources, visible=bool(visible), logger=logger)\n"
    "    get = getattr(inst, '_get_log_queue', None)\n"
    "    queue = get() if get is not None else getattr(inst, 'log_queue', None)\n"
    "    if not isinstance(queue, list):\n"
    "        queue = []\n"
    "    return inst, queue\n"
    "def drain(queue):\n"
    "    out = []\n"
    "    for m in list(queue):\n"
    "        status = int(getattr(m, 'status', 0))\n"
    "        category = getattr(m, 'category', None)\n"
    "        if not category:\n"
    "            category = 'logAll'\n"
    "        out.append((status, str(category), str(getattr(m, 'msg', m))))\n"
    "    del queue[:]\n"
    "    return out\n"
    "def describe(exc):\n"
    "    if isinstance(exc, BaseException):\n"
    "        text = str(exc)\n"
    "        return '%s: %s' % (type(exc).__name__, text) if text else type(exc).__name__\n"
    "    return repr(exc)\n"
    "def release():\n"
    "    for name in [m for m in sys.modules if m.startswith(PREFIX)]:\n"
    "        del sys.modules[name]\n"
    "    importlib.invalidate_caches()\n";

/* ------------------------------------------------------------------ process-wide state */

static pthread_mutex_t g_lock = PTHREAD_MUTEX_INITIALIZER;
static int g_python_ready;     /* the C-API is bound and an interpreter runs */
static int g_started_python;   /* this layer initialised the interpreter (it is never finalized) */
static int g_checked;          /* version and numpy checked in this process */
static char g_check_error[1024];
static PyObject *g_helper;     /* the helper module (a new reference) */
static int g_instances;        /* live instances of this library */
static char g_sitedirs[4096];  /* site-packages to add to an interpreter this layer starts */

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

static int python_usable(void)
{
    if (!g_python_ready || !py.IsInitialized()) return 0;
    if (py.IsFinalizing && py.IsFinalizing()) return 0;
    return 1;
}

/* Call helper.<name>(*args) with a new reference to args (stolen); NULL on error. */
static PyObject *helper_call(const char *name, PyObject *args)
{
    PyObject *f = py.GetAttrString(g_helper, name);
    if (!f) { py.DecRef(args); return NULL; }
    PyObject *r = py.CallObject(f, args);
    py.DecRef(f);
    py.DecRef(args);
    return r;
}

static PyObject *tuple(int n, ...)
{
    va_list ap;
    va_start(ap, n);
    PyObject *t = py.TupleNew(n);
    for (int i = 0; i < n; i++) {
        PyObject *o = va_arg(ap, PyObject *);
        if (t) py.TupleSetItem(t, i, o); else if (o) py.DecRef(o);
    }
    va_end(ap);
    return t;
}

/* The pending Python exception as text (cleared); with the GIL held. */
static void exception_text(char *out, size_t n)
{
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    py.ErrFetch(&type, &value, &tb);
    py.ErrNormalize(&type, &value, &tb);
    snprintf(out, n, "unknown Python error");
    PyObject *exc = value ? value : type;
    if (exc && g_helper) {
        py.IncRef(exc);
        PyObject *s = helper_call("describe", tuple(1, exc));
        if (s) {
            const char *c = py.UnicodeAsUTF8AndSize(s, NULL);
            if (c) snprintf(out, n, "%s", c);
            py.DecRef(s);
        }
        py.ErrClear();
    }
    if (type) py.DecRef(type);
    if (value) py.DecRef(value);
    if (tb) py.DecRef(tb);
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

/* ------------------------------------------------------------------ finding and starting Python */

static int version_minor(const char *v)
{
    int major = 0, minor = 0;
    if (sscanf(v, "%d.%d", &major, &minor) != 2 || major != 3) return -1;
    return minor;
}

static int is_file(const char *p)
{
    struct stat st;
    return p && *p && stat(p, &st) == 0 && S_ISREG(st.st_mode);
}

/* The Python home for a libpython: the first ancestor A of its folder with A/lib/python3.M/os.py. */
static int home_of(const char *lib, int minor, char *home, size_t n)
{
    char path[4096], probe[4200];
    if (!realpath(lib, path)) snprintf(path, sizeof path, "%s", lib);
    for (;;) {
        char *slash = strrchr(path, '/');
        if (!slash || slash == path) return 0;
        *slash = 0;
        snprintf(probe, sizeof probe, "%s/lib/python3.%d/os.py", path, minor);
        if (is_file(probe)) { snprintf(home, n, "%s", path); return 1; }
    }
}

static void append(char *why, size_t n, const char *fmt, ...)
{
    size_t k = strlen(why);
    if (k + 3 >= n) return;
    if (k) { strcat(why, "; "); k += 2; }
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why + k, n - k, fmt, ap);
    va_end(ap);
}

/* Load the libpython `lib`; with `home` (NULL: derived from the library's place). 1 on success. */
static int try_library(const char *lib, const char *home_in, const char *sitedirs, const char *source,
                       char *why, size_t n)
{
    void *h = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
    if (!h) { append(why, n, "%s %s: cannot load (%s)", source, lib, dlerror()); return 0; }
    const char *(*getversion)(void) = (const char *(*)(void))dlsym(h, "Py_GetVersion");
    if (!getversion) { append(why, n, "%s %s: not a libpython", source, lib); dlclose(h); return 0; }
    const char *version = getversion();
    int minor = version_minor(version);
    if (minor < QSS_MIN_MINOR) {
        append(why, n, "%s %s is Python %.10s, older than 3.%d", source, lib, version, QSS_MIN_MINOR);
        dlclose(h);
        return 0;
    }
    char home[4096] = "";
    if (home_in && *home_in) snprintf(home, sizeof home, "%s", home_in);
    else {
        Dl_info info;
        const char *file = lib;
        if (dladdr((void *)getversion, &info) && info.dli_fname) file = info.dli_fname;
        if (!home_of(file, minor, home, sizeof home)) {
            append(why, n, "%s %s: its standard library (lib/python3.%d/os.py) was not found", source, lib, minor);
            dlclose(h);
            return 0;
        }
    }
    char probe[4200];
    snprintf(probe, sizeof probe, "%s/lib/python3.%d/encodings/__init__.py", home, minor);
    if (!is_file(probe)) {
        append(why, n, "%s %s: no standard library under %s", source, lib, home);
        dlclose(h);
        return 0;
    }
    const char *missing = NULL;
    if (!bind_python(h, &missing)) {
        append(why, n, "%s %s: lacks %s", source, lib, missing);
        dlclose(h);
        return 0;
    }
    if (!py.IsInitialized()) {
        const char *old = getenv("PYTHONHOME");
        char *saved = old ? strdup(old) : NULL;
        setenv("PYTHONHOME", home, 1);
        py.InitializeEx(0);
        if (saved) { setenv("PYTHONHOME", saved, 1); free(saved); } else unsetenv("PYTHONHOME");
        py.EvalSaveThread(); /* release the GIL: every call takes it with PyGILState_Ensure */
        g_started_python = 1;
        snprintf(g_sitedirs, sizeof g_sitedirs, "%s", sitedirs ? sitedirs : "");
    }
    return 1; /* the handle stays open for the life of the process */
}

/* Ask a python executable for its libpython, home and site-packages; 1 when it answered. */
static int ask_python(const char *exe, char *lib, char *home, char *sites, char *version, size_t n)
{
    static const char code[] =
        "import os,site,sys,sysconfig\n"
        "v=sysconfig.get_config_var\n"
        "lib=\"\"\n"
        "for name in (v(\"LDLIBRARY\"),v(\"INSTSONAME\")):\n"
        "  for d in (v(\"LIBDIR\"),os.path.join(sys.base_prefix,\"lib\"),v(\"LIBPL\")):\n"
        "    if not lib and name and d and \".so\" in name and os.path.isfile(os.path.join(d,name)):\n"
        "      lib=os.path.join(d,name)\n"
        "print(lib)\n"
        "print(sys.base_prefix)\n"
        "print(os.pathsep.join(site.getsitepackages()))\n"
        "print(\"%d.%d.%d\"%sys.version_info[:3])\n";
    if (strchr(exe, '\'')) return 0;
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "'%s' -I -c '%s' 2>/dev/null", exe, code);
    FILE *p = popen(cmd, "r");
    if (!p) return 0;
    char *lines[4] = {lib, home, sites, version};
    int got = 0;
    for (int i = 0; i < 4; i++) {
        if (!fgets(lines[i], (int)n, p)) break;
        lines[i][strcspn(lines[i], "\r\n")] = 0;
        got++;
    }
    int rc = pclose(p);
    return got == 4 && rc == 0;
}

static int try_executable(const char *exe, const char *source, char *why, size_t n)
{
    char lib[4096], home[4096], sites[4096], version[64];
    if (!ask_python(exe, lib, home, sites, version, sizeof lib)) {
        append(why, n, "%s %s: not found or did not run", source, exe);
        return 0;
    }
    if (version_minor(version) < QSS_MIN_MINOR) {
        append(why, n, "%s %s is Python %s, older than 3.%d", source, exe, version, QSS_MIN_MINOR);
        return 0;
    }
    if (!*lib) {
        append(why, n, "%s %s (Python %s) has no shared libpython (built without --enable-shared)",
               source, exe, version);
        return 0;
    }
    return try_library(lib, home, sites, source, why, n);
}

/* Find and start a Python, unless the process already has one. 1 on success, else *why says what was tried.
 * Order: the process's own Python; $QSSFMU_PYTHON (a python executable or a libpython file);
 * python3 on PATH; the standard sonames libpython3.M.so.1.0 (newest first); the build-time hint
 * in resources/qssfmu_python.txt. */
static int find_python(const char *resources, char *why, size_t n)
{
    const char *missing = NULL;
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") && bind_python(NULL, &missing)) {
        if (py.IsInitialized()) return 1;
        /* linked into the process but not started: start it from where it lives */
        Dl_info info;
        if (dladdr((void *)py.GetVersion, &info) && info.dli_fname
            && try_library(info.dli_fname, NULL, NULL, "the process's libpython", why, n))
            return 1;
    }
    const char *env = getenv(ENV_PYTHON);
    if (env && *env) {
        const char *base = strrchr(env, '/');
        base = base ? base + 1 : env;
        if (strncmp(base, "libpython", 9) == 0 ? try_library(env, NULL, NULL, ENV_PYTHON "=", why, n)
                                               : try_executable(env, ENV_PYTHON "=", why, n))
            return 1;
        append(why, n, "(" ENV_PYTHON " is set: nothing else was tried)");
        return 0;
    }
    if (try_executable("python3", "python3 on PATH", why, n)) return 1;
    for (int minor = QSS_MAX_MINOR; minor >= QSS_MIN_MINOR; minor--) {
        char name[64];
        snprintf(name, sizeof name, "libpython3.%d.so.1.0", minor);
        void *probe = dlopen(name, RTLD_LAZY | RTLD_NOLOAD);
        if (!probe) probe = dlopen(name, RTLD_LAZY | RTLD_LOCAL);
        if (!probe) continue;
        dlclose(probe);
        if (try_library(name, NULL, NULL, "soname", why, n)) return 1;
    }
    append(why, n, "no libpython3.%d..3.%d.so.1.0 on the library path", QSS_MIN_MINOR, QSS_MAX_MINOR);
    char hint[4200];
    snprintf(hint, sizeof hint, "%s/%s", resources, HINT_FILE);
    FILE *f = fopen(hint, "r");
    if (f) {
        char lib[4096] = "", home[4096] = "", sites[4096] = "";
        if (fgets(lib, sizeof lib, f)) lib[strcspn(lib, "\r\n")] = 0;
        if (fgets(home, sizeof home, f)) home[strcspn(home, "\r\n")] = 0;
        if (fgets(sites, sizeof sites, f)) sites[strcspn(sites, "\r\n")] = 0;
        fclose(f);
        if (*lib && is_file(lib)) {
            if (try_library(lib, home, sites, "build-time hint", why, n)) return 1;
        } else
            append(why, n, "build-time hint %s: not found", *lib ? lib : "(empty)");
    }
    return 0;
}

/* With g_lock held: Python bound and running, helper imported, requirements checked. */
static int ensure_python(const char *resources, char *why, size_t n)
{
    if (!g_python_ready) {
        if (!find_python(resources, why, n)) return 0;
        g_python_ready = 1;
    }
    if (!python_usable()) { snprintf(why, n, "the process's Python is shutting down"); return 0; }
    if (g_checked) {
        if (*g_check_error) { snprintf(why, n, "%s", g_check_error); return 0; }
        if (g_helper) return 1;
    }
    const char *version = py.GetVersion();
    if (version_minor(version) < QSS_MIN_MINOR) {
        snprintf(g_check_error, sizeof g_check_error, "needs CPython >= 3.%d; it runs in Python %.12s",
                 QSS_MIN_MINOR, version);
        g_checked = 1;
        snprintf(why, n, "%s", g_check_error);
        return 0;
    }
    PyGILState_STATE gil = py.GILEnsure();
    int ok = 1;
    if (!g_helper) {
        PyObject *code = py.CompileString(HELPER_SOURCE, "<" QSS_PREFIX "shim>", PY_FILE_INPUT);
        g_helper = code ? py.ExecCodeModule(QSS_PREFIX "shim", code) : NULL;
        if (code) py.DecRef(code);
        if (!g_helper) {
            exception_text(why, n);
            ok = 0;
        }
    }
    if (ok && g_started_python && *g_sitedirs) {
        PyObject *r = helper_call("add_site", tuple(1, py.UnicodeFromString(g_sitedirs)));
        if (r) py.DecRef(r); else py.ErrClear();
        *g_sitedirs = 0;
    }
    if (ok && !g_checked) {
        PyObject *r = helper_call("check", tuple(1, py.LongFromLong(QSS_MIN_MINOR)));
        if (!r) { exception_text(g_check_error, sizeof g_check_error); }
        else {
            const char *c = py.UnicodeAsUTF8AndSize(r, NULL);
            snprintf(g_check_error, sizeof g_check_error, "%s", c ? c : "");
            py.DecRef(r);
        }
        g_checked = 1;
        if (*g_check_error) { snprintf(why, n, "%s", g_check_error); ok = 0; }
    }
    py.GILRelease(gil);
    return ok;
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

/* file:///a%20b/c, file:/a/c, file://localhost/a/c, or a plain path -> /a b/c */
static char *uri_to_path(const char *uri)
{
    const char *p = uri;
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            if (strncmp(p, "localhost/", 10) == 0) p += 9;
            else if (*p != '/') { const char *s = strchr(p, '/'); p = s ? s : p; }
        }
    }
    char *out = malloc(strlen(p) + 1), *o = out;
    if (!out) return NULL;
    for (; *p; p++) {
        unsigned int hi, lo;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%1x%1x", &hi, &lo) == 2) {
            *o++ = (char)(hi * 16 + lo);
            p += 2;
        } else
            *o++ = *p;
    }
    *o = 0;
    size_t k = strlen(out);
    while (k > 1 && out[k - 1] == '/') out[--k] = 0;
    return out;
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

static PyObject *none(void)
{
    py.IncRef(py.None);
    return py.None;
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
