/* The packaged FMI 3.0 FMUs driven through the fmi3 functions by a plain C importer that has
 * only include/hdd_servo.h, for the C stage and the memory checkers (valgrind memcheck, ASan +
 * LSan), as closed_loop.c and cycles.c do for the 2.0 FMUs.
 *
 * 1. Four closed loops of STEPS steps, each compared point by point with the native Rust loop's
 *    trace, bit for bit: the plain plant with the plain adaptive and PID controllers in the
 *    standard's controller-first sequence (FMI 3.0.2 §4.2, Step Mode only), and with the
 *    clocked controllers in Event Mode (at each tick: fmi3SetClock, set x and v, get u,
 *    fmi3UpdateDiscreteStates, fmi3EnterStepMode, both fmi3DoStep, fmi3EnterEventMode; the
 *    plant stepped first). In each loop both instances serialise their FMU states at
 *    REPLAY_FROM; after the loop they are deserialised, set, and the last steps replayed: the
 *    replay must end on the loop's values, bit for bit.
 * 2. Refusals: a wrong token, a clocked FMU without Event Mode, a step before initialisation,
 *    an unknown value reference, NULL arrays, a NULL state slot, garbage state bytes, a call in
 *    the wrong mode, an undeclared capability: each fmi3Error (or NULL) with a logged reason.
 * 3. CYCLES life cycles of every FMU: instantiate, (Configuration Mode for the adaptive ones),
 *    initialise, step (ticks for the clocked ones; Continuous-Time Mode for the plant's Model
 *    Exchange), get / serialise / deserialise / set / free states, reset, again, terminate,
 *    free; nothing may be left allocated.
 *
 * usage: fmi3_master CYCLES FMI3_DIR NATIVE_ADAPTIVE_CSV NATIVE_PID_CSV
 * where FMI3_DIR holds the unpacked FMI 3.0 FMUs as FMI3_DIR/<modelIdentifier>/. */
#define _POSIX_C_SOURCE 200809L

#include "hdd_servo.h"

#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define STEP 1e-4
#ifndef STEPS
#define STEPS 10000
#endif
#define RECORD_EVERY 10
#define REPLAY_FROM (STEPS - 1000)
/* Steps per initialisation in a life cycle: few, the cycles are about allocation. */
#define CYCLE_STEPS 3

static int failures = 0;

static void expect(int ok, const char *what) {
    printf("%s %s\n", ok ? "ok  " : "FAIL", what);
    if (!ok) {
        failures++;
    }
}

/* The functions this importer uses, resolved with dlsym from one FMU's binary. */
typedef struct {
    char id[64];
    char token[64];
    char *xml;
    void *library;
    fmi3InstantiateCoSimulationTYPE *InstantiateCoSimulation;
    fmi3InstantiateModelExchangeTYPE *InstantiateModelExchange;
    fmi3FreeInstanceTYPE *FreeInstance;
    fmi3EnterConfigurationModeTYPE *EnterConfigurationMode;
    fmi3ExitConfigurationModeTYPE *ExitConfigurationMode;
    fmi3EnterInitializationModeTYPE *EnterInitializationMode;
    fmi3ExitInitializationModeTYPE *ExitInitializationMode;
    fmi3EnterEventModeTYPE *EnterEventMode;
    fmi3EnterStepModeTYPE *EnterStepMode;
    fmi3EnterContinuousTimeModeTYPE *EnterContinuousTimeMode;
    fmi3TerminateTYPE *Terminate;
    fmi3ResetTYPE *Reset;
    fmi3GetFloat64TYPE *GetFloat64;
    fmi3SetFloat64TYPE *SetFloat64;
    fmi3SetUInt64TYPE *SetUInt64;
    fmi3SetClockTYPE *SetClock;
    fmi3UpdateDiscreteStatesTYPE *UpdateDiscreteStates;
    fmi3DoStepTYPE *DoStep;
    fmi3SetTimeTYPE *SetTime;
    fmi3GetNumberOfContinuousStatesTYPE *GetNumberOfContinuousStates;
    fmi3GetContinuousStatesTYPE *GetContinuousStates;
    fmi3SetContinuousStatesTYPE *SetContinuousStates;
    fmi3GetContinuousStateDerivativesTYPE *GetContinuousStateDerivatives;
    fmi3CompletedIntegratorStepTYPE *CompletedIntegratorStep;
    fmi3GetFMUStateTYPE *GetFMUState;
    fmi3SetFMUStateTYPE *SetFMUState;
    fmi3FreeFMUStateTYPE *FreeFMUState;
    fmi3SerializedFMUStateSizeTYPE *SerializedFMUStateSize;
    fmi3SerializeFMUStateTYPE *SerializeFMUState;
    fmi3DeserializeFMUStateTYPE *DeserializeFMUState;
    fmi3GetAdjointDerivativeTYPE *GetAdjointDerivative;
} Fmu;

/* What the logger saw, per instance (its instance environment). */
typedef struct {
    const char *label;
    int errors;
    /* Print the messages of at most this many more errors (the cycles log little). */
    int quota;
} Log;

