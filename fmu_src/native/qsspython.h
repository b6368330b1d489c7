/* qsspython.h: finding, loading and starting a CPython for qsslap's native FMU layers.
 *
 * Shared by the FMI 2.0 layer (qssfmu.c) and the FMI 3.0 layer (qssfmu3.c): each includes this
 * file once, so each FMU binary has its own copy of the code below, with its own build constants
 * (QSS_PREFIX, QSS_MIN_MINOR) and its own process-wide state (nothing is shared between two FMU
 * libraries loaded into one process, as before).  All definitions are static.
 *
 *   - the Python C-API through function pointers (struct py, bind_python): no Python header, only
 *     functions (no macros, no struct fields), so one binary works with every CPython >= 3.11;
 *   - the helper module (HELPER_SOURCE): imports, checks, log draining, exception text;
 *   - find_python / ensure_python: the process's own Python, $QSSFMU_PYTHON, python3 on PATH, the
 *     sonames libpython3.M.so.1.0 (docs/fmu.md, "The native layer"); a candidate is asked (its
 *     python executable, in a subprocess) for its libpython, home, site-packages and numpy before
 *     anything is loaded, so one without numpy >= QSS_NUMPY_MIN is passed over; the chosen libpython
 *     is loaded RTLD_GLOBAL and the interpreter started with its own home and site-packages only
 *     (no PYTHONPATH, no user site); it is never finalized;
 *   - small helpers: python_usable, helper_call, tuple, exception_text, uri_to_path, none.
 *
 * Before including it define QSS_PREFIX and QSS_MIN_MINOR (or take the defaults) and, for the
 * helper's fallback class search, QSS_SLAVE_BASE (the slave's base class name, "Fmi2Slave").
 */
#ifndef QSSPYTHON_H
#define QSSPYTHON_H

#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <wchar.h>

