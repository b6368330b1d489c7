/* A minimal FMI 2.0 co-simulation host in C: how a non-Python tool loads the QSSVehicle FMU.
 *
 *   gcc -o c_host c_host.c -ldl
 *   c_host UNZIPPED_FMU_DIR MODEL_IDENTIFIER GUID STOP_TIME STEP VR_1 [VR_2 ...]
 *
 * Instantiates the FMU found unzipped in UNZIPPED_FMU_DIR with its default parameters and inputs,
 * steps it from 0 to STOP_TIME and prints "time,value_1,value_2,..." (the Reals VR_1 ...) after
 * every step.  A pythonfmu FMU on Linux needs the host to provide libpython's symbols: start it
 * with LD_PRELOAD=.../libpython3.X.so (and PYTHONHOME where the embedded interpreter cannot find
 * its standard library on its own); docs/fmu.md, "Using the FMU in other tools".
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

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

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: c_host DIR MODEL_IDENTIFIER GUID STOP_TIME STEP VR_1 [VR_2 ...]\n");
        return 2;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    double stop = atof(argv[4]), step = atof(argv[5]);
    int n = argc - 6;
    fmi2ValueReference *vr = malloc(n * sizeof *vr);
    fmi2Real *value = malloc(n * sizeof *value);
    for (int i = 0; i < n; i++) vr[i] = (fmi2ValueReference)atoi(argv[6 + i]);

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

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("c_host", 1 /* fmi2CoSimulation */, guid, resources, &callbacks, 0, 1);
    if (!c) {
        fprintf(stderr, "c_host: fmi2Instantiate failed\n");
        return 4;
    }
    if (setup(c, 0, 0.0, 0.0, 1, stop) > 1 || enter(c) > 1 || leave(c) > 1) {
        fprintf(stderr, "c_host: initialisation failed\n");
        return 5;
    }
    int steps = (int)(stop / step + 0.5);
    for (int k = 0; k < steps; k++) {
        if (do_step(c, k * step, step, 1) > 1 || get_real(c, vr, n, value) > 1) {
            fprintf(stderr, "c_host: step %d failed\n", k);
            return 6;
        }
        printf("%.6f", (k + 1) * step);
        for (int i = 0; i < n; i++) printf(",%.17g", value[i]);
        printf("\n");
    }
    terminate(c);
    free_instance(c);
    fflush(stdout);
    _Exit(0); /* skip the library's exit-time destructors (docs/fmu.md) */
}
