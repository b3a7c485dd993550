/* The paper's closed loop (SPEC section 5) through the packaged FMUs, loaded the way an
 * importer loads them, compared point by point with the native Rust loop's trace.
 *
 * At each communication point t_k the loop follows FMI 2.0's co-simulation calling sequence,
 * controller first: get the plant's x, v -> set them on the controller -> controller
 * fmi2DoStep(t_k, h) -> get u (the law at t_k, held over the step) -> set u on the plant ->
 * plant fmi2DoStep(t_k, h). The controller's estimates are read before its inputs are set,
 * i.e. at t_k.
 *
 * usage: closed_loop PLANT_DIR CONTROLLER_DIR NATIVE_CSV [OUT_CSV]
 * where *_DIR are unpacked FMUs and NATIVE_CSV is the native trace (t,x,xd,e,u,W_norm,...)
 * of the same experiment, recorded every 10 steps. Exits non-zero on any difference, however
 * small: the two loops must be identical. NATIVE_CSV "-" skips the comparison (the runs on
 * other platforms, compared afterwards with this program's OUT_CSV on Linux); -DSTEPS=n sets
 * the loop's length (10^4 steps of 0.1 ms by default).
 *
 * One source for every platform it runs on: it loads binaries/linux64/ on x86-64 Linux,
 * binaries/aarch64-linux/ on 64-bit Arm Linux (with dlopen) and binaries/win64/ on Windows
 * (with LoadLibrary), as an importer on each would. */
#define _POSIX_C_SOURCE 200809L

#include "hdd_servo.h"

#ifdef _WIN32
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
typedef HMODULE Library;
#define PLATFORM_FOLDER "win64"
#define LIBRARY_SUFFIX ".dll"
#else
#include <dlfcn.h>
typedef void *Library;
#if defined(__aarch64__)
#define PLATFORM_FOLDER "aarch64-linux"
#else
#define PLATFORM_FOLDER "linux64"
#endif
#define LIBRARY_SUFFIX ".so"
#endif
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define STEP 1e-4
#ifndef STEPS
#define STEPS 10000
#endif
#define RECORD_EVERY 10
/* The README's table ("Using the FMUs in your tool"): under the standard's sequence the FMU loop
 * is the native loop, bit for bit. The native trace holds each value in its shortest decimal
 * that reads back to the same double, so strtod recovers it exactly. */
#define TOLERANCE 0.0
/* The state round trip: the states at this step are serialised, and after the loop restored
 * from the bytes; the replayed last steps must end where the loop ended, bit for bit. */
#define REPLAY_FROM (STEPS - 1000)

/* The functions this importer uses, resolved with dlsym. */
typedef struct {
    char id[64];
    char guid[64];
    char *xml;
    Library library;
    fmi2GetVersionTYPE *getVersion;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2GetRealTYPE *getReal;
    fmi2SetRealTYPE *setReal;
    fmi2DoStepTYPE *doStep;
    fmi2GetFMUstateTYPE *getFMUstate;
    fmi2SetFMUstateTYPE *setFMUstate;
    fmi2FreeFMUstateTYPE *freeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *serializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *serializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *deSerializeFMUstate;
} Fmu;

/* What the logger saw, per instance (passed as the component environment). */
typedef struct {
    const char *label;
    int messages;
    int errors;
} LogCount;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    LogCount *count = env;
    va_list args;
    count->messages++;
    if (status >= fmi2Error) {
        count->errors++;
    }
    printf("  [%s log] %s status=%d category=%s: ", count->label, instance ? instance : "?",
           (int)status, category ? category : "");
    va_start(args, message);
    vprintf(message, args);
    va_end(args);
    printf("\n");
}