#ifndef QSS_PREFIX
#define QSS_PREFIX "qssfmu_unbuilt_"
#endif
#ifndef QSS_MIN_MINOR
#define QSS_MIN_MINOR 11
#endif
#ifndef QSS_SLAVE_BASE
#define QSS_SLAVE_BASE "Fmi2Slave"
#endif
#ifndef QSS_NUMPY_MIN
#define QSS_NUMPY_MIN "1.24" /* the FMU's declared numpy minimum (resources/requirements.txt) */
#endif
#define QSS_MAX_MINOR 20
#define ENV_PYTHON "QSSFMU_PYTHON"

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
    "def _vt(v):\n"
    "    out = []\n"
    "    for part in str(v).split('.')[:2]:\n"
    "        digits = ''.join(c for c in part if c.isdigit()) if part[:1].isdigit() else ''\n"
    "        out.append(int(digits) if digits else -1)\n"
    "    return tuple(out)\n"
    "def check(minimum, numpy_min, source):\n"
    "    where = '%s, %s' % (sys.version.split()[0], sys.executable or sys.prefix)\n"
    "    if sys.version_info[:2] < (3, minimum):\n"
    "        return ('needs CPython >= 3.%d; it runs in Python %s (%s)'\n"
    "                % (minimum, sys.version.split()[0], sys.executable or sys.prefix)), ''\n"
    "    try:\n"
    "        import numpy  # noqa\n"
    "    except Exception as exc:\n"
    "        return ('needs numpy in the Python that runs it (Python %s): %s: %s; '\n"
    "                'install numpy there (pip install numpy), or point " ENV_PYTHON " to a Python that has it'\n"
    "                % (where, type(exc).__name__, exc)), ''\n"
    "    have = getattr(numpy, '__version__', '?')\n"
    "    home = os.path.dirname(getattr(numpy, '__file__', '') or '')\n"
    "    if _vt(have) < _vt(numpy_min):\n"
    "        return ('needs numpy >= %s in the Python that runs it (Python %s): it has numpy %s (%s); '\n"
    "                'upgrade it there (pip install \"numpy>=%s\"), or point " ENV_PYTHON " to a Python that has it'\n"
    "                % (numpy_min, where, have, home, numpy_min)), ''\n"
    "    return '', ('runs in Python %s (%s) with numpy %s (%s; needs >= %s)'\n"
    "                % (where, source or 'the host process', have, home, numpy_min))\n"
    "def add_site(dirs):\n"
    "    import site\n"
    "    for d in dirs.split(os.pathsep):\n"
    "        if d and os.path.isdir(d) and d not in sys.path:\n"
    "            site.addsitedir(d)\n"
    "def load(resources, module, identifier):\n"
    "    sys.path.insert(0, resources)\n"
    "    bytecode = sys.dont_write_bytecode\n"
    "    sys.dont_write_bytecode = True\n"
    "    try:\n"
    "        mod = importlib.import_module(module)\n"
    "        for name in sorted(os.listdir(resources)):\n"
    "            pkg = os.path.join(resources, name)\n"
    "            if name.startswith(PREFIX) and name.endswith('_vehicle') and os.path.isdir(pkg):\n"
    "                for f in sorted(os.listdir(pkg)):\n"
    "                    if f.endswith('.py') and f != '__init__.py' and f != '__main__.py':\n"
    "                        importlib.import_module(name + '.' + f[:-3])\n"
    "    finally:\n"
    "        sys.dont_write_bytecode = bytecode\n"
    "        while resources in sys.path:\n"
    "            sys.path.remove(resources)\n"
    "        importlib.invalidate_caches()\n"
    "    cls = getattr(mod, identifier, None)\n"
    "    if isinstance(cls, type):\n"
    "        return cls\n"
    "    found = [c for c in vars(mod).values() if isinstance(c, type)\n"
    "             and any(b.__name__ == '" QSS_SLAVE_BASE "' for b in c.__mro__[1:]) and not getattr(c, '__abstractmethods__', None)]\n"
    "    if not found:\n"
    "        raise ImportError('%s defines no class %s (nor a subclass of " QSS_SLAVE_BASE ")' % (module, identifier))\n"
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
static char g_info[2048];      /* the Python and numpy in use (logged with logging on at instantiation) */
static char g_source[4400];    /* which candidate was chosen */
static PyObject *g_helper;     /* the helper module (a new reference) */
static int g_instances;        /* live instances of this library */
static char g_sitedirs[4096];  /* site-packages to add to an interpreter this layer starts */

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
static int try_library(const char *lib, const char *home_in, const char *sitedirs, const char *program,
                       const char *source, char *why, size_t n)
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
        /* the chosen Python's own home and site-packages only: PYTHONHOME set (which also turns off the
         * detection of a virtual environment around a python3 on PATH), no PYTHONPATH, no user site,
         * all for this call only */
        static const char *const vars[] = {"PYTHONHOME", "PYTHONPATH", "PYTHONNOUSERSITE", "PYTHONSTARTUP"};
        char *saved[4];
        for (int i = 0; i < 4; i++) {
            const char *old = getenv(vars[i]);
            saved[i] = old ? strdup(old) : NULL;
        }
        setenv("PYTHONHOME", home, 1);
        unsetenv("PYTHONPATH");
        setenv("PYTHONNOUSERSITE", "1", 1);
        unsetenv("PYTHONSTARTUP");
        /* the program is the chosen python executable: else CPython takes the first python3 on PATH as
         * sys.executable, and site.py then adds the virtual environment around it (its pyvenv.cfg), so
         * a chosen /usr/bin/python3 would import a venv's numpy (Py_SetProgramName: deprecated since
         * 3.11 but exported; bound optionally) */
        if (program) {
            wchar_t *(*decode)(const char *, size_t *) = (wchar_t *(*)(const char *, size_t *))sym(h, "Py_DecodeLocale");
            void (*set_program)(const wchar_t *) = (void (*)(const wchar_t *))sym(h, "Py_SetProgramName");
            static wchar_t *program_w; /* kept for the life of the interpreter, as CPython requires */
            if (decode && set_program && (program_w = decode(program, NULL)) != NULL) set_program(program_w);
        }
        py.InitializeEx(0);
        for (int i = 0; i < 4; i++) {
            if (saved[i]) { setenv(vars[i], saved[i], 1); free(saved[i]); } else unsetenv(vars[i]);
        }
        py.EvalSaveThread(); /* release the GIL: every call takes it with PyGILState_Ensure */
        g_started_python = 1;
        snprintf(g_sitedirs, sizeof g_sitedirs, "%s", sitedirs ? sitedirs : "");
    }
    return 1; /* the handle stays open for the life of the process */
}

