/*
 * learn_acrobot: the paper's learning experiment from a C controller.
 *
 * The model is the nominal acrobot (m1 = m2 = 1); the "actual" plant has
 * both masses 40 % larger (m1 = m2 = 1.4). The program
 *
 *   1. solves the minimum-time swing-up on the nominal model (and checks it
 *      against Pontryagin's principle), and runs that model-based schedule
 *      once on the plant: it misses the upright position (Table 1);
 *   2. learns from the paper's 13-interval initial guess: runs trials on its
 *      plant (the bang-bang schedule in its own loop, sampled at 100 Hz and
 *      at tf) and records each measured trajectory with the learner, which
 *      hands back the next schedule, until the learner has converged.
 *
 * The plant is either this program's own simulation (default: the acrobot's
 * equations integrated with RK4 at steps of at most 1 ms, cut at the
 * switching instants) or the library's built-in simulated plant
 * (--plant builtin), which a Rust test reproduces exactly.
 *
 *   learn_acrobot [--plant rk4|builtin] [--learner paper|exact] [--trials N]
 *                 [--quiet]
 *
 * Prints one line per trial and, last, "learned tf = <%.17g>".
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mintime.h"

#define N_STATES 4
#define PERIOD 0.01 /* sample period of the measurement, s */
#define H_MAX 1e-3  /* largest RK4 step of the C plant, s */

static double sample_times[MINTIME_MAX_SAMPLES];
static double sample_states[MINTIME_MAX_SAMPLES * N_STATES];

/* Prints the failing call, its status and the library's last error. */
static int report(const char *what, mintime_status status) {
    char message[512];
    size_t len = 0;
    if (mintime_last_error(message, sizeof message, &len) != MINTIME_STATUS_OK) {
        snprintf(message, sizeof message, "(message of %zu bytes not shown)", len);
    }
    fprintf(stderr, "learn_acrobot: %s: %s: %s\n", what, mintime_status_name(status), message);
    return 1;
}

