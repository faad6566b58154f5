/*
 * error_paths: every way into the ABI that must fail, fails with the right
 * status, leaves out-parameters alone, and leaves the handles usable.
 * Run under valgrind by ffi/tests/c_programs.rs. Prints "N passed, 0 failed".
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "mintime.h"

static int passed = 0, failed = 0;

#define EXPECT(cond)                                                       \
    do {                                                                   \
        if (cond) {                                                        \
            passed++;                                                      \
        } else {                                                           \
            failed++;                                                      \
            fprintf(stderr, "error_paths.c:%d: FAILED: %s\n", __LINE__, #cond); \
        }                                                                  \
    } while (0)

#define EXPECT_STATUS(call, expected)                                                        \
    do {                                                                                     \
        mintime_status got_ = (call);                                                        \
        if (got_ == (expected)) {                                                            \
            passed++;                                                                        \
        } else {                                                                             \
            failed++;                                                                        \
            fprintf(stderr, "error_paths.c:%d: FAILED: %s returned %s, expected %s\n", __LINE__, #call, \
                    mintime_status_name(got_), mintime_status_name(expected));               \
        }                                                                                    \
    } while (0)

/* The last error message contains `needle`. */
static int last_error_has(const char *needle) {
    char buf[512];
    size_t len = 0;
    if (mintime_last_error(buf, sizeof buf, &len) != MINTIME_STATUS_OK) return 0;
    return strstr(buf, needle) != NULL;
}

/* A double integrator whose callbacks misbehave on request. */
enum { OK_MODE = 0, DRIFT_FAILS = 1, DRIFT_FORGETS = 2, JACOBIAN_FAILS = 3 };
typedef struct {
    int mode;
} plant_data;

static int drift(void *user, const double *x, double *xdot) {
    plant_data *p = (plant_data *)user;
    if (p->mode == DRIFT_FAILS) return 7;
    if (p->mode == DRIFT_FORGETS) return 0;
    xdot[0] = x[1];
    xdot[1] = 0.0;
    return 0;
}

static int input_matrix(void *user, const double *x, double *g) {
    (void)user;
    (void)x;
    g[0] = 0.0;
    g[1] = 1.0;
    return 0;
}

static int jacobian(void *user, const double *x, const double *u, double *jac) {
    plant_data *p = (plant_data *)user;
    (void)x;
    (void)u;
    if (p->mode == JACOBIAN_FAILS) return -3;
    jac[0] = 0.0;
    jac[1] = 1.0;
    jac[2] = 0.0;
    jac[3] = 0.0;
    return 0;
}

static double samples_t[MINTIME_MAX_SAMPLES + 1];
static double samples_x[(MINTIME_MAX_SAMPLES + 1) * 4];