/* Ask a python executable for its libpython, home and site-packages; 1 when it answered. */
static int ask_python(const char *exe, char *lib, char *home, char *sites, char *version, char *numpy, size_t n)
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
        "print(\"%d.%d.%d\"%sys.version_info[:3])\n"
        "try:\n"
        "  import numpy\n"
        "  print(numpy.__version__)\n"
        "except Exception:\n"
        "  print(\"\")\n";
    if (strchr(exe, '\'')) return 0;
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "'%s' -I -c '%s' 2>/dev/null", exe, code);
    FILE *p = popen(cmd, "r");
    if (!p) return 0;
    char *lines[5] = {lib, home, sites, version, numpy};
    int got = 0;
    for (int i = 0; i < 5; i++) {
        if (!fgets(lines[i], (int)n, p)) break;
        lines[i][strcspn(lines[i], "\r\n")] = 0;
        got++;
    }
    int rc = pclose(p);
    return got == 5 && rc == 0;
}

/* "1.24.2" >= QSS_NUMPY_MIN ("1.24")? */
static int numpy_new_enough(const char *v)
{
    int a = 0, b = 0, ma = 0, mb = 0;
    if (sscanf(v, "%d.%d", &a, &b) != 2) return 0;
    sscanf(QSS_NUMPY_MIN, "%d.%d", &ma, &mb);
    return a > ma || (a == ma && b >= mb);
}