#define CHECK(call)                            \
    do {                                       \
        mintime_status check_status = (call);  \
        if (check_status != MINTIME_STATUS_OK) { \
            rc = report(#call, check_status);  \
            goto done;                         \
        }                                      \
    } while (0)

/* ---- the C plant: the acrobot of DeJong and Spong ---------------------- */

typedef struct {
    double m1, m2, l1, lc1, lc2, i1, i2, g;
} acrobot_params;

/* x = [θ1, θ2, θ̇1, θ̇2], torque u at joint 2. */
static void acrobot_rhs(const acrobot_params *p, const double x[N_STATES], double u, double dx[N_STATES]) {
    double s2 = sin(x[1]), c2 = cos(x[1]);
    double d11 = p->m1 * p->lc1 * p->lc1 + p->m2 * (p->l1 * p->l1 + p->lc2 * p->lc2 + 2.0 * p->l1 * p->lc2 * c2) +
                 p->i1 + p->i2;
    double d12 = p->m2 * (p->lc2 * p->lc2 + p->l1 * p->lc2 * c2) + p->i2;
    double d22 = p->m2 * p->lc2 * p->lc2 + p->i2;
    double h1 = -p->m2 * p->l1 * p->lc2 * s2 * (x[3] * x[3] + 2.0 * x[2] * x[3]);
    double h2 = p->m2 * p->l1 * p->lc2 * s2 * x[2] * x[2];
    double phi2 = p->m2 * p->lc2 * p->g * sin(x[0] + x[1]);
    double phi1 = (p->m1 * p->lc1 + p->m2 * p->l1) * p->g * sin(x[0]) + phi2;
    double r1 = -h1 - phi1, r2 = u - h2 - phi2;
    double det = d11 * d22 - d12 * d12;
    dx[0] = x[2];
    dx[1] = x[3];
    dx[2] = (d22 * r1 - d12 * r2) / det;
    dx[3] = (d11 * r2 - d12 * r1) / det;
}

static void rk4_step(const acrobot_params *p, double x[N_STATES], double u, double h) {
    double k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], y[N_STATES];
    int i;
    acrobot_rhs(p, x, u, k1);
    for (i = 0; i < N_STATES; i++) y[i] = x[i] + 0.5 * h * k1[i];
    acrobot_rhs(p, y, u, k2);
    for (i = 0; i < N_STATES; i++) y[i] = x[i] + 0.5 * h * k2[i];
    acrobot_rhs(p, y, u, k3);
    for (i = 0; i < N_STATES; i++) y[i] = x[i] + h * k3[i];
    acrobot_rhs(p, y, u, k4);
    for (i = 0; i < N_STATES; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

static void push_sample(size_t *n, double t, const double x[N_STATES]) {
    sample_times[*n] = t;
    memcpy(&sample_states[*n * N_STATES], x, sizeof(double) * N_STATES);
    (*n)++;
}

/*
 * Runs one trial of `schedule` on the C plant from rest at the bottom:
 * RK4 between breakpoints (switching instants, sample instants, tf), the
 * input read from the schedule at each step's midpoint. Samples at
 * k * PERIOD < tf and at tf.
 */
static mintime_status run_c_plant(const acrobot_params *p, const mintime_schedule *schedule, size_t *n_samples) {
    double dt[MINTIME_MAX_INTERVALS], switches[MINTIME_MAX_INTERVALS];
    double x[N_STATES] = {0.0, 0.0, 0.0, 0.0};
    size_t n_dt = 0, i, n = 0, next_switch = 0;
    unsigned long k = 1;
    double tf = 0.0, t = 0.0, acc = 0.0;
    mintime_status st = mintime_schedule_signed(schedule, 0, dt, MINTIME_MAX_INTERVALS, &n_dt);
    if (st != MINTIME_STATUS_OK) return st;
    st = mintime_schedule_tf(schedule, &tf);
    if (st != MINTIME_STATUS_OK) return st;
    for (i = 0; i < n_dt; i++) {
        acc += fabs(dt[i]);
        switches[i] = acc;
    }
    push_sample(&n, 0.0, x);
    while (t < tf) {
        double stop = tf, u;
        int steps, s;
        while (next_switch < n_dt && switches[next_switch] <= t) next_switch++;
        if (next_switch < n_dt && switches[next_switch] < stop) stop = switches[next_switch];
        if ((double)k * PERIOD < stop) stop = (double)k * PERIOD;
        if (stop - t > 0.0) {
            steps = (int)ceil((stop - t) / H_MAX);
            for (s = 0; s < steps; s++) {
                double a = t + (stop - t) * s / steps, b = t + (stop - t) * (s + 1) / steps;
                st = mintime_schedule_input_at(schedule, 0.5 * (a + b), &u, 1);
                if (st != MINTIME_STATUS_OK) return st;
                rk4_step(p, x, u, b - a);
            }
        }
        t = stop;
        if (t == (double)k * PERIOD) {
            /* A sample within 1e-9 s of tf is left to the final one. */
            if (t < tf - 1e-9 && n < MINTIME_MAX_SAMPLES - 1) push_sample(&n, t, x);
            k++;
        }
    }
    push_sample(&n, tf, x);
    *n_samples = n;
    return MINTIME_STATUS_OK;
}

/* A trial on the built-in plant when there is one, else on the C plant. */
static mintime_status run_trial(mintime_plant *plant, const acrobot_params *p, size_t trial,
                                const mintime_schedule *schedule, size_t *n_samples) {
    if (plant != NULL) {
        return mintime_plant_run(plant, trial, schedule, sample_times, sample_states, MINTIME_MAX_SAMPLES,
                                 n_samples);
    }
    return run_c_plant(p, schedule, n_samples);
}

/* |x(tf) - xf|_1 of the last trial. */
static double l1_miss(size_t n_samples, const double xf[N_STATES]) {
    double e = 0.0;
    int i;
    for (i = 0; i < N_STATES; i++) e += fabs(sample_states[(n_samples - 1) * N_STATES + i] - xf[i]);
    return e;
}

/* ---- the experiment ----------------------------------------------------- */

int main(int argc, char **argv) {
    const char *plant_kind = "rk4", *learner_kind = "paper";
    size_t max_trials = 5000, trial, n_guess = 0, n_samples = 0;
    int quiet = 0, rc = 0, a;
    const double x0[N_STATES] = {0.0, 0.0, 0.0, 0.0};
    const double xf[N_STATES] = {3.14159265358979323846, 0.0, 0.0, 0.0};
    const acrobot_params actual = {1.4, 1.4, 1.0, 0.5, 0.0, 1.0 / 6.0, 0.5, 9.81};
    double guess[MINTIME_MAX_INTERVALS], learned_tf = 0.0;
    mintime_model *model = NULL, *plant_model = NULL;
    mintime_schedule *initial = NULL, *schedule = NULL;
    mintime_solution *solution = NULL;
    mintime_learner *learner = NULL;
    mintime_plant *plant = NULL;
    mintime_solution_summary summary;
    mintime_pmp_summary pmp;
    mintime_trial_outcome outcome;
    bool converged = false;

    for (a = 1; a < argc; a++) {
        if (strcmp(argv[a], "--plant") == 0 && a + 1 < argc) {
            plant_kind = argv[++a];
        } else if (strcmp(argv[a], "--learner") == 0 && a + 1 < argc) {
            learner_kind = argv[++a];
        } else if (strcmp(argv[a], "--trials") == 0 && a + 1 < argc) {
            max_trials = (size_t)strtoul(argv[++a], NULL, 10);
        } else if (strcmp(argv[a], "--quiet") == 0) {
            quiet = 1;
        } else {
            fprintf(stderr, "usage: %s [--plant rk4|builtin] [--learner paper|exact] [--trials N] [--quiet]\n",
                    argv[0]);
            return 2;
        }
    }
    if (strcmp(plant_kind, "rk4") != 0 && strcmp(plant_kind, "builtin") != 0) {
        fprintf(stderr, "learn_acrobot: unknown plant '%s'\n", plant_kind);
        return 2;
    }
    if (strcmp(learner_kind, "paper") != 0 && strcmp(learner_kind, "exact") != 0) {
        fprintf(stderr, "learn_acrobot: unknown learner '%s'\n", learner_kind);
        return 2;
    }
    printf("mintime %s: plant %s, learner %s\n", mintime_version(), plant_kind, learner_kind);

    /* 1. The model-based solution on the nominal model. */
    CHECK(mintime_model_new_acrobot(&model));
    CHECK(mintime_acrobot_initial_guess(NULL, 0, &n_guess));
    CHECK(mintime_acrobot_initial_guess(guess, MINTIME_MAX_INTERVALS, &n_guess));
    CHECK(mintime_schedule_new(guess, &n_guess, 1, &initial));
    CHECK(mintime_solve_verified(model, x0, xf, N_STATES, initial, NULL, &solution));
    CHECK(mintime_solution_get_summary(solution, &summary));
    CHECK(mintime_solution_get_pmp(solution, &pmp));
    printf("nominal model: tf = %.17g s, %zu intervals, outcome %u, Pontryagin %s (max |H| %.2e)\n", summary.tf,
           summary.intervals, (unsigned)summary.outcome, pmp.verified ? "verified" : "NOT verified",
           pmp.hamiltonian_max);

    /* The plant. */
    if (strcmp(plant_kind, "builtin") == 0) {
        CHECK(mintime_model_new_acrobot(&plant_model));
        CHECK(mintime_model_set_param(plant_model, "m1", 1.4));
        CHECK(mintime_model_set_param(plant_model, "m2", 1.4));
        CHECK(mintime_plant_new_simulated(plant_model, x0, N_STATES, PERIOD, 0.0, 11, &plant));
    }

    /* The model-based schedule on the plant. */
    CHECK(mintime_solution_schedule(solution, &schedule));
    CHECK(run_trial(plant, &actual, 0, schedule, &n_samples));
    printf("model-based schedule on the plant: |x(tf) - xf|_1 = %.6f\n", l1_miss(n_samples, xf));
    mintime_schedule_free(schedule);
    schedule = NULL;

    /* 2. The learner, from the paper's initial guess. */
    CHECK(mintime_learner_new(model, x0, xf, N_STATES, initial,
                              strcmp(learner_kind, "exact") == 0 ? MINTIME_LEARNER_KIND_EXACT
                                                                 : MINTIME_LEARNER_KIND_PAPER,
                              NULL, &learner));

    /* 3. Trials. */
    for (trial = 0; trial < max_trials && !converged; trial++) {
        CHECK(mintime_learner_next_schedule(learner, &schedule));
        CHECK(run_trial(plant, &actual, trial, schedule, &n_samples));
        mintime_schedule_free(schedule);
        schedule = NULL;
        CHECK(mintime_learner_record(learner, sample_times, n_samples, sample_states, n_samples * N_STATES,
                                     &outcome));
        converged = outcome.converged;
        if (!quiet || converged || trial == 0) {
            printf("trial %4zu: tf %.9f s, %2zu intervals, |x(tf) - xf|_1 %.3e, step %.3e%s\n", outcome.trial,
                   outcome.tf, outcome.intervals, outcome.terminal_error_l1, outcome.step,
                   converged ? ", converged" : "");
        }
    }
    CHECK(mintime_learner_next_schedule(learner, &schedule));
    CHECK(mintime_schedule_tf(schedule, &learned_tf));
    printf("trials = %zu, converged = %s\n", trial, converged ? "yes" : "no");
    printf("learned tf = %.17g\n", learned_tf);

done:
    mintime_schedule_free(schedule);
    mintime_plant_free(plant);
    mintime_model_free(plant_model);
    mintime_learner_free(learner);
    mintime_solution_free(solution);
    mintime_schedule_free(initial);
    mintime_model_free(model);
    return rc;
}
