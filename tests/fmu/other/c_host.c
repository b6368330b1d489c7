/* A minimal FMI 2.0 co-simulation host in C: how a non-Python tool loads the QSSVehicle FMU.
 *
 *   gcc -o c_host c_host.c -ldl
 *   c_host UNZIPPED_FMU_DIR MODEL_IDENTIFIER GUID STOP_TIME STEP [NAME=VALUE ...] VR_1 [VR_2 ...]
 *
 * Instantiates the FMU found unzipped in UNZIPPED_FMU_DIR, sets the Real parameters NAME=VALUE
 * (looked up in its modelDescription.xml), steps it from 0 to STOP_TIME and prints
 * "time,value_1,value_2,..." (the Reals VR_1 ...) after every step.  Nothing else is needed:
 * QSSVehicle's native layer finds and loads a libpython itself (no LD_PRELOAD, no PYTHONPATH;
 * docs/fmu.md, "Using the FMU in other tools").  Exit status: 0 done, 2 usage, 3 cannot load,
 * 4 fmi2Instantiate failed, 5 initialisation failed, 6 a step failed.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef int fmi2Status;
typedef void (*fmi2CallbackLogger)(void *, const char *, fmi2Status, const char *, const char *, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(const char *, int, const char *, const char *, const fmi2CallbackFunctions *,
                                     fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*ComponentOnly)(fmi2Component);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef void (*FreeInstance)(fmi2Component);

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *message, ...) {
    va_list args;
    (void)env;
    va_start(args, message);
    fprintf(stderr, "[%s %d %s] ", name, status, category);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static void *symbol(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "c_host: %s not found: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

/* The value reference of the variable NAME in DIR/modelDescription.xml, or -1. */
static long value_reference(const char *dir, const char *name) {
    char path[4096], key[512];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *xml = malloc(size + 1);
    long vr = -1;
    if (xml && fread(xml, 1, size, f) == (size_t)size) {
        xml[size] = 0;
        snprintf(key, sizeof key, " name=\"%s\"", name);
        char *at = strstr(xml, key);
        if (at) {
            char *end = strchr(at, '>'), *ref = strstr(at, "valueReference=\"");
            if (ref && (!end || ref < end)) vr = strtol(ref + 16, NULL, 10);
        }
    }
    free(xml);
    fclose(f);
    return vr;
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: c_host DIR MODEL_IDENTIFIER GUID STOP_TIME STEP [NAME=VALUE ...] VR_1 [VR_2 ...]\n");
        return 2;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    double stop = atof(argv[4]), step = atof(argv[5]);
    int first = 6, n_par = 0;
    while (first < argc && strchr(argv[first], '=')) first++;
    n_par = first - 6;
    int n = argc - first;
    fmi2ValueReference *vr = malloc((n + 1) * sizeof *vr), *par_vr = malloc((n_par + 1) * sizeof *par_vr);
    fmi2Real *value = malloc((n + 1) * sizeof *value), *par_value = malloc((n_par + 1) * sizeof *par_value);
    for (int i = 0; i < n; i++) vr[i] = (fmi2ValueReference)atoi(argv[first + i]);
    for (int i = 0; i < n_par; i++) {
        char name[512];
        const char *eq = strchr(argv[6 + i], '=');
        snprintf(name, sizeof name, "%.*s", (int)(eq - argv[6 + i]), argv[6 + i]);
        long r = value_reference(dir, name);
        if (r < 0) {
            fprintf(stderr, "c_host: no variable %s in %s/modelDescription.xml\n", name, dir);
            return 2;
        }
        par_vr[i] = (fmi2ValueReference)r;
        par_value[i] = atof(eq + 1);
    }

    char path[4096], resources[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    snprintf(resources, sizeof resources, "file://%s/resources", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "c_host: cannot load %s: %s\n", path, dlerror());
        return 3;
    }
    Instantiate instantiate = (Instantiate)symbol(lib, "fmi2Instantiate");
    SetupExperiment setup = (SetupExperiment)symbol(lib, "fmi2SetupExperiment");
    ComponentOnly enter = (ComponentOnly)symbol(lib, "fmi2EnterInitializationMode");
    ComponentOnly leave = (ComponentOnly)symbol(lib, "fmi2ExitInitializationMode");
    ComponentOnly terminate = (ComponentOnly)symbol(lib, "fmi2Terminate");
    DoStep do_step = (DoStep)symbol(lib, "fmi2DoStep");
    GetReal get_real = (GetReal)symbol(lib, "fmi2GetReal");
    FreeInstance free_instance = (FreeInstance)symbol(lib, "fmi2FreeInstance");
    SetReal set_real = (SetReal)symbol(lib, "fmi2SetReal");

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("c_host", 1 /* fmi2CoSimulation */, guid, resources, &callbacks, 0, 1);
    if (!c) {
        fprintf(stderr, "c_host: fmi2Instantiate failed\n");
        return 4;
    }
    if (setup(c, 0, 0.0, 0.0, 1, stop) > 1 || enter(c) > 1 || (n_par && set_real(c, par_vr, n_par, par_value) > 1)
        || leave(c) > 1) {
        fprintf(stderr, "c_host: initialisation failed\n");
        free_instance(c); /* allowed after fmi2Error */
        return 5;
    }
    int steps = (int)(stop / step + 0.5);
    for (int k = 0; k < steps; k++) {
        if (do_step(c, k * step, step, 1) > 1 || get_real(c, vr, n, value) > 1) {
            fprintf(stderr, "c_host: step %d failed\n", k);
            free_instance(c);
            return 6;
        }
        printf("%.6f", (k + 1) * step);
        for (int i = 0; i < n; i++) printf(",%.17g", value[i]);
        printf("\n");
    }
    terminate(c);
    free_instance(c);
    free(vr);
    free(value);
    free(par_vr);
    free(par_value);
    return 0; /* an ordinary exit: the native layer leaves nothing for exit-time destructors */
}
