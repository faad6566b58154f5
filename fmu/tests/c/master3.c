/* A minimal FMI 3.0 co-simulation master for mintime's FMUs, in portable C:
 * the FMI 3.0 counterpart of master.c. It loads an unzipped FMU's binary for
 * the platform it was compiled for (binaries/x86_64-linux/<id>.so with
 * dlopen, binaries/x86_64-windows/<id>.dll with LoadLibrary), reads the
 * instantiationToken and the value references from its modelDescription.xml,
 * and drives it through the FMI 3.0 functions only. Built natively and with
 * mingw-w64, the Windows build run under wine on the Windows DLLs, the two
 * outputs agree bit for bit (and, without GRID, with master.c's on the FMI
 * 2.0 FMUs).
 *
 *   master3 optimal PLANT_DIR [NAME=VALUE...] INTERVAL...
 *       runs the signed schedule on the plant (its parameters NAME set),
 *       stepping to every switching instant; prints the final time and
 *       state (%a).
 *   master3 learn PLANT_DIR LEARNER_DIR paper|exact TRIALS [NAME=VALUE...] [GRID]
 *       the learning loop of fmu/README.md ("The master's protocol") on the
 *       plant with its parameters NAME set, one line per trial; exit status
 *       0 when it converged. Without GRID it
 *       steps to min(next_sample_time, next_switch_time), as master.c does;
 *       with GRID (> 0) it steps on the fixed grid k*GRID, the learner
 *       instantiated with earlyReturnAllowed and eventModeUsed: the learner
 *       steps first and returns early at its switching and sample instants,
 *       the plant follows to the learner's lastSuccessfulTime, and the
 *       measurement at an event is set in event mode.
 *
 * Any model's FMUs (the size of theta is the learner's <Dimension>); the
 * resourcePath passed to fmi3InstantiateCoSimulation is the FMU's resources
 * folder (a model file's FMUs carry the file there).
 *
 * Exit status: 0 success, 1 a failed FMI call or no convergence, 2 usage.
 */
#include "fmi3Functions.h"

#define MASTER_NAME "master3"
#include "master_common.h"

/* The instance environment is the instance's name (a string literal). */
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    if (status != fmi3OK) fprintf(stderr, "[%s %s %d] %s\n", (const char *)env, category, (int)status, message);
}

typedef struct {
    char *xml;
    const char *vars, *vars_end; /* <ModelVariables> ... </ModelVariables> */
    char identifier[128];
    char token[128];
    library lib;
    fmi3Instance c;
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter_initialization;
    fmi3ExitInitializationModeTYPE *exit_initialization;
    fmi3EnterEventModeTYPE *enter_event_mode;
    fmi3UpdateDiscreteStatesTYPE *update_discrete_states;
    fmi3EnterStepModeTYPE *enter_step_mode;
    fmi3TerminateTYPE *terminate;
    fmi3ResetTYPE *reset;
    fmi3GetFloat64TYPE *get_float64;
    fmi3SetFloat64TYPE *set_float64;
    fmi3GetInt32TYPE *get_int32;
    fmi3SetInt32TYPE *set_int32;
    fmi3GetBooleanTYPE *get_boolean;
    fmi3DoStepTYPE *do_step;
} fmu;

/* Whether the tag at `tag` (its '<') has attribute `attr`. */
static int has(const char *tag, const char *attr) {
    const char *end = strchr(tag, '>'), *p = strstr(tag, attr);
    return p && end && p < end;
}

/* A variable is an element of <ModelVariables> (<Float64 ...>, <Int32 ...>,
 * ...) with a name and a valueReference (<Dimension> has no name, <Alias> no
 * valueReference). */
static int is_variable(const char *tag) {
    return tag[1] != '/' && has(tag, " name=\"") && has(tag, " valueReference=\"");
}

static fmi3ValueReference vr(const fmu *f, const char *name) {
    char key[160];
    snprintf(key, sizeof key, " name=\"%s\"", name);
    for (const char *p = strstr(f->vars, key); p && p < f->vars_end; p = strstr(p + 1, key)) {
        const char *tag = p;
        while (tag > f->vars && *tag != '<') tag--;
        if (!is_variable(tag)) continue;
        char v[32];
        attribute(tag, "valueReference", v, sizeof v);
        return (fmi3ValueReference)strtoul(v, NULL, 10);
    }
    fail("%s has no variable %s", f->identifier, name);
    return 0;
}

