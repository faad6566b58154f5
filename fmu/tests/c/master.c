/* A minimal FMI 2.0 co-simulation master for mintime's FMUs, in portable C:
 * it loads an unzipped FMU's binary for the platform it was compiled for
 * (binaries/linux64/<id>.so with dlopen, binaries/win64/<id>.dll with
 * LoadLibrary), reads the GUID and the value references from its
 * modelDescription.xml, and drives it through the FMI 2.0 functions only.
 * fmu/test.sh builds it natively and with mingw-w64, runs the Windows build
 * under wine on the Windows DLLs, and compares the two outputs bit for bit.
 *
 *   master optimal PLANT_DIR [NAME=VALUE...] INTERVAL...
 *       runs the signed schedule on the plant (its parameters NAME set),
 *       stepping to every switching instant; prints the final time and
 *       state (%a).
 *   master learn PLANT_DIR LEARNER_DIR paper|exact TRIALS [NAME=VALUE...]
 *       the learning loop of fmu/README.md ("The master's protocol") on the
 *       plant with its parameters NAME set, one line per trial; exit status
 *       0 when it converged.
 *
 * Any model's FMUs (the identified parameters theta[] are counted in the
 * learner's description); the resource location passed to fmi2Instantiate
 * is the FMU's resources folder as a file: URI (a model file's FMUs carry
 * the file there).
 *
 * Exit status: 0 success, 1 a failed FMI call or no convergence, 2 usage.
 */
#include "fmi2Functions.h"

#define MASTER_NAME "master"
#include "master_common.h"

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    if (status != fmi2OK) fprintf(stderr, "[%s %s %d] %s\n", instance, category, (int)status, message);
}

typedef struct {
    char *xml;
    char identifier[128];
    char guid[128];
    library lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2DoStepTYPE *do_step;
} fmu;

static fmi2ValueReference vr(const fmu *f, const char *name) {
    char key[160];
    snprintf(key, sizeof key, "<ScalarVariable name=\"%s\" ", name);
    const char *p = strstr(f->xml, key);
    if (!p) fail("%s has no variable %s", f->identifier, name);
    char v[32];
    attribute(p, "valueReference", v, sizeof v);
    return (fmi2ValueReference)strtoul(v, NULL, 10);
}

/* The names of the variables of causality `causality`, in order. */
static size_t names_of(const fmu *f, const char *causality, char names[][64], size_t max) {
    size_t n = 0;
    char want[64];
    snprintf(want, sizeof want, "causality=\"%s\"", causality);
    for (const char *p = strstr(f->xml, "<ScalarVariable "); p; p = strstr(p + 1, "<ScalarVariable ")) {
        const char *end = strchr(p, '>');
        const char *c = strstr(p, want);
        if (!c || !end || c > end) continue;
        if (n == max) fail("%s: more than %zu %s variables", f->identifier, max, causality);
        attribute(p, "name", names[n], 64);
        n++;
    }
    return n;
}

/* The number of scalar variables named PREFIX[i] (the elements of an array). */
static size_t elements(const fmu *f, const char *prefix) {
    char key[96];
    snprintf(key, sizeof key, "<ScalarVariable name=\"%s[", prefix);
    size_t n = 0;
    for (const char *p = strstr(f->xml, key); p; p = strstr(p + 1, key)) n++;
    return n;
}

