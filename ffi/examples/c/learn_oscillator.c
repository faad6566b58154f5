/*
 * learn_oscillator: the exact learner on a parametric user plant.
 *
 *   learn_oscillator [--learner exact|paper] [--differences] [--quiet]
 *
 * The harmonic oscillator ẋ1 = x2, ẋ2 = −k x1 + u, |u| ≤ 1, entered through
 * C callbacks that take the parameter vector θ = [k]
 * (mintime_model_new_user_parametric). The model has k = 1, the plant
 * k = 1.2 (a second model of the same callbacks with `k` set by name,
 * simulated by the library at 100 Hz without noise); from (3, 0) to the
 * origin, the learner starts from the model's own verified optimum.
 *
 * With the exact learner (the default) the identification takes
 * ∂(f + G u)/∂k from the callback, or by forward differences with
 * --differences (the callback left NULL). The paper learner (--learner
 * paper) converges to a feasible schedule on the plant, but with the
 * model's Jacobian in its null-space step.
 *
 * Prints one line per trial (unless --quiet), then `trials = %zu`,
 * `learned tf = %.17g`, the closed-form optimum of the plant (Pontryagin's
 * synthesis, computed here), `error vs 4.97151 = ` and the optimality.
 * Exits non-zero unless the learner converged (within 10 trials for the
 * exact learner, 5000 for the paper one) and, for the exact learner, the
 * learned tf is within 1e-6 relative of the closed form.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "mintime.h"

#define PI 3.14159265358979323846

static double sample_times[MINTIME_MAX_SAMPLES];
static double sample_states[MINTIME_MAX_SAMPLES * 2];

/* Counts the callback calls, through the user pointer. */
typedef struct {
    unsigned long calls;
} plant_data;

static int drift(void *user, const double *theta, const double *x, double *xdot) {
    ((plant_data *)user)->calls++;
    xdot[0] = x[1];
    xdot[1] = -theta[0] * x[0];
    return 0;
}

static int input_matrix(void *user, const double *theta, const double *x, double *g) {
    (void)theta;
    (void)x;
    ((plant_data *)user)->calls++;
    g[0] = 0.0; /* row-major N x R */
    g[1] = 1.0;
    return 0;
}

static int jacobian(void *user, const double *theta, const double *x, const double *u, double *jac) {
    (void)x;
    (void)u;
    ((plant_data *)user)->calls++;
    jac[0] = 0.0; /* row-major N x N: jac[i * N + j] = d(f + G u)_i / dx_j */
    jac[1] = 1.0;
    jac[2] = -theta[0];
    jac[3] = 0.0;
    return 0;
}

static int dfdk(void *user, const double *theta, const double *x, const double *u, double *d) {
    (void)theta;
    (void)u;
    ((plant_data *)user)->calls++;
    d[0] = 0.0; /* row-major N x P: d[i * P + p] = d(f + G u)_i / dθ_p */
    d[1] = -x[0];
    return 0;
}

/* The plant's minimum time from (a, 0), |u| ≤ 1, for 2 < k a ≤ 4: in
 * τ = √k t and z = k x the unit oscillator from (k a, 0); u = −1 about
 * (−1, 0) to the switching curve's arc about (3, 0), a half turn about
 * (1, 0), and the arc about (−1, 0) into the origin. */
static double min_time(double k, double a) {
    double z0 = k * a;
    double x = (z0 * z0 + 2.0 * z0 + 8.0) / 8.0;
    double y = -sqrt(fmax(1.0 - (x - 3.0) * (x - 3.0), 0.0));
    return (atan2(-y, x + 1.0) + PI + atan2(-y, 3.0 - x)) / sqrt(k);
}

static const char *optimality_name(mintime_optimality o) {
    switch (o) {
    case MINTIME_OPTIMALITY_STATIONARY:
        return "stationary";
    case MINTIME_OPTIMALITY_COLLAPSED:
        return "collapsed";
    case MINTIME_OPTIMALITY_UNKNOWN:
        return "unknown";
    default:
        return "?";
    }
}

static int fail(const char *what, mintime_status status) {
    char message[512];
    size_t len = 0;
    if (mintime_last_error(message, sizeof message, &len) != MINTIME_STATUS_OK) message[0] = '\0';
    fprintf(stderr, "learn_oscillator: %s: %s: %s\n", what, mintime_status_name(status), message);
    return 1;
}