static void logger(fmi3InstanceEnvironment environment, fmi3Status status, fmi3String category,
                   fmi3String message) {
    Log *log = environment;
    if (status < fmi3Error) {
        return;
    }
    log->errors++;
    if (log->quota > 0) {
        log->quota--;
        printf("  [%s log] status=%d category=%s: %s\n", log->label, (int)status,
               category ? category : "", message ? message : "");
    }
}

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    char *text = NULL;
    long size;
    if (f && fseek(f, 0, SEEK_END) == 0 && (size = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0 &&
        (text = malloc((size_t)size + 1)) != NULL) {
        if (fread(text, 1, (size_t)size, f) == (size_t)size) {
            text[size] = '\0';
        } else {
            free(text);
            text = NULL;
        }
    }
    if (f) {
        fclose(f);
    }
    return text;
}

/* The value of attribute `name` inside the XML element that starts at `element` (up to its
 * '>', which attribute values here never contain), into out; 0 when there is none. */
static int xml_attribute(const char *element, const char *name, char *out, size_t size) {
    const char *end = strchr(element, '>');
    char key[64];
    const char *at;
    snprintf(key, sizeof key, " %s=\"", name);
    at = strstr(element, key);
    if (!end || !at || at > end) {
        return 0;
    }
    at += strlen(key);
    end = strchr(at, '"');
    if (!end || (size_t)(end - at) >= size) {
        return 0;
    }
    memcpy(out, at, (size_t)(end - at));
    out[end - at] = '\0';
    return 1;
}

/* The value reference of the variable `name` (any type, scalar or array); exits when none. */
static fmi3ValueReference vr_of(const Fmu *fmu, const char *name) {
    char pattern[96], vr[32];
    const char *at;
    snprintf(pattern, sizeof pattern, " name=\"%s\"", name);
    at = strstr(fmu->xml, pattern);
    if (at) {
        /* Back to the element's '<', then its valueReference. */
        while (at > fmu->xml && *at != '<') {
            at--;
        }
        if (xml_attribute(at, "valueReference", vr, sizeof vr)) {
            return (fmi3ValueReference)strtoul(vr, NULL, 10);
        }
    }
    fprintf(stderr, "%s: no variable `%s` in modelDescription.xml\n", fmu->id, name);
    exit(2);
}

static int has_variable(const Fmu *fmu, const char *name) {
    char pattern[96];
    snprintf(pattern, sizeof pattern, " name=\"%s\"", name);
    return strstr(fmu->xml, pattern) != NULL;
}

static void *symbol(const Fmu *fmu, const char *name) {
    void *p = dlsym(fmu->library, name);
    if (!p) {
        fprintf(stderr, "%s: missing symbol %s\n", fmu->id, name);
        exit(2);
    }
    return p;
}