static fmu load(const char *dir, const char *instance) {
    fmu f;
    memset(&f, 0, sizeof f);
    char path[1024];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    f.xml = read_file(path);
    const char *root = strstr(f.xml, "<fmiModelDescription");
    const char *cs = strstr(f.xml, "<CoSimulation");
    if (!root || !cs) fail("%s is not an FMI 2.0 co-simulation description", path);
    attribute(root, "guid", f.guid, sizeof f.guid);
    attribute(cs, "modelIdentifier", f.identifier, sizeof f.identifier);
    snprintf(path, sizeof path, "%s/binaries/" PLATFORM_FMI2 "/%s." EXTENSION, dir, f.identifier);
    f.lib = open_library(path);
    if (!f.lib) fail("cannot load %s", path);
    f.instantiate = (fmi2InstantiateTYPE *)must(f.lib, "fmi2Instantiate");
    f.free_instance = (fmi2FreeInstanceTYPE *)must(f.lib, "fmi2FreeInstance");
    f.setup_experiment = (fmi2SetupExperimentTYPE *)must(f.lib, "fmi2SetupExperiment");
    f.enter_initialization = (fmi2EnterInitializationModeTYPE *)must(f.lib, "fmi2EnterInitializationMode");
    f.exit_initialization = (fmi2ExitInitializationModeTYPE *)must(f.lib, "fmi2ExitInitializationMode");
    f.terminate = (fmi2TerminateTYPE *)must(f.lib, "fmi2Terminate");
    f.reset = (fmi2ResetTYPE *)must(f.lib, "fmi2Reset");
    f.get_real = (fmi2GetRealTYPE *)must(f.lib, "fmi2GetReal");
    f.set_real = (fmi2SetRealTYPE *)must(f.lib, "fmi2SetReal");
    f.get_integer = (fmi2GetIntegerTYPE *)must(f.lib, "fmi2GetInteger");
    f.set_integer = (fmi2SetIntegerTYPE *)must(f.lib, "fmi2SetInteger");
    f.get_boolean = (fmi2GetBooleanTYPE *)must(f.lib, "fmi2GetBoolean");
    f.do_step = (fmi2DoStepTYPE *)must(f.lib, "fmi2DoStep");
    static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    char resources[8192];
    resource_location(dir, 1, resources, sizeof resources);
    f.c = f.instantiate(instance, fmi2CoSimulation, f.guid, resources, &callbacks, fmi2False, fmi2False);
    if (!f.c) fail("fmi2Instantiate of %s refused", f.identifier);
    return f;
}

static void ok(fmi2Status s, const char *what) {
    if (s != fmi2OK) fail("%s returned status %d", what, (int)s);
}

static void set1(fmu *f, const char *name, double v) {
    fmi2ValueReference r = vr(f, name);
    ok(f->set_real(f->c, &r, 1, &v), name);
}

static double get1(fmu *f, const char *name) {
    fmi2ValueReference r = vr(f, name);
    double v;
    ok(f->get_real(f->c, &r, 1, &v), name);
    return v;
}

static int geti(fmu *f, const char *name) {
    fmi2ValueReference r = vr(f, name);
    fmi2Integer v;
    ok(f->get_integer(f->c, &r, 1, &v), name);
    return v;
}

static void seti(fmu *f, const char *name, int v) {
    fmi2ValueReference r = vr(f, name);
    fmi2Integer x = v;
    ok(f->set_integer(f->c, &r, 1, &x), name);
}

static int getb(fmu *f, const char *name) {
    fmi2ValueReference r = vr(f, name);
    fmi2Boolean v;
    ok(f->get_boolean(f->c, &r, 1, &v), name);
    return v != fmi2False;
}