static int try_executable(const char *exe, const char *source, char *why, size_t n)
{
    char lib[4096], home[4096], sites[4096], version[64], numpy[256] = "";
    if (!ask_python(exe, lib, home, sites, version, numpy, sizeof lib)) {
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
    if (!*numpy) {
        append(why, n, "%s %s (Python %s) has no numpy", source, exe, version);
        return 0;
    }
    if (!numpy_new_enough(numpy)) {
        append(why, n, "%s %s (Python %s) has numpy %s, older than " QSS_NUMPY_MIN, source, exe, version, numpy);
        return 0;
    }
    if (!try_library(lib, home, sites, exe, source, why, n)) return 0;
    snprintf(g_source, sizeof g_source, "%s %s", source, exe);
    return 1;
}

/* A libpython (a soname or a file) as a candidate: asked through its own python executable
 * (<home>/bin/python3.M) where there is one, so that a Python without numpy >= QSS_NUMPY_MIN is passed
 * over before anything is loaded; without one it is loaded and checked afterwards (ensure_python). */
static int try_library_candidate(const char *lib, const char *source, char *why, size_t n)
{
    void *probe = dlopen(lib, RTLD_LAZY | RTLD_NOLOAD);
    if (!probe) probe = dlopen(lib, RTLD_LAZY | RTLD_LOCAL);
    char file[4096] = "";
    int minor = -1;
    if (probe) {
        const char *(*getversion)(void) = (const char *(*)(void))dlsym(probe, "Py_GetVersion");
        Dl_info info;
        if (getversion) {
            minor = version_minor(getversion());
            if (dladdr((void *)getversion, &info) && info.dli_fname) snprintf(file, sizeof file, "%s", info.dli_fname);
        }
        dlclose(probe);
    }
    char home[4096], exe[4200];
    if (*file && minor >= QSS_MIN_MINOR && home_of(file, minor, home, sizeof home)) {
        snprintf(exe, sizeof exe, "%s/bin/python3.%d", home, minor);
        if (is_file(exe)) return try_executable(exe, source, why, n);
    }
    if (!try_library(lib, NULL, NULL, NULL, source, why, n)) return 0;
    snprintf(g_source, sizeof g_source, "%s %s", source, lib);
    return 1;
}

/* Find and start a Python, unless the process already has one. 1 on success, else *why says what was tried.
 * Order: the process's own Python; $QSSFMU_PYTHON (a python executable or a libpython file: nothing else
 * when it is set); each python3 on PATH, in PATH order; the standard sonames libpython3.M.so.1.0 (newest first).  A candidate
 * older than 3.QSS_MIN_MINOR, without a shared libpython, without numpy or with a numpy older than
 * QSS_NUMPY_MIN is passed over with its reason.  Nothing of the build machine is used. */
static int find_python(const char *resources, char *why, size_t n)
{
    (void)resources;
    const char *missing = NULL;
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") && bind_python(NULL, &missing)) {
        snprintf(g_source, sizeof g_source, "the host process's Python");
        if (py.IsInitialized()) return 1;
        /* linked into the process but not started: start it from where it lives */
        Dl_info info;
        if (dladdr((void *)py.GetVersion, &info) && info.dli_fname
            && try_library(info.dli_fname, NULL, NULL, NULL, "the process's libpython", why, n))
            return 1;
    }
    const char *env = getenv(ENV_PYTHON);
    if (env && *env) {
        const char *base = strrchr(env, '/');
        base = base ? base + 1 : env;
        if (strncmp(base, "libpython", 9) == 0 ? try_library_candidate(env, ENV_PYTHON "=", why, n)
                                               : try_executable(env, ENV_PYTHON "=", why, n))
            return 1;
        append(why, n, "(" ENV_PYTHON " is set: nothing else was tried)");
        return 0;
    }
    /* every python3 on PATH in turn (a first one without numpy does not end the search) */
    const char *path = getenv("PATH");
    int tried = 0;
    for (const char *p = path ? path : ""; *p && tried < 32;) {
        size_t k = strcspn(p, ":");
        char exe[4200];
        if (k > 0 && k < 4000) {
            snprintf(exe, sizeof exe, "%.*s/python3", (int)k, p);
            if (is_file(exe) && access(exe, X_OK) == 0) {
                tried++;
                if (try_executable(exe, "python3 on PATH", why, n)) return 1;
            }
        }
        p += k;
        if (*p == ':') p++;
    }
    if (!tried) append(why, n, "no python3 on PATH");
    int any = 0;
    for (int minor = QSS_MAX_MINOR; minor >= QSS_MIN_MINOR; minor--) {
        char name[64];
        snprintf(name, sizeof name, "libpython3.%d.so.1.0", minor);
        void *probe = dlopen(name, RTLD_LAZY | RTLD_NOLOAD);
        if (!probe) probe = dlopen(name, RTLD_LAZY | RTLD_LOCAL);
        if (!probe) continue;
        dlclose(probe);
        any = 1;
        if (try_library_candidate(name, "soname", why, n)) return 1;
    }
    if (!any) append(why, n, "no libpython3.%d..3.%d.so.1.0 on the library path", QSS_MIN_MINOR, QSS_MAX_MINOR);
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
        PyObject *r = helper_call("check", tuple(3, py.LongFromLong(QSS_MIN_MINOR), py.UnicodeFromString(QSS_NUMPY_MIN),
                                                 py.UnicodeFromString(g_source)));
        if (!r) { exception_text(g_check_error, sizeof g_check_error); }
        else {
            PyObject *e = py.SeqGetItem(r, 0), *i = py.SeqGetItem(r, 1);
            const char *c = e ? py.UnicodeAsUTF8AndSize(e, NULL) : NULL;
            const char *t = i ? py.UnicodeAsUTF8AndSize(i, NULL) : NULL;
            snprintf(g_check_error, sizeof g_check_error, "%s", c ? c : "check failed");
            snprintf(g_info, sizeof g_info, "%s", t ? t : "");
            if (e) py.DecRef(e);
            if (i) py.DecRef(i);
            py.ErrClear();
            py.DecRef(r);
        }
        g_checked = 1;
        if (*g_check_error) { snprintf(why, n, "%s", g_check_error); ok = 0; }
    }
    py.GILRelease(gil);
    return ok;
}

/* With the GIL held, when the last instance is gone: every module of this build (QSS_PREFIX*) leaves
 * sys.modules and the helper is dropped (made again by the next instance). */
static void release_modules(void)
{
    if (!g_helper) return;
    PyObject *r = helper_call("release", py.TupleNew(0));
    if (r) py.DecRef(r); else py.ErrClear();
    py.DecRef(g_helper);
    g_helper = NULL;
    g_checked = 0;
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

__attribute__((unused)) static PyObject *none(void)
{
    py.IncRef(py.None);
    return py.None;
}

#endif /* QSSPYTHON_H */
