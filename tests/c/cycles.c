/* Instance life cycles in a loop, for the memory checkers (valgrind memcheck, ASan + LSan):
 * per cycle, instantiate, set up, initialise, step, get / serialise / deserialise / set /
 * free FMU states, reset, initialise and step again, terminate, free. Every call must succeed
 * and the program must leave nothing allocated behind.
 *
 * usage: cycles CYCLES STEPS (DIR ID GUID)...
 * where DIR is an unpacked FMU, ID its model identifier and GUID its guid. */
#define _POSIX_C_SOURCE 200809L

#include "hdd_servo.h"

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define STEP 1e-4

typedef struct {
    void *library;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2SetRealTYPE *SetReal;
    fmi2DoStepTYPE *DoStep;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
} Api;

static int failures = 0;
/* Error messages seen; only the first few are printed (each cycle logs its truncated state). */
static long logged_errors = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env;
    if (status < fmi2Error || ++logged_errors > 3) {
        return;
    }
    printf("  [log] %s status=%d category=%s: ", instance ? instance : "?", (int)status,
           category ? category : "");
    va_start(args, message);
    vprintf(message, args);
    va_end(args);
    printf("\n");
}

static void *symbol(void *library, const char *name) {
    void *p = dlsym(library, name);
    if (!p) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(2);
    }
    return p;
}

/* dlsym returns void*; ISO C has no conversion to a function pointer, POSIX guarantees it. */
#define RESOLVE(api, name) memcpy(&(api)->name, &(void *){symbol((api)->library, "fmi2" #name)}, sizeof(void *))

static void load(Api *api, const char *dir, const char *id) {
    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    api->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!api->library) {
        fprintf(stderr, "dlopen %s: %s\n", path, dlerror());
        exit(2);
    }
    RESOLVE(api, Instantiate);
    RESOLVE(api, FreeInstance);
    RESOLVE(api, SetupExperiment);
    RESOLVE(api, EnterInitializationMode);
    RESOLVE(api, ExitInitializationMode);
    RESOLVE(api, Terminate);
    RESOLVE(api, Reset);
    RESOLVE(api, GetReal);
    RESOLVE(api, SetReal);
    RESOLVE(api, DoStep);
    RESOLVE(api, GetFMUstate);
    RESOLVE(api, SetFMUstate);
    RESOLVE(api, FreeFMUstate);
    RESOLVE(api, SerializedFMUstateSize);
    RESOLVE(api, SerializeFMUstate);
    RESOLVE(api, DeSerializeFMUstate);
}

static int ok(fmi2Status status, const char *what, int cycle) {
    if (status != fmi2OK) {
        printf("FAIL cycle %d: %s returned %d\n", cycle, what, (int)status);
        failures++;
        return 0;
    }
    return 1;
}

static void initialise(const Api *api, fmi2Component c, int cycle) {
    ok(api->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment", cycle);
    ok(api->EnterInitializationMode(c), "fmi2EnterInitializationMode", cycle);
    ok(api->ExitInitializationMode(c), "fmi2ExitInitializationMode", cycle);
}

static void steps(const Api *api, fmi2Component c, int n, int cycle) {
    const fmi2ValueReference input = 0; /* u of the plant, x of the controllers */
    int k;
    for (k = 0; k < n; k++) {
        fmi2Real value = 0.01 * (double)(k % 7);
        fmi2Real out[4];
        const fmi2ValueReference outputs[4] = {2, 3, 4, 5};
        ok(api->SetReal(c, &input, 1, &value), "fmi2SetReal", cycle);
        ok(api->DoStep(c, k * STEP, STEP, fmi2True), "fmi2DoStep", cycle);
        ok(api->GetReal(c, outputs, 4, out), "fmi2GetReal", cycle);
    }
}

static void cycle_once(const Api *api, const char *id, const char *guid, int n_steps, int cycle) {
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2FMUstate state = NULL, copy = NULL;
    size_t size = 0;
    char *bytes;
    fmi2Component c = api->Instantiate(id, fmi2CoSimulation, guid, NULL, &callbacks, fmi2False, fmi2False);
    if (!c) {
        printf("FAIL cycle %d: fmi2Instantiate returned NULL\n", cycle);
        failures++;
        return;
    }
    initialise(api, c, cycle);
    steps(api, c, n_steps, cycle);
    ok(api->GetFMUstate(c, &state), "fmi2GetFMUstate", cycle);
    /* Overwriting a state in place must free nothing twice and leak nothing. */
    ok(api->GetFMUstate(c, &state), "fmi2GetFMUstate in place", cycle);
    ok(api->SerializedFMUstateSize(c, state, &size), "fmi2SerializedFMUstateSize", cycle);
    bytes = malloc(size);
    if (!bytes) {
        exit(2);
    }
    ok(api->SerializeFMUstate(c, state, bytes, size), "fmi2SerializeFMUstate", cycle);
    ok(api->DeSerializeFMUstate(c, bytes, size, &copy), "fmi2DeSerializeFMUstate", cycle);
    /* A truncated copy is refused (and must not leak either). */
    if (api->DeSerializeFMUstate(c, bytes, size / 2, &copy) != fmi2Error) {
        printf("FAIL cycle %d: truncated state accepted\n", cycle);
        failures++;
    }
    free(bytes);
    ok(api->SetFMUstate(c, copy), "fmi2SetFMUstate", cycle);
    ok(api->FreeFMUstate(c, &copy), "fmi2FreeFMUstate", cycle);
    ok(api->Reset(c), "fmi2Reset", cycle);
    initialise(api, c, cycle);
    steps(api, c, n_steps, cycle);
    ok(api->SetFMUstate(c, state), "fmi2SetFMUstate after reset", cycle);
    ok(api->Terminate(c), "fmi2Terminate", cycle);
    /* One state is left for fmi2FreeInstance to see; the importer still owns it. */
    ok(api->FreeFMUstate(c, &state), "fmi2FreeFMUstate", cycle);
    api->FreeInstance(c);
}

int main(int argc, char **argv) {
    int cycles, n_steps, m, k;
    if (argc < 6 || (argc - 3) % 3 != 0) {
        fprintf(stderr, "usage: %s CYCLES STEPS (DIR ID GUID)...\n", argv[0]);
        return 2;
    }
    cycles = atoi(argv[1]);
    n_steps = atoi(argv[2]);
    for (m = 3; m < argc; m += 3) {
        Api api;
        load(&api, argv[m], argv[m + 1]);
        for (k = 0; k < cycles && failures == 0; k++) {
            cycle_once(&api, argv[m + 1], argv[m + 2], n_steps, k);
        }
        printf("%s: %d cycles of %d steps, %d failures, %ld error messages logged\n", argv[m + 1],
               cycles, n_steps, failures, logged_errors);
        logged_errors = 0;
        dlclose(api.library);
    }
    return failures == 0 ? 0 : 1;
}