/* dlsym returns void*; ISO C has no conversion to a function pointer, POSIX guarantees it. */
#define RESOLVE(fmu, name) \
    memcpy(&(fmu)->name, &(void *){symbol((fmu), "fmi3" #name)}, sizeof(void *))

/* FMI3_DIR/<id>/: its modelDescription.xml and binaries/x86_64-linux/<id>.so. */
static void load(Fmu *fmu, const char *root, const char *id) {
    char path[4096];
    const char *description;
    memset(fmu, 0, sizeof *fmu);
    snprintf(fmu->id, sizeof fmu->id, "%s", id);
    snprintf(path, sizeof path, "%s/%s/modelDescription.xml", root, id);
    fmu->xml = read_file(path);
    description = fmu->xml ? strstr(fmu->xml, "<fmiModelDescription") : NULL;
    if (!description || !strstr(fmu->xml, "fmiVersion=\"3.0\"") ||
        !xml_attribute(description, "instantiationToken", fmu->token, sizeof fmu->token)) {
        fprintf(stderr, "%s: not an FMI 3.0 description with an instantiationToken\n", path);
        exit(2);
    }
    snprintf(path, sizeof path, "%s/%s/binaries/x86_64-linux/%s.so", root, id, id);
    /* RTLD_LOCAL: every FMU exports the same names, each must keep its own. */
    fmu->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!fmu->library) {
        fprintf(stderr, "dlopen %s: %s\n", path, dlerror());
        exit(2);
    }
    RESOLVE(fmu, InstantiateCoSimulation);
    RESOLVE(fmu, InstantiateModelExchange);
    RESOLVE(fmu, FreeInstance);
    RESOLVE(fmu, EnterConfigurationMode);
    RESOLVE(fmu, ExitConfigurationMode);
    RESOLVE(fmu, EnterInitializationMode);
    RESOLVE(fmu, ExitInitializationMode);
    RESOLVE(fmu, EnterEventMode);
    RESOLVE(fmu, EnterStepMode);
    RESOLVE(fmu, EnterContinuousTimeMode);
    RESOLVE(fmu, Terminate);
    RESOLVE(fmu, Reset);
    RESOLVE(fmu, GetFloat64);
    RESOLVE(fmu, SetFloat64);
    RESOLVE(fmu, SetUInt64);
    RESOLVE(fmu, SetClock);
    RESOLVE(fmu, UpdateDiscreteStates);
    RESOLVE(fmu, DoStep);
    RESOLVE(fmu, SetTime);
    RESOLVE(fmu, GetNumberOfContinuousStates);
    RESOLVE(fmu, GetContinuousStates);
    RESOLVE(fmu, SetContinuousStates);
    RESOLVE(fmu, GetContinuousStateDerivatives);
    RESOLVE(fmu, CompletedIntegratorStep);
    RESOLVE(fmu, GetFMUState);
    RESOLVE(fmu, SetFMUState);
    RESOLVE(fmu, FreeFMUState);
    RESOLVE(fmu, SerializedFMUStateSize);
    RESOLVE(fmu, SerializeFMUState);
    RESOLVE(fmu, DeserializeFMUState);
    RESOLVE(fmu, GetAdjointDerivative);
}

static void unload(Fmu *fmu) {
    dlclose(fmu->library);
    free(fmu->xml);
}

/* A Co-Simulation instance; eventModeUsed for the clocked FMUs (FMI 3.0.2 §4.2.1). */
static fmi3Instance instantiate(const Fmu *fmu, const char *token, int event_mode, Log *log) {
    return fmu->InstantiateCoSimulation(fmu->id, token, NULL, fmi3False, fmi3False,
                                        event_mode ? fmi3True : fmi3False, fmi3False, NULL, 0,
                                        log, logger, NULL);
}

static int is_clocked(const Fmu *fmu) { return has_variable(fmu, "sample"); }

/* Both through initialisation at t = 0: the plain ones then in Step Mode, a clocked one in
 * Event Mode at its first tick. */
static int initialise(const Fmu *fmu, fmi3Instance c) {
    return fmu->EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK &&
           fmu->ExitInitializationMode(c) == fmi3OK;
}

static int step(const Fmu *fmu, fmi3Instance c, double t, double h) {
    fmi3Boolean event = true, terminate = true, early = true;
    fmi3Float64 last = NAN;
    return fmu->DoStep(c, t, h, fmi3True, &event, &terminate, &early, &last) == fmi3OK && !event &&
           !terminate && !early && last == t + h;
}

/* One tick of a clocked controller in Event Mode: clock on, x and v in, u x_ref e out, its
 * discrete states updated; the next tick must be at t + h. Stays in Event Mode. */
static int tick(const Fmu *fmu, fmi3Instance c, const fmi3ValueReference *in, const double *y,
                const fmi3ValueReference *out, double *u, double t) {
    const fmi3ValueReference clock = vr_of(fmu, "sample");
    const fmi3Clock active = fmi3ClockActive;
    fmi3Boolean update = true, terminate = true, nominals = true, values = true, defined = false;
    fmi3Float64 next = NAN;
    return fmu->SetClock(c, &clock, 1, &active) == fmi3OK &&
           fmu->SetFloat64(c, in, 2, y, 2) == fmi3OK && fmu->GetFloat64(c, out, 3, u, 3) == fmi3OK &&
           fmu->UpdateDiscreteStates(c, &update, &terminate, &nominals, &values, &defined, &next) ==
               fmi3OK &&
           !update && !terminate && defined && fabs(next - (t + STEP)) < 1e-12;
}

/* ---- the native trace ---------------------------------------------------------------------- */

/* The trace's columns this program compares. */
enum { COL_T, COL_X, COL_XD, COL_E, COL_U, COL_Z, COL_W_NORM, COL_SIGMA, COL_M, COL_PHI, COLUMNS };
static const char *const COLUMN_NAMES[COLUMNS] = {"t",      "x",         "xd",    "e",      "u",
                                                  "z",      "W_norm",    "sigma_hat",
                                                  "m_hat",  "phi_hat"};

typedef struct {
    FILE *file;
    int index[COLUMNS];
    int fields;
} Trace;

static int open_trace(Trace *trace, const char *path) {
    char line[4096];
    char *field;
    int i, column = 0;
    trace->file = fopen(path, "r");
    if (!trace->file || !fgets(line, sizeof line, trace->file)) {
        return 0;
    }
    for (i = 0; i < COLUMNS; i++) {
        trace->index[i] = -1;
    }
    for (field = strtok(line, ",\r\n"); field; field = strtok(NULL, ",\r\n"), column++) {
        for (i = 0; i < COLUMNS; i++) {
            if (strcmp(field, COLUMN_NAMES[i]) == 0) {
                trace->index[i] = column;
            }
        }
    }
    trace->fields = column;
    for (i = 0; i < COLUMNS; i++) {
        if (trace->index[i] < 0) {
            return 0;
        }
    }
    return 1;
}

/* The next row's compared columns; 0 at the end. Each value is the shortest decimal that
 * reads back to the same double, so strtod recovers the native loop's bits. */
static int next_row(Trace *trace, double *row) {
    char line[4096];
    double fields[64];
    char *field;
    int n = 0, i;
    if (trace->fields > 64 || !fgets(line, sizeof line, trace->file)) {
        return 0;
    }
    for (field = strtok(line, ",\r\n"); field && n < trace->fields; field = strtok(NULL, ",\r\n")) {
        fields[n++] = strtod(field, NULL);
    }
    if (n != trace->fields) {
        return 0;
    }
    for (i = 0; i < COLUMNS; i++) {
        row[i] = fields[trace->index[i]];
    }
    return 1;
}

/* ---- the closed loops ---------------------------------------------------------------------- */

typedef struct {
    fmi3ValueReference plant_out[3]; /* x, v, z */
    fmi3ValueReference plant_in;     /* u */
    fmi3ValueReference controller_in[2];
    fmi3ValueReference law_out[3]; /* u, x_ref, e */
    fmi3ValueReference estimates[4];
    int has_estimates;
} Wiring;

typedef struct {
    const Fmu *plant_fmu, *controller_fmu;
    fmi3Instance plant, controller;
    Wiring w;
    int clocked;
} Loop;

/* Point k up to the controller's answer: y = x, v, z of the plant at t_k, u = u, x_ref, e of
 * the law at t_k, and (adaptive) the estimates at t_k, read before the inputs are set. */
static int controller_point(const Loop *l, int k, double *y, double *u, double *estimates) {
    double t = k * STEP;
    if (l->w.has_estimates &&
        l->controller_fmu->GetFloat64(l->controller, l->w.estimates, 4, estimates, 4) != fmi3OK) {
        return 0;
    }
    if (l->plant_fmu->GetFloat64(l->plant, l->w.plant_out, 3, y, 3) != fmi3OK) {
        return 0;
    }
    if (l->clocked) {
        return tick(l->controller_fmu, l->controller, l->w.controller_in, y, l->w.law_out, u, t);
    }
    return l->controller_fmu->SetFloat64(l->controller, l->w.controller_in, 2, y, 2) == fmi3OK &&
           step(l->controller_fmu, l->controller, t, STEP) &&
           l->controller_fmu->GetFloat64(l->controller, l->w.law_out, 3, u, 3) == fmi3OK;
}

/* The rest of point k: u on the plant, both stepped to t_{k+1} (a clocked controller leaves
 * Event Mode for the step and re-enters it at the next tick; the plant is stepped first). */
static int plant_point(const Loop *l, int k, const double *u) {
    double t = k * STEP;
    if (l->clocked && l->controller_fmu->EnterStepMode(l->controller) != fmi3OK) {
        return 0;
    }
    if (l->plant_fmu->SetFloat64(l->plant, &l->w.plant_in, 1, u, 1) != fmi3OK ||
        !step(l->plant_fmu, l->plant, t, STEP)) {
        return 0;
    }
    return !l->clocked || (step(l->controller_fmu, l->controller, t, STEP) &&
                           l->controller_fmu->EnterEventMode(l->controller) == fmi3OK);
}

/* An instance's state as fmi3SerializeFMUState writes it. */
typedef struct {
    fmi3Byte *bytes;
    size_t size;
} Saved;

static int save_state(const Fmu *fmu, fmi3Instance c, Saved *saved) {
    fmi3FMUState state = NULL;
    int ok = fmu->GetFMUState(c, &state) == fmi3OK &&
             fmu->SerializedFMUStateSize(c, state, &saved->size) == fmi3OK &&
             (saved->bytes = malloc(saved->size)) != NULL &&
             fmu->SerializeFMUState(c, state, saved->bytes, saved->size) == fmi3OK;
    if (state) {
        ok = fmu->FreeFMUState(c, &state) == fmi3OK && state == NULL && ok;
    }
    return ok;
}

static int restore_state(const Fmu *fmu, fmi3Instance c, const Saved *saved) {
    fmi3FMUState state = NULL;
    int ok = saved->bytes &&
             fmu->DeserializeFMUState(c, saved->bytes, saved->size, &state) == fmi3OK &&
             fmu->SetFMUState(c, state) == fmi3OK;
    if (state) {
        ok = fmu->FreeFMUState(c, &state) == fmi3OK && ok;
    }
    return ok;
}

/* The plant with the controller `controller_fmu` for STEPS steps against the native trace at
 * `native_path`, then the replay from the states serialised at REPLAY_FROM. */
static void closed_loop(const Fmu *plant_fmu, const Fmu *controller_fmu, const char *native_path) {
    Log plant_log = {"plant", 0, 5}, controller_log = {"controller", 0, 5};
    Saved saved[2] = {{NULL, 0}, {NULL, 0}};
    double y[3] = {0}, u[3] = {0}, estimates[4] = {0}, y_end[3], u_end[3];
    double deviation[COLUMNS] = {0};
    char what[256];
    Trace trace;
    Loop l;
    int k, i, rows = 0, completed = 0, compared_columns;

    l.plant_fmu = plant_fmu;
    l.controller_fmu = controller_fmu;
    l.clocked = is_clocked(controller_fmu);
    l.w.plant_out[0] = vr_of(plant_fmu, "x");
    l.w.plant_out[1] = vr_of(plant_fmu, "v");
    l.w.plant_out[2] = vr_of(plant_fmu, "z");
    l.w.plant_in = vr_of(plant_fmu, "u");
    l.w.controller_in[0] = vr_of(controller_fmu, "x");
    l.w.controller_in[1] = vr_of(controller_fmu, "v");
    l.w.law_out[0] = vr_of(controller_fmu, "u");
    l.w.law_out[1] = vr_of(controller_fmu, "x_ref");
    l.w.law_out[2] = vr_of(controller_fmu, "e");
    /* The estimates of the plain adaptive controller, read at t_k as the 2.0 loop reads them. */
    l.w.has_estimates = has_variable(controller_fmu, "W_norm") && !l.clocked;
    if (l.w.has_estimates) {
        l.w.estimates[0] = vr_of(controller_fmu, "W_norm");
        l.w.estimates[1] = vr_of(controller_fmu, "sigma_hat");
        l.w.estimates[2] = vr_of(controller_fmu, "m_hat");
        l.w.estimates[3] = vr_of(controller_fmu, "phi_hat");
    }
    compared_columns = l.w.has_estimates ? COLUMNS : COL_W_NORM;
    if (!open_trace(&trace, native_path)) {
        fprintf(stderr, "cannot read the native trace %s\n", native_path);
        exit(2);
    }
    l.plant = instantiate(plant_fmu, plant_fmu->token, 0, &plant_log);
    l.controller = instantiate(controller_fmu, controller_fmu->token, l.clocked, &controller_log);
    if (!l.plant || !l.controller || !initialise(plant_fmu, l.plant) ||
        !initialise(controller_fmu, l.controller)) {
        fprintf(stderr, "%s + %s: instantiation or initialisation failed\n", plant_fmu->id,
                controller_fmu->id);
        exit(1);
    }
    for (k = 0; k <= STEPS; k++) {
        if (k == REPLAY_FROM) {
            expect(save_state(plant_fmu, l.plant, &saved[0]) &&
                       save_state(controller_fmu, l.controller, &saved[1]),
                   "both instances serialise their FMU states at the replay point");
        }
        if (!controller_point(&l, k, y, u, estimates)) {
            printf("  the controller's part of point %d failed\n", k);
            break;
        }
        if (k % RECORD_EVERY == 0) {
            double fmu[COLUMNS], native[COLUMNS];
            fmu[COL_T] = k * STEP;
            fmu[COL_X] = y[0];
            fmu[COL_Z] = y[2];
            fmu[COL_U] = u[0];
            fmu[COL_XD] = u[1];
            fmu[COL_E] = u[2];
            for (i = 0; i < 4; i++) {
                fmu[COL_W_NORM + i] = estimates[i];
            }
            if (!next_row(&trace, native)) {
                printf("  the native trace ends before t = %g\n", k * STEP);
                break;
            }
            rows++;
            for (i = 0; i < compared_columns; i++) {
                double d = fabs(fmu[i] - native[i]);
                if (!(d <= deviation[i])) {
                    deviation[i] = d; /* NaN sticks and fails below */
                }
            }
        }
        if (k == STEPS) {
            completed = 1;
            break;
        }
        if (!plant_point(&l, k, u)) {
            printf("  the plant's part of point %d failed\n", k);
            break;
        }
    }
    fclose(trace.file);
    snprintf(what, sizeof what, "%s + %s%s: %d steps, %d points compared with %s", plant_fmu->id,
             controller_fmu->id, l.clocked ? " in Event Mode" : "", STEPS, rows, native_path);
    expect(completed && rows == STEPS / RECORD_EVERY + 1, what);
    printf("     x(%g s) = %.17g m, u = %.17g N\n", STEPS * STEP, y[0], u[0]);
    for (i = 0; i < compared_columns; i++) {
        snprintf(what, sizeof what, "  max |FMU - native| of %-9s = %.3e (== 0)", COLUMN_NAMES[i],
                 deviation[i]);
        expect(deviation[i] == 0.0, what);
    }

    /* The replay: both back to REPLAY_FROM from the bytes, the last steps once more. */
    memcpy(y_end, y, sizeof y);
    memcpy(u_end, u, sizeof u);
    if (completed) {
        int ok = restore_state(plant_fmu, l.plant, &saved[0]) &&
                 restore_state(controller_fmu, l.controller, &saved[1]);
        expect(ok, "  both instances deserialise and set the states of the replay point");
        for (k = REPLAY_FROM; ok && k <= STEPS; k++) {
            ok = controller_point(&l, k, y, u, estimates) && (k == STEPS || plant_point(&l, k, u));
        }
        expect(ok && memcmp(y, y_end, sizeof y) == 0 && memcmp(u, u_end, sizeof u) == 0,
               "  the replay ends on the loop's x, v, z, u, x_ref, e, bit for bit");
    }
    free(saved[0].bytes);
    free(saved[1].bytes);
    expect(controller_fmu->Terminate(l.controller) == fmi3OK &&
               plant_fmu->Terminate(l.plant) == fmi3OK,
           "  both instances terminate");
    controller_fmu->FreeInstance(l.controller);
    plant_fmu->FreeInstance(l.plant);
    expect(plant_log.errors == 0 && controller_log.errors == 0, "  no error logged in the loop");
}

/* ---- refusals ------------------------------------------------------------------------------ */

/* A fresh instance of `fmu`, initialised when `initialised`; exits when it cannot be had. */
static fmi3Instance fresh(const Fmu *fmu, Log *log, int initialised) {
    fmi3Instance c = instantiate(fmu, fmu->token, is_clocked(fmu), log);
    if (!c || (initialised && !initialise(fmu, c))) {
        fprintf(stderr, "%s: no instance to refuse calls on\n", fmu->id);
        exit(1);
    }
    log->errors = 0;
    return c;
}

/* `status` is fmi3Error and the instance logged an error for it. */
static void refused(const Fmu *fmu, fmi3Status status, Log *log, const char *call) {
    char what[256];
    snprintf(what, sizeof what, "%s: %s gives fmi3Error and logs why", fmu->id, call);
    expect(status == fmi3Error && log->errors > 0, what);
    log->errors = 0;
}

static void refusals(const Fmu *fmu) {
    Log log = {"refusal", 0, 0};
    const fmi3ValueReference unknown = 987654;
    const fmi3ValueReference output = vr_of(fmu, "x");
    const fmi3ValueReference knowns = 0;
    const double seed = 1.0;
    fmi3Byte garbage[16];
    fmi3FMUState state = NULL;
    fmi3Boolean flags[5];
    double value = 0.0;
    char what[256];
    fmi3Instance c;

    c = instantiate(fmu, "{00000000-0000-0000-0000-000000000000}", is_clocked(fmu), &log);
    snprintf(what, sizeof what, "%s: a wrong instantiationToken gives NULL and logs why", fmu->id);
    expect(c == NULL && log.errors > 0, what);
    log.errors = 0;
    c = instantiate(fmu, fmu->token, !is_clocked(fmu), &log);
    snprintf(what, sizeof what, "%s: eventModeUsed = %s is refused with a logged reason", fmu->id,
             is_clocked(fmu) ? "fmi3False (a clocked FMU)" : "fmi3True (no Event Mode)");
    expect(c == NULL && log.errors > 0, what);
    fmu->FreeInstance(NULL);

    c = fresh(fmu, &log, 0);
    refused(fmu, fmu->DoStep(c, 0.0, STEP, fmi3True, &flags[0], &flags[1], &flags[2], &value), &log,
            "fmi3DoStep before initialisation");
    refused(fmu, fmu->EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), &log,
            "fmi3EnterInitializationMode after an fmi3Error (Terminated)");
    fmu->FreeInstance(c);

    /* The rest each on a fresh initialised instance, so it is the argument that is refused. */
    c = fresh(fmu, &log, 1);
    refused(fmu, fmu->GetFloat64(c, &unknown, 1, &value, 1), &log,
            "fmi3GetFloat64 of an unknown value reference");
    fmu->FreeInstance(c);
    c = fresh(fmu, &log, 1);
    refused(fmu, fmu->GetFloat64(c, &output, 1, NULL, 1), &log, "fmi3GetFloat64 into NULL");
    fmu->FreeInstance(c);
    c = fresh(fmu, &log, 1);
    refused(fmu, fmu->SetFloat64(c, NULL, 1, &value, 1), &log,
            "fmi3SetFloat64 with NULL value references");
    fmu->FreeInstance(c);
    c = fresh(fmu, &log, 1);
    refused(fmu, fmu->GetFMUState(c, NULL), &log, "fmi3GetFMUState into NULL");
    fmu->FreeInstance(c);
    c = fresh(fmu, &log, 1);
    memset(garbage, 0, sizeof garbage);
    refused(fmu, fmu->DeserializeFMUState(c, garbage, sizeof garbage, &state), &log,
            "fmi3DeserializeFMUState of 16 zero bytes");
    expect(state == NULL, "  and writes no state");
    fmu->FreeInstance(c);
    c = fresh(fmu, &log, 1);
    refused(fmu, fmu->GetAdjointDerivative(c, &output, 1, &knowns, 1, &seed, 1, &value, 1), &log,
            "fmi3GetAdjointDerivative (providesAdjointDerivatives=\"false\")");
    fmu->FreeInstance(c);
    if (!is_clocked(fmu)) {
        /* Plain: in Step Mode, where fmi3UpdateDiscreteStates is not allowed. */
        c = fresh(fmu, &log, 1);
        refused(fmu,
                fmu->UpdateDiscreteStates(c, &flags[0], &flags[1], &flags[2], &flags[3], &flags[4],
                                          &value),
                &log, "fmi3UpdateDiscreteStates in Step Mode");
        fmu->FreeInstance(c);
    } else {
        /* Clocked: in Event Mode at the tick at 0, where fmi3DoStep is not allowed. */
        c = fresh(fmu, &log, 1);
        refused(fmu, fmu->DoStep(c, 0.0, STEP, fmi3True, &flags[0], &flags[1], &flags[2], &value),
                &log, "fmi3DoStep in Event Mode");
        fmu->FreeInstance(c);
    }
}

/* ---- life cycles --------------------------------------------------------------------------- */

static int ok_or_count(fmi3Status status, const char *id, const char *what, int cycle) {
    if (status != fmi3OK) {
        printf("FAIL %s cycle %d: %s returned %d\n", id, cycle, what, (int)status);
        failures++;
        return 0;
    }
    return 1;
}
#define OK(call, what) ok_or_count((call), fmu->id, (what), cycle)

/* CYCLE_STEPS steps of a Co-Simulation instance from Step Mode (plain) or Event Mode at the
 * tick at 0 (clocked), with an input set and the Float64 outputs read at each. */
static void cycle_steps(const Fmu *fmu, fmi3Instance c, int cycle) {
    const fmi3ValueReference input = 0; /* u of the plant, x of the controllers */
    const fmi3ValueReference in[2] = {0, 1};
    const fmi3ValueReference outputs[3] = {vr_of(fmu, "x"),
                                           vr_of(fmu, has_variable(fmu, "e") ? "e" : "z"),
                                           vr_of(fmu, "time")};
    double out[3];
    int k;
    for (k = 0; k < CYCLE_STEPS; k++) {
        double t = k * STEP, y[2] = {0.01 * (double)(k % 7), 0.0};
        if (is_clocked(fmu)) {
            const fmi3ValueReference law[3] = {vr_of(fmu, "u"), vr_of(fmu, "x_ref"),
                                               vr_of(fmu, "e")};
            if (!tick(fmu, c, in, y, law, out, t)) {
                printf("FAIL %s cycle %d: the tick at %g\n", fmu->id, cycle, t);
                failures++;
                return;
            }
            OK(fmu->EnterStepMode(c), "fmi3EnterStepMode");
        } else {
            OK(fmu->SetFloat64(c, &input, 1, y, 1), "fmi3SetFloat64");
        }
        if (!step(fmu, c, t, STEP)) {
            printf("FAIL %s cycle %d: fmi3DoStep at %g\n", fmu->id, cycle, t);
            failures++;
        }
        OK(fmu->GetFloat64(c, outputs, 3, out, 3), "fmi3GetFloat64");
        if (is_clocked(fmu)) {
            OK(fmu->EnterEventMode(c), "fmi3EnterEventMode");
        }
    }
}

/* Continuous-Time Mode of the plant's Model Exchange: CYCLE_STEPS explicit Euler steps. */
static void cycle_model_exchange_steps(const Fmu *fmu, fmi3Instance c, int cycle) {
    fmi3Boolean update = true, terminate = true, nominals, values, defined, event = true;
    double next, x[8], dx[8];
    size_t n = 0, i;
    int k;
    OK(fmu->UpdateDiscreteStates(c, &update, &terminate, &nominals, &values, &defined, &next),
       "fmi3UpdateDiscreteStates");
    OK(fmu->EnterContinuousTimeMode(c), "fmi3EnterContinuousTimeMode");
    if (!OK(fmu->GetNumberOfContinuousStates(c, &n), "fmi3GetNumberOfContinuousStates") || n == 0 ||
        n > 8) {
        printf("FAIL %s cycle %d: %zu continuous states\n", fmu->id, cycle, n);
        failures++;
        return;
    }
    for (k = 0; k < CYCLE_STEPS; k++) {
        OK(fmu->GetContinuousStates(c, x, n), "fmi3GetContinuousStates");
        OK(fmu->GetContinuousStateDerivatives(c, dx, n), "fmi3GetContinuousStateDerivatives");
        for (i = 0; i < n; i++) {
            x[i] += STEP * dx[i];
        }
        OK(fmu->SetTime(c, (k + 1) * STEP), "fmi3SetTime");
        OK(fmu->SetContinuousStates(c, x, n), "fmi3SetContinuousStates");
        OK(fmu->CompletedIntegratorStep(c, fmi3True, &event, &terminate),
           "fmi3CompletedIntegratorStep");
    }
}

static fmi3Instance cycle_instantiate(const Fmu *fmu, int model_exchange, Log *log) {
    if (model_exchange) {
        return fmu->InstantiateModelExchange(fmu->id, fmu->token, NULL, fmi3False, fmi3False, log,
                                             logger);
    }
    return instantiate(fmu, fmu->token, is_clocked(fmu), log);
}

/* One life cycle; `rbf_nodes` set in Configuration Mode after the reset when the FMU has it
 * (the weights' array is reallocated at its new size). */
static void cycle_once(const Fmu *fmu, int model_exchange, int cycle) {
    Log log = {NULL, 0, 0};
    fmi3FMUState state = NULL, copy = NULL;
    fmi3Byte *bytes;
    size_t size = 0;
    int half;
    fmi3Instance c;
    log.label = fmu->id;
    log.quota = cycle == 0; /* the first cycle's refusal shows its message */
    c = cycle_instantiate(fmu, model_exchange, &log);
    if (!c) {
        printf("FAIL %s cycle %d: no instance\n", fmu->id, cycle);
        failures++;
        return;
    }
    for (half = 0; half < 2; half++) {
        if (half == 1 && has_variable(fmu, "rbf_nodes") && has_variable(fmu, "W")) {
            const fmi3ValueReference nodes = vr_of(fmu, "rbf_nodes"), w = vr_of(fmu, "W");
            const fmi3UInt64 n = 3 + (fmi3UInt64)(cycle % 5);
            double weights[49];
            OK(fmu->EnterConfigurationMode(c), "fmi3EnterConfigurationMode");
            OK(fmu->SetUInt64(c, &nodes, 1, &n, 1), "fmi3SetUInt64 rbf_nodes");
            OK(fmu->ExitConfigurationMode(c), "fmi3ExitConfigurationMode");
            OK(fmu->EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0),
               "fmi3EnterInitializationMode");
            OK(fmu->GetFloat64(c, &w, 1, weights, (size_t)(n * n)), "fmi3GetFloat64 W");
            OK(fmu->ExitInitializationMode(c), "fmi3ExitInitializationMode");
        } else if (!initialise(fmu, c)) {
            printf("FAIL %s cycle %d: initialisation\n", fmu->id, cycle);
            failures++;
        }
        if (model_exchange) {
            cycle_model_exchange_steps(fmu, c, cycle);
        } else {
            cycle_steps(fmu, c, cycle);
        }
        if (half == 1) {
            OK(fmu->SetFMUState(c, state), "fmi3SetFMUState after the reset");
            break;
        }
        OK(fmu->GetFMUState(c, &state), "fmi3GetFMUState");
        /* Overwriting a state in place must free nothing twice and leak nothing. */
        OK(fmu->GetFMUState(c, &state), "fmi3GetFMUState in place");
        OK(fmu->SerializedFMUStateSize(c, state, &size), "fmi3SerializedFMUStateSize");
        bytes = malloc(size);
        if (!bytes) {
            exit(2);
        }
        OK(fmu->SerializeFMUState(c, state, bytes, size), "fmi3SerializeFMUState");
        OK(fmu->DeserializeFMUState(c, bytes, size, &copy), "fmi3DeserializeFMUState");
        OK(fmu->SetFMUState(c, copy), "fmi3SetFMUState");
        OK(fmu->FreeFMUState(c, &copy), "fmi3FreeFMUState");
        /* A truncated copy is refused, writes nothing and leaks nothing; the error leaves the
         * instance Terminated, from where fmi3Reset starts again. */
        if (fmu->DeserializeFMUState(c, bytes, size / 2, &copy) != fmi3Error || copy != NULL) {
            printf("FAIL %s cycle %d: a truncated state was accepted\n", fmu->id, cycle);
            failures++;
        }
        free(bytes);
        OK(fmu->Reset(c), "fmi3Reset");
    }
    OK(fmu->Terminate(c), "fmi3Terminate");
    /* One state is left while the instance lives; the importer still owns it and frees it. */
    OK(fmu->FreeFMUState(c, &state), "fmi3FreeFMUState");
    fmu->FreeInstance(c);
    if (log.errors != 1) {
        printf("FAIL %s cycle %d: %d errors logged, the truncated state's only expected\n",
               fmu->id, cycle, log.errors);
        failures++;
    }
}