/* The names of the variables of causality `causality`, in order. */
static size_t names_of(const fmu *f, const char *causality, char names[][64], size_t max) {
    size_t n = 0;
    char want[64];
    snprintf(want, sizeof want, " causality=\"%s\"", causality);
    for (const char *p = strchr(f->vars, '<'); p && p < f->vars_end; p = strchr(p + 1, '<')) {
        if (!is_variable(p) || !has(p, want)) continue;
        if (n == max) fail("%s: more than %zu %s variables", f->identifier, max, causality);
        attribute(p, "name", names[n], 64);
        n++;
    }
    return n;
}

/* The number of elements of the array variable `name` (its <Dimension
 * start="N"/>; 1 for a scalar). */
static size_t elements(const fmu *f, const char *name) {
    char key[96];
    snprintf(key, sizeof key, " name=\"%s\" ", name);
    const char *p = strstr(f->vars, key);
    if (!p || p > f->vars_end) fail("%s has no variable %s", f->identifier, name);
    const char *end = strchr(p, '>');
    if (!end || end[-1] == '/') return 1;
    const char *dim = strstr(end, "<Dimension ");
    const char *close = strstr(end, "</");
    if (!dim || (close && dim > close)) return 1;
    char v[32];
    attribute(dim, "start", v, sizeof v);
    return (size_t)strtoul(v, NULL, 10);
}

#define BIND(field, function) f.field = (function##TYPE *)must(f.lib, #function)

/* `events`: instantiate with eventModeUsed and earlyReturnAllowed. */
static fmu load(const char *dir, const char *instance, int events) {
    fmu f;
    memset(&f, 0, sizeof f);
    char path[1024];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    f.xml = read_file(path);
    const char *root = strstr(f.xml, "<fmiModelDescription");
    const char *cs = strstr(f.xml, "<CoSimulation");
    f.vars = strstr(f.xml, "<ModelVariables>");
    f.vars_end = f.vars ? strstr(f.vars, "</ModelVariables>") : NULL;
    if (!root || !cs || !f.vars_end || !strstr(root, " fmiVersion=\"3.0\""))
        fail("%s is not an FMI 3.0 co-simulation description", path);
    attribute(root, "instantiationToken", f.token, sizeof f.token);
    attribute(cs, "modelIdentifier", f.identifier, sizeof f.identifier);
    snprintf(path, sizeof path, "%s/binaries/" PLATFORM_FMI3 "/%s." EXTENSION, dir, f.identifier);
    f.lib = open_library(path);
    if (!f.lib) fail("cannot load %s", path);
    BIND(instantiate, fmi3InstantiateCoSimulation);
    BIND(free_instance, fmi3FreeInstance);
    BIND(enter_initialization, fmi3EnterInitializationMode);
    BIND(exit_initialization, fmi3ExitInitializationMode);
    BIND(enter_event_mode, fmi3EnterEventMode);
    BIND(update_discrete_states, fmi3UpdateDiscreteStates);
    BIND(enter_step_mode, fmi3EnterStepMode);
    BIND(terminate, fmi3Terminate);
    BIND(reset, fmi3Reset);
    BIND(get_float64, fmi3GetFloat64);
    BIND(set_float64, fmi3SetFloat64);
    BIND(get_int32, fmi3GetInt32);
    BIND(set_int32, fmi3SetInt32);
    BIND(get_boolean, fmi3GetBoolean);
    BIND(do_step, fmi3DoStep);
    char resources[4200];
    resource_location(dir, 0, resources, sizeof resources);
    f.c = f.instantiate(instance, f.token, resources, fmi3False, fmi3False, events ? fmi3True : fmi3False,
                        events ? fmi3True : fmi3False, NULL, 0, (fmi3InstanceEnvironment)instance, logger, NULL);
    if (!f.c) fail("fmi3InstantiateCoSimulation of %s refused", f.identifier);
    return f;
}

static void ok(fmi3Status s, const char *what) {
    if (s != fmi3OK) fail("%s returned status %d", what, (int)s);
}

/* Float64 variables: scalars (n = 1) and arrays of n elements. */
static void setn(fmu *f, const char *name, const double *v, size_t n) {
    fmi3ValueReference r = vr(f, name);
    ok(f->set_float64(f->c, &r, 1, v, n), name);
}