static char *read_text(const char *path) {
    FILE *f = fopen(path, "rb");
    char *text;
    long size;
    if (!f) {
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    text = malloc((size_t)size + 1);
    if (text && fread(text, 1, (size_t)size, f) != (size_t)size) {
        free(text);
        text = NULL;
    }
    if (text) {
        text[size] = '\0';
    }
    fclose(f);
    return text;
}

/* End of the tag starting at `tag` (its '>'), skipping quoted attribute values. */
static const char *tag_end(const char *tag) {
    int quoted = 0;
    for (; *tag; tag++) {
        if (*tag == '"') {
            quoted = !quoted;
        } else if (*tag == '>' && !quoted) {
            return tag;
        }
    }
    return NULL;
}

/* Copies attribute `name` of the tag [tag, end) into out; 0 when absent or too long. */
static int attribute(const char *tag, const char *end, const char *name, char *out, size_t size) {
    size_t len = strlen(name);
    const char *p;
    for (p = tag; p + len + 2 < end; p++) {
        if ((p[-1] == ' ' || p[-1] == '\n' || p[-1] == '\t' || p[-1] == '\r') &&
            strncmp(p, name, len) == 0 && p[len] == '=' && p[len + 1] == '"') {
            const char *value = p + len + 2;
            const char *close = memchr(value, '"', (size_t)(end - value));
            if (!close || (size_t)(close - value) >= size) {
                return 0;
            }
            memcpy(out, value, (size_t)(close - value));
            out[close - value] = '\0';
            return 1;
        }
    }
    return 0;
}

/* Attribute of the first `element` tag in xml. */
static int element_attribute(const char *xml, const char *element, const char *name, char *out,
                             size_t size) {
    const char *tag = strstr(xml, element);
    const char *end = tag ? tag_end(tag) : NULL;
    return end && attribute(tag + 1, end, name, out, size);
}

/* Value reference of the ScalarVariable called `name`; exits when there is none. */
static fmi2ValueReference value_reference(const Fmu *fmu, const char *name) {
    const char *tag = fmu->xml;
    char found[128], vr[32];
    while ((tag = strstr(tag, "<ScalarVariable")) != NULL) {
        const char *end = tag_end(tag);
        if (!end) {
            break;
        }
        if (attribute(tag + 1, end, "name", found, sizeof found) && strcmp(found, name) == 0 &&
            attribute(tag + 1, end, "valueReference", vr, sizeof vr)) {
            return (fmi2ValueReference)strtoul(vr, NULL, 10);
        }
        tag = end;
    }
    fprintf(stderr, "%s: no variable `%s` in modelDescription.xml\n", fmu->id, name);
    exit(1);
}

#ifdef _WIN32
static Library open_library(const char *path) { return LoadLibraryA(path); }
static void close_library(Library library) { FreeLibrary(library); }
static const char *library_error(void) { return "LoadLibrary/GetProcAddress failed"; }
#else
/* RTLD_LOCAL: both FMUs export the same names, each must keep its own. */
static Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void close_library(Library library) { dlclose(library); }
static const char *library_error(void) { return dlerror(); }
#endif

/* dlsym (GetProcAddress) into a function pointer; memcpy because ISO C has no
 * object-to-function cast. */
static void resolve(const Fmu *fmu, const char *name, void *function, size_t size) {
#ifdef _WIN32
    FARPROC symbol = GetProcAddress(fmu->library, name);
#else
    void *symbol = dlsym(fmu->library, name);
#endif
    if (!symbol || size != sizeof symbol) {
        fprintf(stderr, "%s: cannot resolve %s: %s\n", fmu->id, name, library_error());
        exit(1);
    }
    memcpy(function, &symbol, size);
}
#define RESOLVE(fmu, field, name) resolve((fmu), (name), &(fmu)->field, sizeof (fmu)->field)

static void load(Fmu *fmu, const char *dir) {
    char path[4096];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    fmu->xml = read_text(path);
    if (!fmu->xml || !element_attribute(fmu->xml, "<fmiModelDescription", "guid", fmu->guid,
                                        sizeof fmu->guid) ||
        !element_attribute(fmu->xml, "<CoSimulation", "modelIdentifier", fmu->id,
                           sizeof fmu->id)) {
        fprintf(stderr, "%s: no readable guid and CoSimulation modelIdentifier\n", path);
        exit(1);
    }
    snprintf(path, sizeof path, "%s/binaries/" PLATFORM_FOLDER "/%s" LIBRARY_SUFFIX, dir, fmu->id);
    fmu->library = open_library(path);
    if (!fmu->library) {
        fprintf(stderr, "loading %s: %s\n", path, library_error());
        exit(1);
    }
    RESOLVE(fmu, getVersion, "fmi2GetVersion");
    RESOLVE(fmu, instantiate, "fmi2Instantiate");
    RESOLVE(fmu, freeInstance, "fmi2FreeInstance");
    RESOLVE(fmu, setupExperiment, "fmi2SetupExperiment");
    RESOLVE(fmu, enterInitializationMode, "fmi2EnterInitializationMode");
    RESOLVE(fmu, exitInitializationMode, "fmi2ExitInitializationMode");
    RESOLVE(fmu, terminate, "fmi2Terminate");
    RESOLVE(fmu, getReal, "fmi2GetReal");
    RESOLVE(fmu, setReal, "fmi2SetReal");
    RESOLVE(fmu, doStep, "fmi2DoStep");
    RESOLVE(fmu, getFMUstate, "fmi2GetFMUstate");
    RESOLVE(fmu, setFMUstate, "fmi2SetFMUstate");
    RESOLVE(fmu, freeFMUstate, "fmi2FreeFMUstate");
    RESOLVE(fmu, serializedFMUstateSize, "fmi2SerializedFMUstateSize");
    RESOLVE(fmu, serializeFMUstate, "fmi2SerializeFMUstate");
    RESOLVE(fmu, deSerializeFMUstate, "fmi2DeSerializeFMUstate");
    printf("%s: FMI %s, guid %s\n", fmu->id, fmu->getVersion(), fmu->guid);
}

static int failures = 0;

static void expect(int ok, const char *what) {
    printf("%s: %s\n", ok ? "ok" : "FAILED", what);
    if (!ok) {
        failures++;
    }
}

static fmi2Component instantiate(const Fmu *fmu, const char *name, const char *guid,
                                 fmi2Type type, fmi2CallbackFunctions *callbacks,
                                 fmi2Boolean logging_on) {
    return fmu->instantiate(name, type, guid, "file:///nonexistent/resources", callbacks,
                            fmi2False, logging_on);
}

static fmi2CallbackFunctions callbacks_for(LogCount *count) {
    fmi2CallbackFunctions callbacks;
    callbacks.logger = logger;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;
    callbacks.stepFinished = NULL;
    callbacks.componentEnvironment = count;
    return callbacks;
}

/* The calls an importer gets wrong must fail cleanly and say why through the logger. */
static void misuse(const Fmu *fmu) {
    LogCount count = {"misuse", 0, 0};
    fmi2CallbackFunctions callbacks = callbacks_for(&count);
    fmi2Component c;
    fmi2ValueReference unknown = 999999, known;
    fmi2Real value = 0.0;
    fmi2Byte garbage[16];
    fmi2FMUstate state = NULL;
    char what[256];

    c = instantiate(fmu, "wrong-guid", "{00000000-0000-0000-0000-000000000000}",
                    fmi2CoSimulation, &callbacks, fmi2True);
    snprintf(what, sizeof what, "%s: fmi2Instantiate with a wrong GUID gives NULL and logs an error", fmu->id);
    expect(c == NULL && count.errors > 0, what);
    if (c) {
        fmu->freeInstance(c);
    }

    count.errors = 0;
    c = instantiate(fmu, "model-exchange", fmu->guid, fmi2ModelExchange, &callbacks, fmi2True);
    if (strcmp(fmu->id, "HddPlant") == 0) {
        /* The plant offers Model Exchange too, from the same binary and GUID. */
        snprintf(what, sizeof what, "%s: fmi2Instantiate for model exchange gives an instance", fmu->id);
        expect(c != NULL && count.errors == 0, what);
    } else {
        snprintf(what, sizeof what, "%s: fmi2Instantiate for model exchange gives NULL and logs an error", fmu->id);
        expect(c == NULL && count.errors > 0, what);
    }
    if (c) {
        fmu->freeInstance(c);
    }

    c = instantiate(fmu, "early-step", fmu->guid, fmi2CoSimulation, &callbacks, fmi2True);
    snprintf(what, sizeof what, "%s: fmi2Instantiate with the right GUID gives an instance", fmu->id);
    expect(c != NULL, what);
    if (!c) {
        return;
    }
    count.errors = 0;
    snprintf(what, sizeof what, "%s: fmi2DoStep before initialization gives fmi2Error and logs it", fmu->id);
    expect(fmu->doStep(c, 0.0, STEP, fmi2True) == fmi2Error && count.errors > 0, what);
    count.errors = 0;
    snprintf(what, sizeof what, "%s: fmi2GetReal of an unknown value reference gives fmi2Error and logs it", fmu->id);
    expect(fmu->getReal(c, &unknown, 1, &value) == fmi2Error && count.errors > 0, what);
    /* The rest on an initialised instance, so it is the argument that is refused, not the state. */
    snprintf(what, sizeof what, "%s: the instance initialises after the refused calls", fmu->id);
    expect(fmu->setupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK &&
               fmu->enterInitializationMode(c) == fmi2OK && fmu->exitInitializationMode(c) == fmi2OK,
           what);
    count.errors = 0;
    snprintf(what, sizeof what, "%s: fmi2GetReal into a NULL array gives fmi2Error and logs it", fmu->id);
    known = value_reference(fmu, strcmp(fmu->id, "HddPlant") == 0 ? "x" : "u");
    expect(fmu->getReal(c, &known, 1, NULL) == fmi2Error && count.errors > 0, what);
    count.errors = 0;
    snprintf(what, sizeof what, "%s: fmi2SetReal with NULL value references gives fmi2Error and logs it", fmu->id);
    expect(fmu->setReal(c, NULL, 1, &value) == fmi2Error && count.errors > 0, what);
    count.errors = 0;
    snprintf(what, sizeof what, "%s: fmi2GetFMUstate into NULL gives fmi2Error and logs it", fmu->id);
    expect(fmu->getFMUstate(c, NULL) == fmi2Error && count.errors > 0, what);
    count.errors = 0;
    snprintf(what, sizeof what, "%s: fmi2DeSerializeFMUstate of 16 zero bytes gives fmi2Error and logs it", fmu->id);
    memset(garbage, 0, sizeof garbage);
    expect(fmu->deSerializeFMUstate(c, garbage, sizeof garbage, &state) == fmi2Error && count.errors > 0, what);
    fmu->freeInstance(c);
}

/* A column of the native trace, by header name. */
typedef struct {
    const char *name;
    int column;
    double max_deviation;
} Signal;

enum { T, X, XD, E, U, W_NORM, SIGMA_HAT, M_HAT, PHI_HAT, Z, SIGNALS };

static int parse_header(char *line, Signal *signals) {
    int column = 0, i;
    char *field;
    for (i = 0; i < SIGNALS; i++) {
        signals[i].column = -1;
    }
    for (field = strtok(line, ",\r\n"); field; field = strtok(NULL, ",\r\n"), column++) {
        for (i = 0; i < SIGNALS; i++) {
            if (strcmp(field, signals[i].name) == 0) {
                signals[i].column = column;
            }
        }
    }
    for (i = 0; i < SIGNALS; i++) {
        if (signals[i].column < 0) {
            fprintf(stderr, "native trace has no column `%s`\n", signals[i].name);
            return 0;
        }
    }
    return column;
}

/* Reads the next data row into native[SIGNALS]; 0 at the end. */
static int read_row(FILE *csv, const Signal *signals, int columns, double *native) {
    char line[4096];
    double values[64];
    int column = 0, i;
    char *field;
    if (!fgets(line, sizeof line, csv) || columns > 64) {
        return 0;
    }
    for (field = strtok(line, ",\r\n"); field && column < columns;
         field = strtok(NULL, ",\r\n")) {
        values[column++] = strtod(field, NULL);
    }
    if (column != columns) {
        return 0;
    }
    for (i = 0; i < SIGNALS; i++) {
        native[i] = values[signals[i].column];
    }
    return 1;
}

static int check(fmi2Status status, const char *what, double t) {
    if (status != fmi2OK) {
        fprintf(stderr, "%s returned %d at t = %.17g\n", what, (int)status, t);
        failures++;
        return 0;
    }
    return 1;
}

/* The value references the loop exchanges. */
typedef struct {
    fmi2ValueReference plant_out[3], plant_in[1], controller_in[2], law_out[3], estimates_out[4];
} Wiring;

/* Communication point k of the loop, up to the controller's step: the estimates at t_k, the
 * plant's x, v, z (y), the law's u, x_ref, e (u). 0 when a call failed. */
static int controller_point(const Fmu *plant_fmu, fmi2Component plant, const Fmu *controller_fmu,
                            fmi2Component controller, const Wiring *w, int k, double *y,
                            double *u, double *estimates) {
    double t = k * STEP;
    return check(controller_fmu->getReal(controller, w->estimates_out, 4, estimates), "controller fmi2GetReal", t) &&
           check(plant_fmu->getReal(plant, w->plant_out, 3, y), "plant fmi2GetReal", t) &&
           check(controller_fmu->setReal(controller, w->controller_in, 2, y), "controller fmi2SetReal", t) &&
           check(controller_fmu->doStep(controller, t, STEP, fmi2True), "controller fmi2DoStep", t) &&
           check(controller_fmu->getReal(controller, w->law_out, 3, u), "controller fmi2GetReal", t);
}

/* The rest of point k: u on the plant and its step from t_k. */
static int plant_point(const Fmu *plant_fmu, fmi2Component plant, const Wiring *w, int k,
                       const double *u) {
    double t = k * STEP;
    return check(plant_fmu->setReal(plant, w->plant_in, 1, u), "plant fmi2SetReal", t) &&
           check(plant_fmu->doStep(plant, t, STEP, fmi2True), "plant fmi2DoStep", t);
}

/* An instance's state as the bytes fmi2SerializeFMUstate writes. */
typedef struct {
    fmi2Byte *bytes;
    size_t size;
} Saved;

static int save_state(const Fmu *fmu, fmi2Component c, Saved *saved) {
    fmi2FMUstate state = NULL;
    int ok = fmu->getFMUstate(c, &state) == fmi2OK &&
             fmu->serializedFMUstateSize(c, state, &saved->size) == fmi2OK &&
             (saved->bytes = malloc(saved->size)) != NULL &&
             fmu->serializeFMUstate(c, state, saved->bytes, saved->size) == fmi2OK;
    if (state) {
        ok = fmu->freeFMUstate(c, &state) == fmi2OK && ok;
    }
    return ok;
}

static int restore_state(const Fmu *fmu, fmi2Component c, const Saved *saved) {
    fmi2FMUstate state = NULL;
    int ok = saved->bytes &&
             fmu->deSerializeFMUstate(c, saved->bytes, saved->size, &state) == fmi2OK &&
             fmu->setFMUstate(c, state) == fmi2OK;
    if (state) {
        ok = fmu->freeFMUstate(c, &state) == fmi2OK && ok;
    }
    return ok;
}

/* Both instances back to point REPLAY_FROM from the serialised bytes, and the loop run from
 * there to the end once more: it must end on the same values, bit for bit. */
static void replay(const Fmu *plant_fmu, fmi2Component plant, const Fmu *controller_fmu,
                   fmi2Component controller, const Wiring *w, Saved *saved, const double *y_end,
                   const double *u_end) {
    double y[3], u[3], estimates[4];
    int k, ok = restore_state(plant_fmu, plant, &saved[0]) &&
                restore_state(controller_fmu, controller, &saved[1]);
    expect(ok, "both instances restore the states serialised at the replay point");
    for (k = REPLAY_FROM; ok && k <= STEPS; k++) {
        ok = controller_point(plant_fmu, plant, controller_fmu, controller, w, k, y, u, estimates) &&
             (k == STEPS || plant_point(plant_fmu, plant, w, k, u));
    }
    expect(ok && memcmp(y, y_end, sizeof y) == 0 && memcmp(u, u_end, sizeof u) == 0,
           "the replay from the restored states ends on the loop's x, v, z, u, x_ref, e, bit for bit");
    free(saved[0].bytes);
    free(saved[1].bytes);
}

static void closed_loop(const Fmu *plant_fmu, const Fmu *controller_fmu, const char *native_path,
                        const char *out_path) {
    LogCount plant_log = {"plant", 0, 0}, controller_log = {"controller", 0, 0};
    fmi2CallbackFunctions plant_callbacks = callbacks_for(&plant_log);
    fmi2CallbackFunctions controller_callbacks = callbacks_for(&controller_log);
    Signal signals[SIGNALS] = {{"t", 0, 0},      {"x", 0, 0},         {"xd", 0, 0},
                               {"e", 0, 0},      {"u", 0, 0},         {"W_norm", 0, 0},
                               {"sigma_hat", 0, 0}, {"m_hat", 0, 0},  {"phi_hat", 0, 0},
                               {"z", 0, 0}};
    double y[3] = {0}, u[3] = {0};
    Saved saved[2] = {{NULL, 0}, {NULL, 0}};
    Wiring w;
    fmi2Component plant, controller;
    FILE *native_csv, *out = NULL;
    char line[4096];
    int columns = 0, k, rows = 0, i, completed = 0, compared;

    w.plant_out[0] = value_reference(plant_fmu, "x");
    w.plant_out[1] = value_reference(plant_fmu, "v");
    w.plant_out[2] = value_reference(plant_fmu, "z");
    w.plant_in[0] = value_reference(plant_fmu, "u");
    w.controller_in[0] = value_reference(controller_fmu, "x");
    w.controller_in[1] = value_reference(controller_fmu, "v");
    w.law_out[0] = value_reference(controller_fmu, "u");
    w.law_out[1] = value_reference(controller_fmu, "x_ref");
    w.law_out[2] = value_reference(controller_fmu, "e");
    w.estimates_out[0] = value_reference(controller_fmu, "W_norm");
    w.estimates_out[1] = value_reference(controller_fmu, "sigma_hat");
    w.estimates_out[2] = value_reference(controller_fmu, "m_hat");
    w.estimates_out[3] = value_reference(controller_fmu, "phi_hat");

    compared = strcmp(native_path, "-") != 0;
    native_csv = compared ? fopen(native_path, "r") : NULL;
    if (compared && (!native_csv || !fgets(line, sizeof line, native_csv) ||
        !(columns = parse_header(line, signals)))) {
        fprintf(stderr, "cannot read the native trace %s\n", native_path);
        exit(1);
    }
    if (out_path && (out = fopen(out_path, "w")) != NULL) {
        fprintf(out, "t,x,xd,e,u,W_norm,sigma_hat,m_hat,phi_hat,z\n");
    }

    /* Logging off: 10^4 steps of call logs would drown the report; errors are still logged. */
    plant = instantiate(plant_fmu, "plant", plant_fmu->guid, fmi2CoSimulation, &plant_callbacks,
                        fmi2False);
    controller = instantiate(controller_fmu, "controller", controller_fmu->guid,
                             fmi2CoSimulation, &controller_callbacks, fmi2False);
    if (!plant || !controller) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        exit(1);
    }
    if (!check(plant_fmu->setupExperiment(plant, fmi2False, 0.0, 0.0, fmi2True, STEPS * STEP), "plant fmi2SetupExperiment", 0) ||
        /* One step past the end: the controller's fmi2DoStep at the last point computes u there. */
        !check(controller_fmu->setupExperiment(controller, fmi2False, 0.0, 0.0, fmi2True, (STEPS + 1) * STEP), "controller fmi2SetupExperiment", 0) ||
        !check(plant_fmu->enterInitializationMode(plant), "plant fmi2EnterInitializationMode", 0) ||
        !check(controller_fmu->enterInitializationMode(controller), "controller fmi2EnterInitializationMode", 0) ||
        !check(plant_fmu->exitInitializationMode(plant), "plant fmi2ExitInitializationMode", 0) ||
        !check(controller_fmu->exitInitializationMode(controller), "controller fmi2ExitInitializationMode", 0)) {
        exit(1);
    }

    for (k = 0; k <= STEPS; k++) {
        double t = k * STEP;
        double estimates[4], fmu[SIGNALS], native[SIGNALS];
        if (k == REPLAY_FROM) {
            expect(save_state(plant_fmu, plant, &saved[0]) &&
                       save_state(controller_fmu, controller, &saved[1]),
                   "both instances serialise their states at the replay point");
        }
        if (!controller_point(plant_fmu, plant, controller_fmu, controller, &w, k, y, u,
                              estimates)) {
            break;
        }
        if (k % RECORD_EVERY == 0) {
            fmu[T] = t;
            fmu[X] = y[0];
            fmu[Z] = y[2];
            fmu[U] = u[0];
            fmu[XD] = u[1];
            fmu[E] = u[2];
            fmu[W_NORM] = estimates[0];
            fmu[SIGMA_HAT] = estimates[1];
            fmu[M_HAT] = estimates[2];
            fmu[PHI_HAT] = estimates[3];
            if (out) {
                for (i = 0; i < SIGNALS; i++) {
                    fprintf(out, i ? ",%.17g" : "%.17g", fmu[i]);
                }
                fprintf(out, "\n");
            }
            if (!compared) {
                /* nothing to compare with */
            } else if (!read_row(native_csv, signals, columns, native)) {
                fprintf(stderr, "native trace ends before t = %g\n", t);
                failures++;
                break;
            } else {
                rows++;
                for (i = 0; i < SIGNALS; i++) {
                    double deviation = fabs(fmu[i] - native[i]);
                    if (!(deviation <= signals[i].max_deviation)) {
                        signals[i].max_deviation = deviation; /* NaN sticks and fails below */
                    }
                }
            }
        }
        if (k == STEPS) {
            completed = 1;
            break;
        }
        if (!plant_point(plant_fmu, plant, &w, k, u)) {
            break;
        }
    }
    if (completed) {
        printf("closed loop: x(%g s) = %.17g m\n", STEPS * STEP, y[0]);
        replay(plant_fmu, plant, controller_fmu, controller, &w, saved, y, u);
    } else {
        free(saved[0].bytes);
        free(saved[1].bytes);
    }
    check(controller_fmu->terminate(controller), "controller fmi2Terminate", STEPS * STEP);
    check(plant_fmu->terminate(plant), "plant fmi2Terminate", STEPS * STEP);
    controller_fmu->freeInstance(controller);
    plant_fmu->freeInstance(plant);
    if (native_csv) {
        fclose(native_csv);
    }
    if (out) {
        fclose(out);
    }

    printf("closed loop: %d steps of %g s, %d points compared with the native trace\n", STEPS,
           STEP, rows);
    expect(completed, "the loop ran to its end");
    if (compared) {
        expect(rows == STEPS / RECORD_EVERY + 1, "every recorded point of the native trace was compared");
    }
    for (i = 0; compared && i < SIGNALS; i++) {
        char what[128];
        snprintf(what, sizeof what, "max |FMU - native| of %-9s = %.3e (== %g)", signals[i].name,
                 signals[i].max_deviation, TOLERANCE);
        expect(signals[i].max_deviation <= TOLERANCE, what);
    }
    expect(plant_log.errors == 0 && controller_log.errors == 0, "no errors logged in the closed loop");
}

int main(int argc, char **argv) {
    Fmu plant, controller;
    if (argc < 4) {
        fprintf(stderr, "usage: %s PLANT_DIR CONTROLLER_DIR NATIVE_CSV [OUT_CSV]\n", argv[0]);
        return 2;
    }
    memset(&plant, 0, sizeof plant);
    memset(&controller, 0, sizeof controller);
    load(&plant, argv[1]);
    load(&controller, argv[2]);
    misuse(&plant);
    misuse(&controller);
    closed_loop(&plant, &controller, argv[3], argc > 4 ? argv[4] : NULL);
    close_library(controller.library);
    close_library(plant.library);
    free(controller.xml);
    free(plant.xml);
    printf("closed_loop: %s\n", failures ? "FAILED" : "passed");
    return failures ? 1 : 0;
}