/* ---- main ---------------------------------------------------------------------------------- */

enum { PLANT, ADAPTIVE, PID, LOOP, ADAPTIVE_CLOCKED, PID_CLOCKED, FMUS };
static const char *const IDENTIFIERS[FMUS] = {
    "HddPlant",       "HddAdaptiveController",        "HddPidController",
    "HddServoLoop",   "HddAdaptiveControllerClocked", "HddPidControllerClocked"};

int main(int argc, char **argv) {
    Fmu fmus[FMUS];
    int cycles, i, k;
    if (argc != 5 || (cycles = atoi(argv[1])) < 1) {
        fprintf(stderr, "usage: %s CYCLES FMI3_DIR NATIVE_ADAPTIVE_CSV NATIVE_PID_CSV\n", argv[0]);
        return 2;
    }
    for (i = 0; i < FMUS; i++) {
        load(&fmus[i], argv[2], IDENTIFIERS[i]);
    }
    closed_loop(&fmus[PLANT], &fmus[ADAPTIVE], argv[3]);
    closed_loop(&fmus[PLANT], &fmus[PID], argv[4]);
    closed_loop(&fmus[PLANT], &fmus[ADAPTIVE_CLOCKED], argv[3]);
    closed_loop(&fmus[PLANT], &fmus[PID_CLOCKED], argv[4]);
    for (i = 0; i < FMUS; i++) {
        refusals(&fmus[i]);
    }
    for (i = 0; i <= FMUS; i++) {
        /* The last round: the plant again, through Model Exchange. */
        const Fmu *fmu = &fmus[i < FMUS ? i : PLANT];
        int before = failures;
        for (k = 0; k < cycles && failures == before; k++) {
            cycle_once(fmu, i == FMUS, k);
        }
        printf("%s %s%s: %d life cycles of 2 x %d steps\n", failures == before ? "ok  " : "FAIL",
               fmu->id, i == FMUS ? " (Model Exchange)" : "", k, CYCLE_STEPS);
    }
    for (i = 0; i < FMUS; i++) {
        unload(&fmus[i]);
    }
    printf("fmi3_master: %s\n", failures ? "FAILED" : "passed");
    return failures ? 1 : 0;
}
