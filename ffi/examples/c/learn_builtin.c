/*
 * learn_builtin: the exact learner on a built-in model, by name, or on a
 * model file.
 *
 *   learn_builtin [--quiet] [MODEL [NAME=VALUE ...]]
 *
 * MODEL is one of mintime_builtin_name()'s (default: cart-pole), or the
 * path of a model file (ending in .toml, docs/model-files.md), loaded with
 * mintime_model_from_file and used exactly as a built-in. The
 * program lists the built-in models and MODEL's parameter table, takes
 * the model's task and default guess from the library, and learns with the
 * exact learner (MINTIME_LEARNER_KIND_EXACT) on the library's simulated
 * plant (100 Hz, no noise, seed 1) whose parameters differ from the
 * model's by NAME=VALUE (default for the cart-pole: mp=0.65, the registry's
 * documented mismatch: the pole 30 % heavier). One line per trial, then
 * `trials = %zu`, `learned tf = %.17g` and the optimality. Exits non-zero
 * unless the learner converged within 10 trials.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mintime.h"

#define MAX_TRIALS 10

static double sample_times[MINTIME_MAX_SAMPLES];
static double sample_states[MINTIME_MAX_SAMPLES * MINTIME_MAX_STATES];

static int fail(const char *what, mintime_status status) {
    char message[512];
    size_t len = 0;
    if (mintime_last_error(message, sizeof message, &len) != MINTIME_STATUS_OK) message[0] = '\0';
    fprintf(stderr, "learn_builtin: %s: %s: %s\n", what, mintime_status_name(status), message);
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

/* Sets NAME=VALUE on the plant's model. */
static mintime_status set_assignment(mintime_model *model, const char *assignment) {
    char name[64];
    const char *eq = strchr(assignment, '=');
    char *end = NULL;
    double value;
    size_t len;
    if (eq == NULL || (len = (size_t)(eq - assignment)) == 0 || len >= sizeof name) {
        fprintf(stderr, "learn_builtin: `%s` is not NAME=VALUE\n", assignment);
        return MINTIME_STATUS_INVALID_ARGUMENT;
    }
    memcpy(name, assignment, len);
    name[len] = '\0';
    value = strtod(eq + 1, &end);
    if (end == eq + 1 || *end != '\0') {
        fprintf(stderr, "learn_builtin: `%s` has no number\n", assignment);
        return MINTIME_STATUS_INVALID_ARGUMENT;
    }
    return mintime_model_set_param(model, name, value);
}

int main(int argc, char **argv) {
    const char *name = "cart-pole";
    const char *cart_pole_mismatch[] = {"mp=0.65"};
    const char *const *changes = cart_pole_mismatch;
    int n_changes = 1, quiet = 0, first = 1, rc = 0, converged = 0;
    size_t i, n = 0, r = 0, count = 0, trials = 0;
    double x0[MINTIME_MAX_STATES], xf[MINTIME_MAX_STATES], tf = 0.0;
    mintime_model *model = NULL, *actual = NULL;
    mintime_schedule *guess = NULL, *schedule = NULL;
    mintime_learner *learner = NULL;
    mintime_plant *plant = NULL;
    mintime_trial_outcome outcome;

    memset(&outcome, 0, sizeof outcome);
    if (argc > 1 && strcmp(argv[1], "--quiet") == 0) {
        quiet = 1;
        first = 2;
    }
    if (argc > first) {
        name = argv[first];
        changes = (const char *const *)&argv[first + 1];
        n_changes = argc - first - 1;
        if (strcmp(name, "cart-pole") == 0 && n_changes == 0) {
            changes = cart_pole_mismatch;
            n_changes = 1;
        }
    }

    if (!quiet) {
        printf("built-in models:");
        for (i = 0; i < mintime_builtin_count(); i++) printf(" %s", mintime_builtin_name(i));
        printf("\n");
    }
    if (strlen(name) > 5 && strcmp(name + strlen(name) - 5, ".toml") == 0) {
        CHECK(mintime_model_from_file(name, &model));
        CHECK(mintime_model_from_file(name, &actual));
    } else {
        CHECK(mintime_model_new_builtin(name, &model));
        CHECK(mintime_model_new_builtin(name, &actual));
    }
    CHECK(mintime_model_dims(model, &n, &r));
    CHECK(mintime_model_param_count(model, &count));
    if (!quiet) {
        printf("%s: %zu states, %zu inputs, %zu parameters\n", name, n, r, count);
        for (i = 0; i < count; i++) {
            const char *pname = NULL, *unit = NULL;
            double lower = 0.0, upper = 0.0, nominal = 0.0;
            CHECK(mintime_model_param_info(model, i, &pname, &unit, &lower, &upper, &nominal));
            printf("  %-8s %-8s nominal %-10g in [%g, %g]\n", pname, unit, nominal, lower, upper);
        }
    }
    for (i = 0; i < (size_t)n_changes; i++) {
        CHECK(set_assignment(actual, changes[i]));
        if (!quiet) printf("plant: %s\n", changes[i]);
    }

    CHECK(mintime_model_task(model, x0, xf, n));
    CHECK(mintime_model_default_guess(model, &guess));
    CHECK(mintime_learner_new(model, x0, xf, n, guess, MINTIME_LEARNER_KIND_EXACT, NULL, &learner));
    CHECK(mintime_plant_new_simulated(actual, x0, n, 0.01, 0.0, 1, &plant));

    for (trials = 0; trials < MAX_TRIALS && !converged; trials++) {
        size_t samples = 0;
        CHECK(mintime_learner_next_schedule(learner, &schedule));
        CHECK(mintime_plant_run(plant, trials, schedule, sample_times, sample_states, MINTIME_MAX_SAMPLES,
                                &samples));
        mintime_schedule_free(schedule);
        schedule = NULL;
        CHECK(mintime_learner_record(learner, sample_times, samples, sample_states, samples * n, &outcome));
        converged = outcome.converged;
        if (!quiet) {
            printf("trial %zu: tf %.12f, %zu intervals, |e| %.2e, step %.2e%s\n", outcome.trial, outcome.tf,
                   outcome.intervals, outcome.terminal_error, outcome.step, converged ? ", converged" : "");
        }
    }
    CHECK(mintime_learner_next_schedule(learner, &schedule));
    CHECK(mintime_schedule_tf(schedule, &tf));
    printf("model = %s\n", name);
    printf("trials = %zu\n", trials);
    printf("converged = %s\n", converged ? "yes" : "no");
    printf("terminal error = %.3e\n", outcome.terminal_error);
    printf("optimality = %s\n", optimality_name(outcome.optimality));
    printf("learned tf = %.17g\n", tf);
    if (!converged) rc = 1;

done:
    mintime_schedule_free(schedule);
    mintime_plant_free(plant);
    mintime_learner_free(learner);
    mintime_schedule_free(guess);
    mintime_model_free(actual);
    mintime_model_free(model);
    return rc;
}
