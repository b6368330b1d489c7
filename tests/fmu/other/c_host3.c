/* A minimal FMI 3.0 co-simulation host in C: how a non-Python tool loads the FMI 3.0 QSSVehicle FMU.
 *
 *   gcc -o c_host3 c_host3.c -ldl
 *   c_host3 UNZIPPED_FMU_DIR MODEL_IDENTIFIER TOKEN STOP_TIME STEP [NAME=VALUE ...] VR_1 [VR_2 ...]
 *
 * Instantiates the FMU found unzipped in UNZIPPED_FMU_DIR (fmi3InstantiateCoSimulation), asks two
 * functions the FMU does not provide (printing "PROBE <function> <status>"), enters initialisation
 * mode, sets the Float64 parameters NAME=VALUE in the order given (looked up in its
 * modelDescription.xml; printing "SET <name> <value> <status>"; a refused value, fmi3Error, is
 * reported and the host goes on, so a good value can follow a bad one), exits initialisation mode,
 * steps from 0 to STOP_TIME and prints "time,value_1,value_2,..." (the Float64 scalars VR_1 ...)
 * after every step.  The logger prints "[<status> <category>] <message>" on stderr.  Nothing else
 * is needed: the FMU's native layer finds and loads a libpython itself (no LD_PRELOAD, no PYTHONPATH).
 * Exit status: 0 done, 2 usage, 3 cannot load, 4 instantiation failed, 5 initialisation failed,
 * 6 a step failed, 7 an fmi3Fatal status.
 */
#include <dlfcn.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi3Instance;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef float fmi3Float32;
typedef bool fmi3Boolean;
typedef int fmi3Status; /* fmi3OK 0, fmi3Warning 1, fmi3Discard 2, fmi3Error 3, fmi3Fatal 4 */
typedef void (*LogMessage)(void *env, fmi3Status status, const char *category, const char *message);

typedef fmi3Instance (*InstantiateCoSimulation)(const char *, const char *, const char *, fmi3Boolean, fmi3Boolean,
                                                fmi3Boolean, fmi3Boolean, const fmi3ValueReference *, size_t, void *,
                                                LogMessage, void *);
typedef fmi3Status (*EnterInitializationMode)(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64, fmi3Boolean,
                                              fmi3Float64);
typedef fmi3Status (*InstanceOnly)(fmi3Instance);
typedef fmi3Status (*DoStep)(fmi3Instance, fmi3Float64, fmi3Float64, fmi3Boolean, fmi3Boolean *, fmi3Boolean *,
                             fmi3Boolean *, fmi3Float64 *);
typedef fmi3Status (*GetFloat64)(fmi3Instance, const fmi3ValueReference *, size_t, fmi3Float64 *, size_t);
typedef fmi3Status (*SetFloat64)(fmi3Instance, const fmi3ValueReference *, size_t, const fmi3Float64 *, size_t);
typedef fmi3Status (*GetFloat32)(fmi3Instance, const fmi3ValueReference *, size_t, fmi3Float32 *, size_t);
typedef void (*FreeInstance)(fmi3Instance);

static void logger(void *env, fmi3Status status, const char *category, const char *message) {
    (void)env;
    fprintf(stderr, "[%d %s] %s\n", status, category ? category : "", message ? message : "");
}