static void getn(fmu *f, const char *name, double *v, size_t n) {
    fmi3ValueReference r = vr(f, name);
    ok(f->get_float64(f->c, &r, 1, v, n), name);
}

static void set1(fmu *f, const char *name, double v) { setn(f, name, &v, 1); }

static double get1(fmu *f, const char *name) {
    double v;
    getn(f, name, &v, 1);
    return v;
}

static int geti(fmu *f, const char *name) {
    fmi3ValueReference r = vr(f, name);
    fmi3Int32 v;
    ok(f->get_int32(f->c, &r, 1, &v, 1), name);
    return v;
}

static void seti(fmu *f, const char *name, int v) {
    fmi3ValueReference r = vr(f, name);
    fmi3Int32 x = v;
    ok(f->set_int32(f->c, &r, 1, &x, 1), name);
}

static int getb(fmu *f, const char *name) {
    fmi3ValueReference r = vr(f, name);
    fmi3Boolean v;
    ok(f->get_boolean(f->c, &r, 1, &v, 1), name);
    return v != fmi3False;
}

static void initialize(fmu *f) {
    ok(f->enter_initialization(f->c, fmi3False, 0.0, 0.0, fmi3False, 0.0), "fmi3EnterInitializationMode");
    ok(f->exit_initialization(f->c), "fmi3ExitInitializationMode");
}

/* In event mode: update the discrete states until settled, then step mode. */
static void settle(fmu *f) {
    fmi3Boolean again = fmi3True, terminate, nominals, values, defined;
    fmi3Float64 next;
    for (int pass = 0; again; pass++) {
        if (pass == 100) fail("%s: the discrete states do not settle", f->identifier);
        ok(f->update_discrete_states(f->c, &again, &terminate, &nominals, &values, &defined, &next),
           "fmi3UpdateDiscreteStates");
        if (terminate) fail("%s: fmi3UpdateDiscreteStates asks to terminate", f->identifier);
    }
    ok(f->enter_step_mode(f->c), "fmi3EnterStepMode");
}

/* fmi3DoStep from t over h; returns eventHandlingNeeded, *last the
 * lastSuccessfulTime (NULL: not wanted). */
static int step(fmu *f, double t, double h, double *last, const char *what) {
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Float64 reached = t + h;
    ok(f->do_step(f->c, t, h, fmi3True, &event, &terminate, &early, &reached), what);
    if (terminate) fail("%s: terminateSimulation at t = %g", what, reached);
    if (last) *last = reached;
    return event != fmi3False;
}

static void set_params(fmu *f, const param *params, size_t n) {
    for (size_t i = 0; i < n; i++) set1(f, params[i].name, params[i].value);
}

static int optimal(int argc, char **argv) {
    if (argc < 4) return 2;
    param params[MAX_PARAMS];
    char *intervals[CAPACITY];
    size_t n_params, n_intervals;
    split_args(argc, argv, 3, params, &n_params, intervals, &n_intervals, CAPACITY);
    if (n_intervals == 0) return 2;
    fmu plant = load(argv[2], "plant", 0);
    set_params(&plant, params, n_params);
    initialize(&plant);
    char states[MAX_STATES][64];
    size_t n = names_of(&plant, "output", states, MAX_STATES);
    double u_max = get1(&plant, "u_max"), t = 0.0;
    for (size_t k = 0; k < n_intervals; k++) {
        double d = atof(intervals[k]);
        set1(&plant, "u", d > 0 ? u_max : -u_max);
        step(&plant, t, fabs(d), NULL, "fmi3DoStep");
        t += fabs(d);
    }
    printf("tf %a\n", t);
    for (size_t i = 0; i < n; i++) printf("%s %a\n", states[i], get1(&plant, states[i]));
    ok(plant.terminate(plant.c), "fmi3Terminate");
    plant.free_instance(plant.c);
    return 0;
}

/* The measurement: the plant's outputs into the learner's inputs. */
static void measure(fmu *plant, fmu *learner, char states[][64], size_t n) {
    for (size_t i = 0; i < n; i++) set1(learner, states[i], get1(plant, states[i]));
}