static void null_handles_and_free(void) {
    double tf = 42.0;
    size_t n = 7, r = 7;
    mintime_model *model = (mintime_model *)&tf; /* a sentinel: must not be overwritten */
    const double x0[2] = {1.0, 0.0};
    mintime_solution *sol = NULL;

    EXPECT_STATUS(mintime_schedule_tf(NULL, &tf), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT(tf == 42.0);
    EXPECT(mintime_last_error_status() == MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT(last_error_has("mintime_schedule_tf"));
    EXPECT_STATUS(mintime_model_dims(NULL, &n, &r), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT(n == 7 && r == 7);
    EXPECT_STATUS(mintime_model_new_acrobot(NULL), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_solve(NULL, x0, x0, 2, NULL, NULL, &sol), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT(sol == NULL);
    EXPECT_STATUS(mintime_settings_new(NULL), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT(model == (mintime_model *)&tf);
    EXPECT_STATUS(mintime_learner_record(NULL, NULL, 0, NULL, 0, NULL), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_plant_run(NULL, 0, NULL, NULL, NULL, 0, &n), MINTIME_STATUS_NULL_ARGUMENT);

    /* _free(NULL) is a no-op for every handle. */
    mintime_model_free(NULL);
    mintime_settings_free(NULL);
    mintime_schedule_free(NULL);
    mintime_solution_free(NULL);
    mintime_learner_free(NULL);
    mintime_plant_free(NULL);
    passed++;

    EXPECT(strcmp(mintime_status_name(MINTIME_STATUS_NON_FINITE), "MINTIME_STATUS_NON_FINITE") == 0);
    EXPECT(strcmp(mintime_status_name(12345), "MINTIME_STATUS_UNKNOWN") == 0);
    EXPECT(mintime_version() != NULL && strlen(mintime_version()) > 0);

    /* The header's version macros are the library's version. */
    EXPECT(strcmp(mintime_version(), MINTIME_VERSION) == 0);
    {
        char expected[64];
        snprintf(expected, sizeof expected, "%d.%d.%d", MINTIME_VERSION_MAJOR, MINTIME_VERSION_MINOR,
                 MINTIME_VERSION_PATCH);
        EXPECT(strncmp(mintime_version(), expected, strlen(expected)) == 0);
        printf("version: header %s (%s), library %s\n", MINTIME_VERSION, expected, mintime_version());
    }
#if !defined(MINTIME_VERSION_MAJOR) || !defined(MINTIME_VERSION_MINOR) || !defined(MINTIME_VERSION_PATCH)
#error "mintime.h has no version macros"
#endif
#if MINTIME_VERSION_MAJOR < 0 || MINTIME_VERSION_MINOR < 0 || MINTIME_VERSION_PATCH < 0
#error "mintime.h's version macros are not numbers usable in #if"
#endif
}

static void buffers(void) {
    const double dt[3] = {-0.25, 0.5, 0.25};
    const size_t counts[1] = {3};
    double buf[3] = {-9.0, -9.0, -9.0}, u[2] = {5.0, 5.0};
    size_t len = 0, needed = 0, len2 = 0;
    char small[4] = "abc", msg[512];
    mintime_schedule *s = NULL;

    EXPECT_STATUS(mintime_schedule_new(dt, counts, 1, &s), MINTIME_STATUS_OK);
    /* Query, NULL buffer with a capacity, too small, exact. */
    EXPECT_STATUS(mintime_schedule_signed(s, 0, NULL, 0, &len), MINTIME_STATUS_OK);
    EXPECT(len == 3);
    len = 0;
    EXPECT_STATUS(mintime_schedule_signed(s, 0, NULL, 3, &len), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT(len == 0);
    EXPECT_STATUS(mintime_schedule_signed(s, 0, buf, 2, &len), MINTIME_STATUS_BUFFER_TOO_SMALL);
    EXPECT(len == 3 && buf[0] == -9.0 && buf[1] == -9.0);
    EXPECT_STATUS(mintime_schedule_signed(s, 0, buf, 3, NULL), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_schedule_signed(s, 1, buf, 3, &len), MINTIME_STATUS_INVALID_ARGUMENT);
    EXPECT_STATUS(mintime_schedule_signed(s, 0, buf, 3, &len), MINTIME_STATUS_OK);
    EXPECT(len == 3 && buf[0] == -0.25 && buf[1] == 0.5 && buf[2] == 0.25);

    /* The last error: a too-small buffer gets the required size, and the
     * message is not replaced by the failure to copy it. */
    EXPECT_STATUS(mintime_schedule_signed(s, 0, buf, 1, &len), MINTIME_STATUS_BUFFER_TOO_SMALL);
    EXPECT_STATUS(mintime_last_error(NULL, 0, &needed), MINTIME_STATUS_OK);
    EXPECT(needed > 10);
    EXPECT_STATUS(mintime_last_error(small, sizeof small, &len2), MINTIME_STATUS_BUFFER_TOO_SMALL);
    EXPECT(len2 == needed && strcmp(small, "abc") == 0);
    EXPECT_STATUS(mintime_last_error(NULL, 5, &len2), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_last_error(msg, sizeof msg, NULL), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_last_error(msg, needed, &len2), MINTIME_STATUS_OK);
    EXPECT(strlen(msg) + 1 == needed && strstr(msg, "mintime_schedule_signed") != NULL);
    EXPECT(mintime_last_error_status() == MINTIME_STATUS_BUFFER_TOO_SMALL);

    /* Input vectors. */
    /* u_len must be the schedule's number of inputs (1), as every length
     * that must match: shorter or longer is a dimension mismatch, and u is
     * left alone. */
    EXPECT_STATUS(mintime_schedule_input_at(s, 0.1, u, 0), MINTIME_STATUS_DIMENSION_MISMATCH);
    EXPECT(last_error_has("`u_len` is 0, the schedule has 1 inputs"));
    EXPECT_STATUS(mintime_schedule_input_at(s, 0.1, u, 2), MINTIME_STATUS_DIMENSION_MISMATCH);
    EXPECT_STATUS(mintime_schedule_input_at_tick(s, 1, 0.1, u, 2), MINTIME_STATUS_DIMENSION_MISMATCH);
    EXPECT_STATUS(mintime_schedule_input_at_tick(s, 1, 0.1, u, 0), MINTIME_STATUS_DIMENSION_MISMATCH);
    EXPECT(u[0] == 5.0 && u[1] == 5.0);
    EXPECT_STATUS(mintime_schedule_input_at(s, 0.1, NULL, 1), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_schedule_input_at(s, -0.1, u, 1), MINTIME_STATUS_INVALID_ARGUMENT);
    EXPECT_STATUS(mintime_schedule_input_at(s, NAN, u, 1), MINTIME_STATUS_NON_FINITE);
    /* A scalar argument is named as such, not as an array element. */
    EXPECT(last_error_has("`t` is NaN") && !last_error_has("t[0]"));
    EXPECT_STATUS(mintime_schedule_input_at(s, INFINITY, u, 1), MINTIME_STATUS_NON_FINITE);
    EXPECT_STATUS(mintime_schedule_input_at_tick(s, 1, 0.0, u, 1), MINTIME_STATUS_INVALID_ARGUMENT);
    EXPECT_STATUS(mintime_schedule_input_at_tick(s, 1, NAN, u, 1), MINTIME_STATUS_NON_FINITE);
    EXPECT(last_error_has("`period` is NaN") && !last_error_has("period[0]"));
    EXPECT(u[0] == 5.0);
    /* Bounds: default ±1, then set. */
    EXPECT_STATUS(mintime_schedule_input_at(s, 0.3, u, 1), MINTIME_STATUS_OK);
    EXPECT(u[0] == 1.0 && u[1] == 5.0);
    {
        const double lo[1] = {-2.0}, hi[1] = {3.0}, bad_hi[1] = {-2.0};
        EXPECT_STATUS(mintime_schedule_set_bounds(s, lo, bad_hi, 1), MINTIME_STATUS_BAD_BOUNDS);
        EXPECT_STATUS(mintime_schedule_set_bounds(s, lo, hi, 2), MINTIME_STATUS_DIMENSION_MISMATCH);
        EXPECT_STATUS(mintime_schedule_set_bounds(s, lo, hi, 1), MINTIME_STATUS_OK);
        EXPECT_STATUS(mintime_schedule_input_at(s, 0.1, u, 1), MINTIME_STATUS_OK);
        EXPECT(u[0] == -2.0);
    }
    mintime_schedule_free(s);
}

static void tick_rule(void) {
    /* Switch at 0.5: with T = 0.25 tick 2 starts exactly at the switch and
     * takes the later interval; with T = 0.3 tick 1 (0.3) is before it and
     * tick 2 (0.6) after it. */
    const double dt[2] = {-0.5, 0.5};
    const size_t counts[1] = {2};
    double u = 0.0;
    uint64_t ticks = 0;
    mintime_schedule *s = NULL;
    EXPECT_STATUS(mintime_schedule_new(dt, counts, 1, &s), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_schedule_input_at_tick(s, 1, 0.25, &u, 1), MINTIME_STATUS_OK);
    EXPECT(u == -1.0);
    EXPECT_STATUS(mintime_schedule_input_at_tick(s, 2, 0.25, &u, 1), MINTIME_STATUS_OK);
    EXPECT(u == 1.0);
    EXPECT_STATUS(mintime_schedule_input_at_tick(s, 1, 0.3, &u, 1), MINTIME_STATUS_OK);
    EXPECT(u == -1.0);
    EXPECT_STATUS(mintime_schedule_input_at_tick(s, 2, 0.3, &u, 1), MINTIME_STATUS_OK);
    EXPECT(u == 1.0);
    EXPECT_STATUS(mintime_schedule_input_at(s, 0.5, &u, 1), MINTIME_STATUS_OK);
    EXPECT(u == 1.0);
    EXPECT_STATUS(mintime_schedule_input_at(s, 7.0, &u, 1), MINTIME_STATUS_OK);
    EXPECT(u == 1.0);
    EXPECT_STATUS(mintime_schedule_tick_count(s, 0.25, &ticks), MINTIME_STATUS_OK);
    EXPECT(ticks == 4);
    EXPECT_STATUS(mintime_schedule_tick_count(s, 0.3, &ticks), MINTIME_STATUS_OK);
    EXPECT(ticks == 4);
    mintime_schedule_free(s);
}

static void bad_numbers_and_capacities(void) {
    const double nan_dt[2] = {-0.5, NAN}, zero_dt[2] = {-0.5, 0.0};
    double many[MINTIME_MAX_INTERVALS + 1];
    const size_t two[1] = {2}, too_many[1] = {MINTIME_MAX_INTERVALS + 1}, two_inputs[2] = {1, 1};
    const double unequal[2] = {1.0, 2.0};
    mintime_schedule *s = NULL;
    mintime_settings *settings = NULL;
    size_t i;
    for (i = 0; i < MINTIME_MAX_INTERVALS + 1; i++) many[i] = (i % 2) ? 0.1 : -0.1;

    EXPECT_STATUS(mintime_schedule_new(nan_dt, two, 1, &s), MINTIME_STATUS_NON_FINITE);
    EXPECT(s == NULL);
    EXPECT(last_error_has("signed_intervals[1]"));
    EXPECT_STATUS(mintime_schedule_new(zero_dt, two, 1, &s), MINTIME_STATUS_INVALID_SCHEDULE);
    EXPECT_STATUS(mintime_schedule_new(many, too_many, 1, &s), MINTIME_STATUS_CAPACITY);
    EXPECT_STATUS(mintime_schedule_new(many, two, 3, &s), MINTIME_STATUS_UNSUPPORTED_DIMENSION);
    EXPECT_STATUS(mintime_schedule_new(many, two, 0, &s), MINTIME_STATUS_UNSUPPORTED_DIMENSION);
    EXPECT_STATUS(mintime_schedule_new(unequal, two_inputs, 2, &s), MINTIME_STATUS_INVALID_SCHEDULE);
    EXPECT_STATUS(mintime_schedule_new(NULL, two, 1, &s), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT(s == NULL);

    EXPECT_STATUS(mintime_settings_new(&settings), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_settings_set_gains(settings, NAN, 0.01), MINTIME_STATUS_NON_FINITE);
    EXPECT(last_error_has("`k_r` is NaN") && !last_error_has("["));
    EXPECT_STATUS(mintime_settings_set_gains(settings, 0.01, -INFINITY), MINTIME_STATUS_NON_FINITE);
    EXPECT(last_error_has("`k_n` is -inf") && !last_error_has("["));
    EXPECT_STATUS(mintime_settings_set_integrator_tolerances(settings, 1e-9, NAN), MINTIME_STATUS_NON_FINITE);
    EXPECT(last_error_has("`atol` is NaN") && !last_error_has("["));
    EXPECT_STATUS(mintime_settings_set_learn_tolerances(settings, NAN, 1e-9), MINTIME_STATUS_NON_FINITE);
    EXPECT(last_error_has("`terminal_tol` is NaN") && !last_error_has("["));
    EXPECT_STATUS(mintime_settings_set_gains(settings, 0.01, 0.5), MINTIME_STATUS_INVALID_SETTINGS);
    EXPECT_STATUS(mintime_settings_set_strategy(settings, 99), MINTIME_STATUS_INVALID_ARGUMENT);
    EXPECT_STATUS(mintime_settings_set_max_iterations(settings, 0), MINTIME_STATUS_INVALID_SETTINGS);
    EXPECT_STATUS(mintime_settings_set_integrator_tolerances(settings, -1.0, 1e-9), MINTIME_STATUS_INVALID_SETTINGS);
    EXPECT_STATUS(mintime_settings_set_solver_tolerances(settings, INFINITY, 1e-9), MINTIME_STATUS_NON_FINITE);
    EXPECT(last_error_has("`feasibility_tol` is inf") && !last_error_has("["));
    EXPECT_STATUS(mintime_settings_set_learn_tolerances(settings, 0.0, 1e-9), MINTIME_STATUS_INVALID_SETTINGS);
    /* Still usable after the errors. */
    EXPECT_STATUS(mintime_settings_set_strategy(settings, MINTIME_STRATEGY_PAPER), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_settings_set_gains(settings, 0.2, 0.1), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_settings_set_max_iterations(settings, 5000), MINTIME_STATUS_OK);
    mintime_settings_free(settings);
}

static void acrobot_parameters(void) {
    mintime_model *model = NULL;
    double v = 0.0;
    size_t n = 0, r = 0;
    EXPECT_STATUS(mintime_model_new_acrobot(&model), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_model_dims(model, &n, &r), MINTIME_STATUS_OK);
    EXPECT(n == 4 && r == 1);
    EXPECT_STATUS(mintime_model_set_param(model, "m1", NAN), MINTIME_STATUS_NON_FINITE);
    EXPECT(last_error_has("mintime_model_set_param: `value` is NaN") && !last_error_has("value[0]"));
    EXPECT_STATUS(mintime_model_set_param(model, "m1", -1.0), MINTIME_STATUS_INVALID_PARAMETER);
    EXPECT_STATUS(mintime_model_set_param(model, "mass", 1.0), MINTIME_STATUS_UNKNOWN_PARAMETER);
    EXPECT(last_error_has("u_max"));
    EXPECT_STATUS(mintime_model_set_param(model, NULL, 1.0), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_model_set_param(model, "\xff", 1.0), MINTIME_STATUS_INVALID_ARGUMENT);
    EXPECT_STATUS(mintime_model_set_param(model, "i2", 0.0), MINTIME_STATUS_SINGULAR_MASS_MATRIX);
    EXPECT_STATUS(mintime_model_get_param(model, "m1", &v), MINTIME_STATUS_OK);
    EXPECT(v == 1.0);
    EXPECT_STATUS(mintime_model_get_param(model, "i2", &v), MINTIME_STATUS_OK);
    EXPECT(v == 0.5);
    EXPECT_STATUS(mintime_model_set_param(model, "m1", 1.4), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_model_get_param(model, "m1", &v), MINTIME_STATUS_OK);
    EXPECT(v == 1.4);
    mintime_model_free(model);
}

static void user_plants(void) {
    plant_data data = {OK_MODE};
    const mintime_callbacks callbacks = {&data, drift, input_matrix, jacobian};
    mintime_callbacks no_jacobian = callbacks;
    const double lo[2] = {-1.0, -1.0}, hi[2] = {1.0, 1.0}, nan_hi[1] = {NAN};
    const double x0[2] = {1.0, 0.0}, xf[2] = {0.0, 0.0}, x0_nan[2] = {NAN, 0.0};
    const double guess[2] = {-0.5, 0.5};
    const size_t counts[1] = {2};
    mintime_model *model = NULL, *other = NULL;
    mintime_schedule *initial = NULL;
    mintime_solution *sol = NULL;
    mintime_learner *learner = NULL;
    mintime_solution_summary summary;
    int code = 12345;
    mintime_pmp_summary pmp;
    double v = 0.0;
    no_jacobian.jacobian = NULL;

    EXPECT_STATUS(mintime_model_new_user(9, 1, lo, hi, &callbacks, &other), MINTIME_STATUS_UNSUPPORTED_DIMENSION);
    EXPECT_STATUS(mintime_model_new_user(0, 1, lo, hi, &callbacks, &other), MINTIME_STATUS_UNSUPPORTED_DIMENSION);
    EXPECT_STATUS(mintime_model_new_user(2, 3, lo, hi, &callbacks, &other), MINTIME_STATUS_UNSUPPORTED_DIMENSION);
    EXPECT_STATUS(mintime_model_new_user(2, 1, lo, nan_hi, &callbacks, &other), MINTIME_STATUS_NON_FINITE);
    EXPECT_STATUS(mintime_model_new_user(2, 1, hi, lo, &callbacks, &other), MINTIME_STATUS_BAD_BOUNDS);
    EXPECT_STATUS(mintime_model_new_user(2, 1, lo, hi, &no_jacobian, &other), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_model_new_user(2, 1, lo, hi, NULL, &other), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT(other == NULL);

    EXPECT_STATUS(mintime_model_new_user(2, 1, lo, hi, &callbacks, &model), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_model_set_param(model, "m1", 1.0), MINTIME_STATUS_UNSUPPORTED);
    EXPECT_STATUS(mintime_model_get_param(model, "m1", &v), MINTIME_STATUS_UNSUPPORTED);
    EXPECT_STATUS(mintime_schedule_new(guess, counts, 1, &initial), MINTIME_STATUS_OK);

    /* Bad problems. */
    EXPECT_STATUS(mintime_solve(model, x0_nan, xf, 2, initial, NULL, &sol), MINTIME_STATUS_NON_FINITE);
    EXPECT_STATUS(mintime_solve(model, x0, xf, 3, initial, NULL, &sol), MINTIME_STATUS_DIMENSION_MISMATCH);
    EXPECT_STATUS(mintime_solve(model, x0, NULL, 2, initial, NULL, &sol), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_solve(model, x0, xf, 2, initial, NULL, NULL), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT(sol == NULL);

    /* Callbacks that fail: the code reaches the caller as an integer too. */
    EXPECT_STATUS(mintime_last_error_callback_code(&code), MINTIME_STATUS_UNAVAILABLE);
    EXPECT(code == 12345);
    data.mode = DRIFT_FAILS;
    EXPECT_STATUS(mintime_solve(model, x0, xf, 2, initial, NULL, &sol), MINTIME_STATUS_MODEL_CALLBACK);
    EXPECT(last_error_has("code 7"));
    /* The message names the callback and the point it failed at. */
    EXPECT(last_error_has("the drift callback at x = ["));
    EXPECT_STATUS(mintime_last_error_callback_code(&code), MINTIME_STATUS_OK);
    EXPECT(code == 7);
    EXPECT_STATUS(mintime_last_error_callback_code(NULL), MINTIME_STATUS_NULL_ARGUMENT);
    /* Reading it changes nothing: the last error is still the callback's. */
    EXPECT(mintime_last_error_status() == MINTIME_STATUS_MODEL_CALLBACK && last_error_has("code 7"));
    data.mode = JACOBIAN_FAILS;
    EXPECT_STATUS(mintime_solve(model, x0, xf, 2, initial, NULL, &sol), MINTIME_STATUS_MODEL_CALLBACK);
    EXPECT(last_error_has("code -3"));
    EXPECT(last_error_has("the Jacobian callback at x = [") && last_error_has("], u = ["));
    EXPECT_STATUS(mintime_last_error_callback_code(&code), MINTIME_STATUS_OK);
    EXPECT(code == -3);
    data.mode = DRIFT_FORGETS;
    EXPECT_STATUS(mintime_solve(model, x0, xf, 2, initial, NULL, &sol), MINTIME_STATUS_NON_FINITE);
    EXPECT(last_error_has("the drift callback's output") && last_error_has("at x = ["));
    /* A later failure of another kind has no code. */
    code = 12345;
    EXPECT_STATUS(mintime_last_error_callback_code(&code), MINTIME_STATUS_UNAVAILABLE);
    EXPECT(code == 12345);
    EXPECT(sol == NULL);

    /* Use after the errors: the same handles work. */
    data.mode = OK_MODE;
    EXPECT_STATUS(mintime_solve(model, x0, xf, 2, initial, NULL, &sol), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_solution_get_summary(sol, &summary), MINTIME_STATUS_OK);
    EXPECT(fabs(summary.tf - 2.0) < 1e-6 && summary.n_states == 2);
    EXPECT_STATUS(mintime_solution_get_pmp(sol, &pmp), MINTIME_STATUS_UNAVAILABLE);
    EXPECT_STATUS(mintime_check(model, x0, xf, 2, initial, NULL, &pmp), MINTIME_STATUS_OK);
    EXPECT(!pmp.verified);
    mintime_solution_free(sol);
    sol = NULL;

    /* The exact learner needs an identifiable model (a built-in one or a
     * parametric user plant; the message names its constructor); unknown
     * kinds are refused. */
    EXPECT_STATUS(mintime_learner_new(model, x0, xf, 2, initial, MINTIME_LEARNER_KIND_EXACT, NULL, &learner),
                  MINTIME_STATUS_UNSUPPORTED);
    EXPECT(last_error_has("mintime_model_new_user_parametric"));
    EXPECT_STATUS(mintime_learner_new(model, x0, xf, 2, initial, 42, NULL, &learner), MINTIME_STATUS_INVALID_ARGUMENT);
    EXPECT(learner == NULL);
    mintime_schedule_free(initial);
    mintime_model_free(model);
}

static void learner_measurements(void) {
    const double x0[4] = {0.0, 0.0, 0.0, 0.0}, xf[4] = {3.14159265358979323846, 0.0, 0.0, 0.0};
    double guess[MINTIME_MAX_INTERVALS], tf_before = 0.0, tf_after = 0.0, saved;
    size_t n_guess = 0, n = 0, trials = 9;
    bool converged = true;
    mintime_model *model = NULL, *actual = NULL;
    mintime_schedule *initial = NULL, *s = NULL, *two_inputs = NULL;
    mintime_learner *learner = NULL;
    mintime_plant *plant = NULL;
    mintime_trial_outcome outcome;
    const double dt2[2] = {1.0, 1.0};
    const size_t counts2[2] = {1, 1};

    EXPECT_STATUS(mintime_model_new_acrobot(&model), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_model_new_acrobot(&actual), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_model_set_param(actual, "m1", 1.4), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_acrobot_initial_guess(guess, 2, &n_guess), MINTIME_STATUS_BUFFER_TOO_SMALL);
    EXPECT(n_guess == 13);
    EXPECT_STATUS(mintime_acrobot_initial_guess(guess, MINTIME_MAX_INTERVALS, &n_guess), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_schedule_new(guess, &n_guess, 1, &initial), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_schedule_new(dt2, counts2, 2, &two_inputs), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_learner_new(model, x0, xf, 4, two_inputs, MINTIME_LEARNER_KIND_PAPER, NULL, &learner),
                  MINTIME_STATUS_DIMENSION_MISMATCH);
    EXPECT_STATUS(mintime_learner_new(model, x0, xf, 4, initial, MINTIME_LEARNER_KIND_PAPER, NULL, &learner),
                  MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_learner_progress(learner, &trials, &converged), MINTIME_STATUS_OK);
    EXPECT(trials == 0 && !converged);

    /* The built-in plant: bad arguments, query, too small, then a run. */
    EXPECT_STATUS(mintime_plant_new_simulated(actual, x0, 4, 0.0, 0.0, 1, &plant), MINTIME_STATUS_INVALID_ARGUMENT);
    EXPECT_STATUS(mintime_plant_new_simulated(actual, x0, 4, 0.01, -1.0, 1, &plant), MINTIME_STATUS_INVALID_ARGUMENT);
    EXPECT_STATUS(mintime_plant_new_simulated(actual, x0, 4, 0.01, NAN, 1, &plant), MINTIME_STATUS_NON_FINITE);
    EXPECT_STATUS(mintime_plant_new_simulated(actual, x0, 2, 0.01, 0.0, 1, &plant), MINTIME_STATUS_DIMENSION_MISMATCH);
    EXPECT(plant == NULL);
    EXPECT_STATUS(mintime_plant_new_simulated(actual, x0, 4, 0.01, 0.0, 1, &plant), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_learner_next_schedule(learner, &s), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_schedule_tf(s, &tf_before), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_plant_run(plant, 0, two_inputs, samples_t, samples_x, MINTIME_MAX_SAMPLES, &n),
                  MINTIME_STATUS_DIMENSION_MISMATCH);
    EXPECT_STATUS(mintime_plant_run(plant, 0, s, NULL, NULL, 0, &n), MINTIME_STATUS_OK);
    EXPECT(n == 781); /* 0, 0.01, ..., 7.79 and tf = 7.8 (the sample at 7.80 is tf) */
    n = 0;
    EXPECT_STATUS(mintime_plant_run(plant, 0, s, samples_t, samples_x, 10, &n), MINTIME_STATUS_BUFFER_TOO_SMALL);
    EXPECT(n > 10);
    EXPECT_STATUS(mintime_plant_run(plant, 0, s, samples_t, NULL, MINTIME_MAX_SAMPLES, &n),
                  MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_plant_run(plant, 0, s, samples_t, samples_x, MINTIME_MAX_SAMPLES, &n), MINTIME_STATUS_OK);
    EXPECT(samples_t[0] == 0.0 && fabs(samples_t[n - 1] - tf_before) < 1e-12);

    /* Bad measurements leave the learner unchanged. */
    EXPECT_STATUS(mintime_learner_record(learner, samples_t, n, samples_x, n * 4 - 1, &outcome),
                  MINTIME_STATUS_DIMENSION_MISMATCH);
    EXPECT_STATUS(mintime_learner_record(learner, samples_t, MINTIME_MAX_SAMPLES + 1, samples_x,
                                         (MINTIME_MAX_SAMPLES + 1) * 4, &outcome),
                  MINTIME_STATUS_CAPACITY);
    saved = samples_x[4 * 100 + 2];
    samples_x[4 * 100 + 2] = NAN;
    EXPECT_STATUS(mintime_learner_record(learner, samples_t, n, samples_x, n * 4, &outcome),
                  MINTIME_STATUS_NON_FINITE);
    EXPECT(last_error_has("states[402]"));
    samples_x[4 * 100 + 2] = saved;
    EXPECT_STATUS(mintime_learner_record(learner, samples_t, n - 1, samples_x, (n - 1) * 4, &outcome),
                  MINTIME_STATUS_BAD_MEASUREMENT);
    EXPECT(last_error_has("final time"));
    EXPECT_STATUS(mintime_learner_record(learner, samples_t, 1, samples_x, 4, &outcome), MINTIME_STATUS_BAD_MEASUREMENT);
    EXPECT_STATUS(mintime_learner_record(learner, NULL, n, samples_x, n * 4, &outcome), MINTIME_STATUS_NULL_ARGUMENT);
    EXPECT_STATUS(mintime_learner_progress(learner, &trials, &converged), MINTIME_STATUS_OK);
    EXPECT(trials == 0);
    mintime_schedule_free(s);
    s = NULL;

    /* Use after the errors: the good measurement is taken. */
    EXPECT_STATUS(mintime_learner_record(learner, samples_t, n, samples_x, n * 4, NULL), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_learner_progress(learner, &trials, &converged), MINTIME_STATUS_OK);
    EXPECT(trials == 1);
    EXPECT_STATUS(mintime_learner_next_schedule(learner, &s), MINTIME_STATUS_OK);
    EXPECT_STATUS(mintime_schedule_tf(s, &tf_after), MINTIME_STATUS_OK);
    EXPECT(tf_after != tf_before);

    mintime_schedule_free(s);
    mintime_schedule_free(two_inputs);
    mintime_schedule_free(initial);
    mintime_plant_free(plant);
    mintime_learner_free(learner);
    mintime_model_free(actual);
    mintime_model_free(model);
}

int main(void) {
    null_handles_and_free();
    buffers();
    tick_rule();
    bad_numbers_and_capacities();
    acrobot_parameters();
    user_plants();
    learner_measurements();
    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