static void start(fmu *f) {
    ok(f->setup_experiment(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
}

static void initialize(fmu *f) {
    ok(f->enter_initialization(f->c), "fmi2EnterInitializationMode");
    ok(f->exit_initialization(f->c), "fmi2ExitInitializationMode");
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
    fmu plant = load(argv[2], "plant");
    start(&plant);
    set_params(&plant, params, n_params);
    initialize(&plant);
    char states[MAX_STATES][64];
    size_t n = names_of(&plant, "output", states, MAX_STATES);
    double u_max = get1(&plant, "u_max"), t = 0.0;
    for (size_t k = 0; k < n_intervals; k++) {
        double d = atof(intervals[k]);
        set1(&plant, "u", d > 0 ? u_max : -u_max);
        ok(plant.do_step(plant.c, t, fabs(d), fmi2True), "fmi2DoStep");
        t += fabs(d);
    }
    printf("tf %a\n", t);
    for (size_t i = 0; i < n; i++) printf("%s %a\n", states[i], get1(&plant, states[i]));
    ok(plant.terminate(plant.c), "fmi2Terminate");
    plant.free_instance(plant.c);
    return 0;
}

static int learn(int argc, char **argv) {
    if (argc < 6) return 2;
    param params[MAX_PARAMS];
    char *rest[1];
    size_t n_params, n_rest;
    split_args(argc, argv, 6, params, &n_params, rest, &n_rest, 0);
    fmu plant = load(argv[2], "plant");
    fmu learner = load(argv[3], "learner");
    int kind = strcmp(argv[4], "exact") == 0 ? 1 : strcmp(argv[4], "paper") == 0 ? 0 : -1;
    int trials = atoi(argv[5]);
    if (kind < 0 || trials <= 0) return 2;
    char states[MAX_STATES][64], name[64];
    size_t n = names_of(&plant, "output", states, MAX_STATES);
    size_t n_theta = elements(&learner, "theta");
    if (n_theta > MAX_THETA) fail("%s: %zu theta[] elements, at most %d", learner.identifier, n_theta, MAX_THETA);
    double schedule[CAPACITY], theta[MAX_THETA];
    int n_intervals = 0, trial = 0, estimates = 0, carried = 0;
    for (int c = 0; c < trials; c++) {
        if (c > 0) {
            ok(plant.reset(plant.c), "fmi2Reset");
            ok(learner.reset(learner.c), "fmi2Reset");
        }
        start(&plant);
        start(&learner);
        set_params(&plant, params, n_params);
        seti(&learner, "learner", kind);
        seti(&learner, "trial", trial);
        seti(&learner, "estimates", estimates);
        set1(&learner, "sample_period", 0.01);
        if (carried) {
            for (int i = 0; i < CAPACITY; i++) {
                snprintf(name, sizeof name, "schedule[%d]", i);
                set1(&learner, name, schedule[i]);
            }
            seti(&learner, "n_intervals", n_intervals);
            for (size_t i = 0; i < n_theta; i++) {
                snprintf(name, sizeof name, "theta[%zu]", i);
                set1(&learner, name, theta[i]);
            }
        }
        initialize(&plant);
        initialize(&learner);
        double t = 0.0;
        for (;;) {
            for (size_t i = 0; i < n; i++) set1(&learner, states[i], get1(&plant, states[i]));
            if (getb(&learner, "trial_done")) break;
            set1(&plant, "u", get1(&learner, "u"));
            double next = fmin(get1(&learner, "next_sample_time"), get1(&learner, "next_switch_time"));
            ok(learner.do_step(learner.c, t, next - t, fmi2True), "fmi2DoStep (learner)");
            ok(plant.do_step(plant.c, t, next - t, fmi2True), "fmi2DoStep (plant)");
            t = next;
        }
        int status = geti(&learner, "status"), converged = getb(&learner, "converged");
        double next_tf = get1(&learner, "next_tf");
        printf("trial %d tf %a terminal_error %a status %d next_tf %a\n", c, get1(&learner, "tf"),
               get1(&learner, "terminal_error"), status, next_tf);
        for (int i = 0; i < CAPACITY; i++) {
            snprintf(name, sizeof name, "next_schedule[%d]", i);
            schedule[i] = get1(&learner, name);
        }
        for (size_t i = 0; i < n_theta; i++) {
            snprintf(name, sizeof name, "next_theta[%zu]", i);
            theta[i] = get1(&learner, name);
        }
        n_intervals = geti(&learner, "next_n_intervals");
        trial = geti(&learner, "next_trial");
        estimates = geti(&learner, "next_estimates");
        carried = 1;
        ok(plant.terminate(plant.c), "fmi2Terminate");
        ok(learner.terminate(learner.c), "fmi2Terminate");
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
                "usage: master optimal PLANT_DIR M1 M2 INTERVAL...\n"
                "       master learn PLANT_DIR LEARNER_DIR paper|exact TRIALS M1 M2\n");
    return rc;
}