static int learn(int argc, char **argv) {
    if (argc < 6) return 2;
    param params[MAX_PARAMS];
    char *rest[1];
    size_t n_params, n_rest;
    split_args(argc, argv, 6, params, &n_params, rest, &n_rest, 1);
    double grid = n_rest == 1 ? atof(rest[0]) : 0.0;
    if (n_rest == 1 && !(grid > 0.0 && isfinite(grid))) return 2;
    int events = grid > 0.0;
    int kind = strcmp(argv[4], "exact") == 0 ? 1 : strcmp(argv[4], "paper") == 0 ? 0 : -1;
    int trials = atoi(argv[5]);
    if (kind < 0 || trials <= 0) return 2;
    fmu plant = load(argv[2], "plant", 0);
    fmu learner = load(argv[3], "learner", events);
    char states[MAX_STATES][64];
    size_t n = names_of(&plant, "output", states, MAX_STATES);
    size_t n_theta = elements(&learner, "theta");
    if (n_theta > MAX_THETA) fail("%s: %zu theta elements, at most %d", learner.identifier, n_theta, MAX_THETA);
    double schedule[CAPACITY], theta[MAX_THETA];
    int n_intervals = 0, trial = 0, estimates = 0, carried = 0;
    for (int c = 0; c < trials; c++) {
        if (c > 0) {
            ok(plant.reset(plant.c), "fmi3Reset");
            ok(learner.reset(learner.c), "fmi3Reset");
        }
        set_params(&plant, params, n_params);
        seti(&learner, "learner", kind);
        seti(&learner, "trial", trial);
        seti(&learner, "estimates", estimates);
        set1(&learner, "sample_period", 0.01);
        if (carried) {
            setn(&learner, "schedule", schedule, CAPACITY);
            seti(&learner, "n_intervals", n_intervals);
            setn(&learner, "theta", theta, n_theta);
        }
        initialize(&plant);
        initialize(&learner);
        double t = 0.0;
        long k = 1;
        int event = events; /* with eventModeUsed, initialization ends in event mode */
        for (;;) {
            measure(&plant, &learner, states, n);
            if (event) settle(&learner);
            if (getb(&learner, "trial_done")) break;
            set1(&plant, "u", get1(&learner, "u"));
            double next, last;
            if (events) {
                while ((double)k * grid <= t) k++;
                next = (double)k * grid;
            } else {
                next = fmin(get1(&learner, "next_sample_time"), get1(&learner, "next_switch_time"));
            }
            event = step(&learner, t, next - t, &last, "fmi3DoStep (learner)");
            if (!events) last = next;
            if (!(last > t)) fail("trial %d: the learner's step from t = %a ended at %a", c, t, last);
            step(&plant, t, last - t, NULL, "fmi3DoStep (plant)");
            t = last;
            if (event) ok(learner.enter_event_mode(learner.c), "fmi3EnterEventMode");
        }
        int status = geti(&learner, "status"), converged = getb(&learner, "converged");
        double next_tf = get1(&learner, "next_tf");
        printf("trial %d tf %a terminal_error %a status %d next_tf %a\n", c, get1(&learner, "tf"),
               get1(&learner, "terminal_error"), status, next_tf);
        getn(&learner, "next_schedule", schedule, CAPACITY);
        getn(&learner, "next_theta", theta, n_theta);
        n_intervals = geti(&learner, "next_n_intervals");
        trial = geti(&learner, "next_trial");
        estimates = geti(&learner, "next_estimates");
        carried = 1;
        ok(plant.terminate(plant.c), "fmi3Terminate");
        ok(learner.terminate(learner.c), "fmi3Terminate");
        if (status < 0) fail("trial %d: status %d", c, status);
        if (converged) {
            printf("converged after %d trials: learned tf %a (%.17g s)\n", c + 1, next_tf, next_tf);
            plant.free_instance(plant.c);
            learner.free_instance(learner.c);
            return 0;
        }
    }
    printf("not converged after %d trials\n", trials);
    return 1;
}

int main(int argc, char **argv) {
    int rc = 2;
    if (argc > 1 && strcmp(argv[1], "optimal") == 0) rc = optimal(argc, argv);
    if (argc > 1 && strcmp(argv[1], "learn") == 0) rc = learn(argc, argv);
    if (rc == 2)
        fprintf(stderr,
                "usage: master3 optimal PLANT_DIR M1 M2 INTERVAL...\n"
                "       master3 learn PLANT_DIR LEARNER_DIR paper|exact TRIALS M1 M2 [GRID]\n");
    return rc;
}