#define CHECK(call)                                \
    do {                                           \
        mintime_status check_status = (call);      \
        if (check_status != MINTIME_STATUS_OK) {   \
            rc = fail(#call, check_status);        \
            goto done;                             \
        }                                          \
    } while (0)

int main(int argc, char **argv) {
    plant_data model_data = {0}, plant_data_ = {0};
    int quiet = 0, exact = 1, analytic = 1, converged = 0, rc = 0, i;
    const double u_min[1] = {-1.0}, u_max[1] = {1.0};
    const double x0[2] = {3.0, 0.0}, xf[2] = {0.0, 0.0};
    const double h = PI / 2.0, guess_dt[4] = {-h, h, -h, h};
    const size_t counts[1] = {4};
    const mintime_parameter_spec k_spec = {"k", "1/s^2", 0.1, 10.0, 1.0};
    mintime_parametric_callbacks model_callbacks = {&model_data, drift, input_matrix, jacobian, dfdk};
    mintime_parametric_callbacks plant_callbacks = {&plant_data_, drift, input_matrix, jacobian, dfdk};
    size_t trials = 0, max_trials;
    double tf = 0.0, k = 0.0, closed = min_time(1.2, 3.0);
    mintime_model *model = NULL, *actual = NULL;
    mintime_schedule *guess = NULL, *initial = NULL, *schedule = NULL;
    mintime_solution *solution = NULL;
    mintime_solution_summary summary;
    mintime_learner *learner = NULL;
    mintime_plant *plant = NULL;
    mintime_trial_outcome outcome;

    memset(&outcome, 0, sizeof outcome);
    for (i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--quiet") == 0) {
            quiet = 1;
        } else if (strcmp(argv[i], "--differences") == 0) {
            analytic = 0;
        } else if (strcmp(argv[i], "--learner") == 0 && i + 1 < argc) {
            exact = strcmp(argv[++i], "paper") != 0;
        } else {
            fprintf(stderr, "usage: learn_oscillator [--learner exact|paper] [--differences] [--quiet]\n");
            return 2;
        }
    }
    if (!analytic) model_callbacks.parameter_jacobian = NULL;
    max_trials = exact ? 10 : 5000;

    CHECK(mintime_model_new_user_parametric(2, 1, u_min, u_max, &k_spec, 1, &model_callbacks, &model));
    CHECK(mintime_model_new_user_parametric(2, 1, u_min, u_max, &k_spec, 1, &plant_callbacks, &actual));
    CHECK(mintime_model_set_param(actual, "k", 1.2));
    CHECK(mintime_model_get_param(actual, "k", &k));

    /* The model's own optimum, the learner's start. */
    CHECK(mintime_schedule_new(guess_dt, counts, 1, &guess));
    CHECK(mintime_solve_verified(model, x0, xf, 2, guess, NULL, &solution));
    CHECK(mintime_solution_get_summary(solution, &summary));
    CHECK(mintime_solution_schedule(solution, &initial));
    if (!quiet) {
        printf("model k = 1: optimum %.12f s (closed form %.12f s)\n", summary.tf, min_time(1.0, 3.0));
        printf("plant k = %g: optimum %.12f s (closed form)\n", k, closed);
    }

    CHECK(mintime_learner_new(model, x0, xf, 2, initial,
                              exact ? MINTIME_LEARNER_KIND_EXACT : MINTIME_LEARNER_KIND_PAPER, NULL, &learner));
    CHECK(mintime_plant_new_simulated(actual, x0, 2, 0.01, 0.0, 1, &plant));
    for (trials = 0; trials < max_trials && !converged; trials++) {
        size_t samples = 0;
        CHECK(mintime_learner_next_schedule(learner, &schedule));
        CHECK(mintime_plant_run(plant, trials, schedule, sample_times, sample_states, MINTIME_MAX_SAMPLES,
                                &samples));
        mintime_schedule_free(schedule);
        schedule = NULL;
        CHECK(mintime_learner_record(learner, sample_times, samples, sample_states, samples * 2, &outcome));
        converged = outcome.converged;
        if (!quiet && (exact || converged || trials % 50 == 0)) {
            printf("trial %zu: tf %.12f, %zu intervals, |e| %.2e, step %.2e%s\n", outcome.trial, outcome.tf,
                   outcome.intervals, outcome.terminal_error, outcome.step, converged ? ", converged" : "");
        }
    }
    CHECK(mintime_learner_next_schedule(learner, &schedule));
    CHECK(mintime_schedule_tf(schedule, &tf));
    printf("learner = %s%s\n", exact ? "exact" : "paper",
           exact ? (analytic ? " (dθ callback)" : " (dθ by differences)") : "");
    printf("trials = %zu\n", trials);
    printf("converged = %s\n", converged ? "yes" : "no");
    printf("terminal error = %.3e\n", outcome.terminal_error);
    printf("optimality = %s\n", optimality_name(outcome.optimality));
    printf("learned tf = %.17g\n", tf);
    printf("closed form = %.17g\n", closed);
    printf("error vs closed form = %.3e\n", tf - closed);
    printf("error vs 4.97151 = %.3e\n", tf - 4.97151);
    printf("relative excess = %.6f\n", (tf - closed) / closed);
    if (!quiet) printf("callback calls: model %lu, plant %lu\n", model_data.calls, plant_data_.calls);
    if (!converged || (exact && fabs(tf - closed) > 1e-6 * closed)) rc = 1;

done:
    mintime_schedule_free(schedule);
    mintime_plant_free(plant);
    mintime_learner_free(learner);
    mintime_schedule_free(initial);
    mintime_solution_free(solution);
    mintime_schedule_free(guess);
    mintime_model_free(actual);
    mintime_model_free(model);
    return rc;
}