static void *symbol(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "c_host3: %s not found: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

/* The value reference of the variable NAME in DIR/modelDescription.xml, or -1. */
static long value_reference(const char *dir, const char *name) {
    char path[4096], key[600];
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
            /* the attributes of this element: back to its '<', on to its '>' */
            char *start = at;
            while (start > xml && *start != '<') start--;
            char *end = strchr(at, '>'), *ref = strstr(start, "valueReference=\"");
            if (ref && (!end || ref < end)) vr = strtol(ref + 16, NULL, 10);
        }
    }
    free(xml);
    fclose(f);
    return vr;
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: c_host3 DIR MODEL_IDENTIFIER TOKEN STOP_TIME STEP [NAME=VALUE ...] VR_1 [VR_2 ...]\n");
        return 2;
    }
    const char *dir = argv[1], *model = argv[2], *token = argv[3];
    double stop = atof(argv[4]), step = atof(argv[5]);
    int first = 6;
    while (first < argc && strchr(argv[first], '=')) first++;
    int n_par = first - 6, n = argc - first;
    fmi3ValueReference *vr = malloc((n + 1) * sizeof *vr), *par_vr = malloc((n_par + 1) * sizeof *par_vr);
    fmi3Float64 *value = malloc((n + 1) * sizeof *value), *par_value = malloc((n_par + 1) * sizeof *par_value);
    for (int i = 0; i < n; i++) vr[i] = (fmi3ValueReference)atoi(argv[first + i]);
    for (int i = 0; i < n_par; i++) {
        char name[512];
        const char *eq = strchr(argv[6 + i], '=');
        snprintf(name, sizeof name, "%.*s", (int)(eq - argv[6 + i]), argv[6 + i]);
        long r = value_reference(dir, name);
        if (r < 0) {
            fprintf(stderr, "c_host3: no variable %s in %s/modelDescription.xml\n", name, dir);
            return 2;
        }
        par_vr[i] = (fmi3ValueReference)r;
        par_value[i] = atof(eq + 1);
    }

    char path[4096], resources[4096];
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", dir, model);
    snprintf(resources, sizeof resources, "%s/resources/", dir); /* FMI 3.0: a path, not a URI */
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "c_host3: cannot load %s: %s\n", path, dlerror());
        return 3;
    }
    InstantiateCoSimulation instantiate = (InstantiateCoSimulation)symbol(lib, "fmi3InstantiateCoSimulation");
    EnterInitializationMode enter = (EnterInitializationMode)symbol(lib, "fmi3EnterInitializationMode");
    InstanceOnly leave = (InstanceOnly)symbol(lib, "fmi3ExitInitializationMode");
    InstanceOnly terminate = (InstanceOnly)symbol(lib, "fmi3Terminate");
    InstanceOnly enter_event_mode = (InstanceOnly)symbol(lib, "fmi3EnterEventMode");
    DoStep do_step = (DoStep)symbol(lib, "fmi3DoStep");
    GetFloat64 get_float64 = (GetFloat64)symbol(lib, "fmi3GetFloat64");
    SetFloat64 set_float64 = (SetFloat64)symbol(lib, "fmi3SetFloat64");
    GetFloat32 get_float32 = (GetFloat32)symbol(lib, "fmi3GetFloat32");
    FreeInstance free_instance = (FreeInstance)symbol(lib, "fmi3FreeInstance");

    fmi3Instance c = instantiate("c_host3", token, resources, false, false, false, false, NULL, 0, NULL, logger,
                                 NULL);
    if (!c) {
        fprintf(stderr, "c_host3: fmi3InstantiateCoSimulation failed\n");
        return 4;
    }
    fmi3Float32 f32 = 0;
    fmi3ValueReference zero = 0;
    printf("PROBE fmi3GetFloat32 %d\n", get_float32(c, &zero, 1, &f32, 1));
    printf("PROBE fmi3EnterEventMode %d\n", enter_event_mode(c));
    fflush(stdout);
    fmi3Status s = enter(c, false, 0.0, 0.0, true, stop);
    if (s == 4) return 7;
    if (s > 1) {
        fprintf(stderr, "c_host3: fmi3EnterInitializationMode failed\n");
        free_instance(c);
        return 5;
    }
    for (int i = 0; i < n_par; i++) {
        s = set_float64(c, &par_vr[i], 1, &par_value[i], 1);
        printf("SET %.*s %.17g %d\n", (int)(strchr(argv[6 + i], '=') - argv[6 + i]), argv[6 + i], par_value[i], s);
        fflush(stdout);
        if (s == 4) return 7; /* fatal: no further call, not even fmi3FreeInstance */
    }
    s = leave(c);
    if (s == 4) return 7;
    if (s > 1) {
        fprintf(stderr, "c_host3: fmi3ExitInitializationMode failed\n");
        free_instance(c); /* allowed after fmi3Error */
        return 5;
    }
    int steps = (int)(stop / step + 0.5);
    for (int k = 0; k < steps; k++) {
        fmi3Boolean event = false, term = false, early = false;
        fmi3Float64 last = 0.0;
        s = do_step(c, k * step, step, true, &event, &term, &early, &last);
        fmi3Status g = s > 1 ? s : get_float64(c, vr, n, value, n);
        if (s == 4 || g == 4) return 7;
        if (s > 1 || g > 1) {
            fprintf(stderr, "c_host3: step %d failed\n", k);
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
    return 0;
}
