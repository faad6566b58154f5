/*
 * small_stack: every solve and learner call on a thread with a small stack.
 *
 *   small_stack [--stack KIB] [--bisect]
 *
 * Each step (one ABI call) runs on a new pthread whose stack the program
 * provides: KIB KiB (default 64) of mmap'd memory with a PROT_NONE guard
 * page below it, painted with a pattern before the thread starts. A stack
 * overflow hits the guard page and kills the process with SIGSEGV; a
 * failing call is reported with its status and message and makes the
 * program exit 1. After each step the untouched part of the painted stack
 * gives its high-water mark, printed as
 *
 *   stack <step> = <bytes> bytes
 *
 * (the thread's whole use: glibc's thread descriptor and static TLS at the
 * top of the stack, the thread start, the call and the callbacks).
 *
 * With --bisect each step is first run in forked children on stacks from
 * PTHREAD_STACK_MIN (glibc's smallest, 16 KiB) to KIB KiB, in pages, and
 * the smallest stack on which the call returns MINTIME_STATUS_OK is
 * printed as
 *
 *   smallest <step> = <KiB> KiB
 *
 * The last line is "N steps passed, 0 failed"; ffi/tests/c_programs.rs
 * runs it and checks the figures.
 */
#define _DEFAULT_SOURCE
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include "mintime.h"

#define PAINT 0xA5u
#define ACROBOT_N 4

/* ---- user plants --------------------------------------------------------- */

/* Double integrator: ẋ1 = x2, ẋ2 = u. */
static int di_drift(void *user, const double *x, double *xdot) {
    (void)user;
    xdot[0] = x[1];
    xdot[1] = 0.0;
    return 0;
}

static int di_input(void *user, const double *x, double *g) {
    (void)user;
    (void)x;
    g[0] = 0.0;
    g[1] = 1.0;
    return 0;
}

static int di_jacobian(void *user, const double *x, const double *u, double *jac) {
    (void)user;
    (void)x;
    (void)u;
    jac[0] = 0.0;
    jac[1] = 1.0;
    jac[2] = 0.0;
    jac[3] = 0.0;
    return 0;
}

/* The largest supported dimensions, 8 states and 2 inputs: four double
 * integrators, x = [p1 v1 p2 v2 p3 v3 p4 v4]; input 0 drives v1 and v3,
 * input 1 drives v2 and v4. */
#define BIG_N 8
#define BIG_R 2

static int big_drift(void *user, const double *x, double *xdot) {
    int i;
    (void)user;
    for (i = 0; i < BIG_N; i += 2) {
        xdot[i] = x[i + 1];
        xdot[i + 1] = 0.0;
    }
    return 0;
}

static int big_input(void *user, const double *x, double *g) {
    int i;
    (void)user;
    (void)x;
    for (i = 0; i < BIG_N * BIG_R; i++) g[i] = 0.0;
    g[1 * BIG_R + 0] = 1.0;
    g[3 * BIG_R + 1] = 1.0;
    g[5 * BIG_R + 0] = 1.0;
    g[7 * BIG_R + 1] = 1.0;
    return 0;
}

static int big_jacobian(void *user, const double *x, const double *u, double *jac) {
    int i;
    (void)user;
    (void)x;
    (void)u;
    for (i = 0; i < BIG_N * BIG_N; i++) jac[i] = 0.0;
    for (i = 0; i < BIG_N; i += 2) jac[i * BIG_N + i + 1] = 1.0;
    return 0;
}

/* ---- the steps ----------------------------------------------------------- */

static double sample_times[MINTIME_MAX_SAMPLES];
static double sample_states[MINTIME_MAX_SAMPLES * BIG_N];

typedef struct {
    mintime_model *acrobot, *actual, *di, *big;
    mintime_settings *settings;
    mintime_schedule *guess, *di_guess, *big_guess, *next;
    mintime_solution *solution, *verified, *di_solution, *big_solution;
    mintime_learner *paper, *exact, *di_learner;
    mintime_plant *plant, *di_plant;
    mintime_pmp_summary pmp;
    mintime_trial_outcome outcome;
    size_t n_samples;
} context;

static const double ACROBOT_X0[ACROBOT_N] = {0.0, 0.0, 0.0, 0.0};
static const double ACROBOT_XF[ACROBOT_N] = {3.14159265358979323846, 0.0, 0.0, 0.0};
static const double DI_X0[2] = {1.0, 0.0};
static const double DI_XF[2] = {0.0, 0.0};
static const double BIG_X0[BIG_N] = {1.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0};
static const double BIG_XF[BIG_N] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};

static mintime_status solve_acrobot(context *c) {
    return mintime_solve(c->acrobot, ACROBOT_X0, ACROBOT_XF, ACROBOT_N, c->guess, NULL, &c->solution);
}
static mintime_status solve_verified_acrobot(context *c) {
    return mintime_solve_verified(c->acrobot, ACROBOT_X0, ACROBOT_XF, ACROBOT_N, c->guess, NULL, &c->verified);
}
static mintime_status check_acrobot(context *c) {
    mintime_schedule *s = NULL;
    mintime_status st = mintime_solution_schedule(c->verified, &s);
    if (st != MINTIME_STATUS_OK) return st;
    st = mintime_check(c->acrobot, ACROBOT_X0, ACROBOT_XF, ACROBOT_N, s, NULL, &c->pmp);
    mintime_schedule_free(s);
    return st;
}
static mintime_status solve_paper_strategy_acrobot(context *c) {
    mintime_solution *s = NULL;
    mintime_status st =
        mintime_solve(c->acrobot, ACROBOT_X0, ACROBOT_XF, ACROBOT_N, c->guess, c->settings, &s);
    mintime_solution_free(s);
    return st;
}
static mintime_status solve_verified_di(context *c) {
    return mintime_solve_verified(c->di, DI_X0, DI_XF, 2, c->di_guess, NULL, &c->di_solution);
}
static mintime_status check_di(context *c) {
    mintime_schedule *s = NULL;
    mintime_status st = mintime_solution_schedule(c->di_solution, &s);
    if (st != MINTIME_STATUS_OK) return st;
    st = mintime_check(c->di, DI_X0, DI_XF, 2, s, NULL, &c->pmp);
    mintime_schedule_free(s);
    return st;
}
static mintime_status solve_verified_big(context *c) {
    return mintime_solve_verified(c->big, BIG_X0, BIG_XF, BIG_N, c->big_guess, NULL, &c->big_solution);
}
static mintime_status check_big(context *c) {
    return mintime_check(c->big, BIG_X0, BIG_XF, BIG_N, c->big_guess, NULL, &c->pmp);
}
static mintime_status learner_new_paper(context *c) {
    return mintime_learner_new(c->acrobot, ACROBOT_X0, ACROBOT_XF, ACROBOT_N, c->guess, MINTIME_LEARNER_KIND_PAPER,
                               NULL, &c->paper);
}
static mintime_status learner_new_exact(context *c) {
    return mintime_learner_new(c->acrobot, ACROBOT_X0, ACROBOT_XF, ACROBOT_N, c->guess, MINTIME_LEARNER_KIND_EXACT,
                               NULL, &c->exact);
}
static mintime_status learner_new_di(context *c) {
    return mintime_learner_new(c->di, DI_X0, DI_XF, 2, c->di_guess, MINTIME_LEARNER_KIND_PAPER, NULL,
                               &c->di_learner);
}
static mintime_status plant_new(context *c) {
    mintime_status st = mintime_plant_new_simulated(c->actual, ACROBOT_X0, ACROBOT_N, 0.01, 0.0, 11, &c->plant);
    if (st != MINTIME_STATUS_OK) return st;
    return mintime_plant_new_simulated(c->di, DI_X0, 2, 0.001, 0.0, 3, &c->di_plant);
}
static mintime_status next_paper(context *c) {
    mintime_schedule_free(c->next);
    c->next = NULL;
    return mintime_learner_next_schedule(c->paper, &c->next);
}
static mintime_status next_exact(context *c) {
    mintime_schedule_free(c->next);
    c->next = NULL;
    return mintime_learner_next_schedule(c->exact, &c->next);
}
static mintime_status next_di(context *c) {
    mintime_schedule_free(c->next);
    c->next = NULL;
    return mintime_learner_next_schedule(c->di_learner, &c->next);
}
static mintime_status plant_run(context *c) {
    return mintime_plant_run(c->plant, 0, c->next, sample_times, sample_states, MINTIME_MAX_SAMPLES, &c->n_samples);
}
static mintime_status di_plant_run(context *c) {
    return mintime_plant_run(c->di_plant, 0, c->next, sample_times, sample_states, MINTIME_MAX_SAMPLES,
                             &c->n_samples);
}
static mintime_status record_paper(context *c) {
    return mintime_learner_record(c->paper, sample_times, c->n_samples, sample_states, c->n_samples * ACROBOT_N,
                                  &c->outcome);
}
static mintime_status record_exact(context *c) {
    return mintime_learner_record(c->exact, sample_times, c->n_samples, sample_states, c->n_samples * ACROBOT_N,
                                  &c->outcome);
}
static mintime_status record_di(context *c) {
    return mintime_learner_record(c->di_learner, sample_times, c->n_samples, sample_states, c->n_samples * 2,
                                  &c->outcome);
}

typedef struct {
    const char *name;
    mintime_status (*run)(context *);
} step;

/* In order: later steps use what earlier ones made. */
static const step STEPS[] = {
    {"mintime_solve(acrobot)", solve_acrobot},
    {"mintime_solve_verified(acrobot)", solve_verified_acrobot},
    {"mintime_check(acrobot)", check_acrobot},
    {"mintime_solve(acrobot, paper strategy)", solve_paper_strategy_acrobot},
    {"mintime_solve_verified(user 2x1)", solve_verified_di},
    {"mintime_check(user 2x1)", check_di},
    {"mintime_solve_verified(user 8x2)", solve_verified_big},
    {"mintime_check(user 8x2)", check_big},
    {"mintime_learner_new(paper, acrobot)", learner_new_paper},
    {"mintime_learner_new(exact, acrobot)", learner_new_exact},
    {"mintime_learner_new(paper, user 2x1)", learner_new_di},
    {"mintime_plant_new_simulated", plant_new},
    {"mintime_learner_next_schedule(paper)", next_paper},
    {"mintime_plant_run(acrobot)", plant_run},
    {"mintime_learner_record(paper, acrobot)", record_paper},
    {"mintime_learner_next_schedule(exact)", next_exact},
    {"mintime_plant_run(acrobot, exact)", plant_run},
    {"mintime_learner_record(exact, acrobot)", record_exact},
    {"mintime_learner_next_schedule(user 2x1)", next_di},
    {"mintime_plant_run(user 2x1)", di_plant_run},
    {"mintime_learner_record(paper, user 2x1)", record_di},
};

/* ---- running a step on a small stack ------------------------------------- */

typedef struct {
    const step *step;
    context *ctx;
    mintime_status status;
} job;

static void *thread_main(void *arg) {
    job *j = (job *)arg;
    j->status = j->step->run(j->ctx);
    return NULL;
}

/* Runs `s` on a new thread with a stack of `bytes` (a multiple of the page
 * size) above a guard page; writes the high-water mark to *used. */
static int run_on_stack(const step *s, context *ctx, size_t bytes, mintime_status *status, size_t *used) {
    const size_t page = (size_t)sysconf(_SC_PAGESIZE);
    unsigned char *map, *stack;
    pthread_attr_t attr;
    pthread_t thread;
    job j = {s, ctx, MINTIME_STATUS_PANIC};
    size_t i;
    int rc;

    map = mmap(NULL, bytes + page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (map == MAP_FAILED) return -1;
    if (mprotect(map, page, PROT_NONE) != 0) return -1;
    stack = map + page;
    memset(stack, PAINT, bytes);
    if (pthread_attr_init(&attr) != 0) return -1;
    if (pthread_attr_setstack(&attr, stack, bytes) != 0) return -1;
    rc = pthread_create(&thread, &attr, thread_main, &j);
    pthread_attr_destroy(&attr);
    if (rc != 0) return -1;
    if (pthread_join(thread, NULL) != 0) return -1;
    for (i = 0; i < bytes && stack[i] == PAINT; i++) {
    }
    *used = bytes - i;
    *status = j.status;
    munmap(map, bytes + page);
    return 0;
}

/* Whether `s` returns OK on a stack of `bytes`, in a forked child (the
 * parent's handles are left as they were). */
static int works_on(const step *s, context *ctx, size_t bytes) {
    int wstatus = 0;
    pid_t pid;
    fflush(stdout);
    fflush(stderr);
    pid = fork();
    if (pid < 0) return -1;
    if (pid == 0) {
        mintime_status st = MINTIME_STATUS_PANIC;
        size_t used = 0;
        if (run_on_stack(s, ctx, bytes, &st, &used) != 0) _exit(3);
        _exit(st == MINTIME_STATUS_OK ? 0 : 1);
    }
    if (waitpid(pid, &wstatus, 0) != pid) return -1;
    return WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 0;
}

static void print_last_error(const char *what, mintime_status st) {
    char message[512];
    size_t len = 0;
    if (mintime_last_error(message, sizeof message, &len) != MINTIME_STATUS_OK) message[0] = '\0';
    fprintf(stderr, "small_stack: %s: %s: %s\n", what, mintime_status_name(st), message);
}

#define SETUP(call)                                 \
    do {                                            \
        mintime_status setup_ = (call);             \
        if (setup_ != MINTIME_STATUS_OK) {          \
            print_last_error(#call, setup_);        \
            return 1;                               \
        }                                           \
    } while (0)

int main(int argc, char **argv) {
    const size_t page = (size_t)sysconf(_SC_PAGESIZE);
    size_t stack_kib = 64, n_guess = 0, i, passed = 0, failed = 0;
    int bisect = 0, a;
    double guess[MINTIME_MAX_INTERVALS];
    const double di_guess[2] = {-0.5, 0.5};
    const size_t di_counts[1] = {2};
    const double big_guess[4] = {-1.0, 1.0, -1.0, 1.0};
    const size_t big_counts[2] = {2, 2};
    const double di_lo[1] = {-1.0}, di_hi[1] = {1.0};
    const double big_lo[2] = {-1.0, -1.0}, big_hi[2] = {1.0, 1.0};
    mintime_callbacks di = {NULL, di_drift, di_input, di_jacobian};
    mintime_callbacks big = {NULL, big_drift, big_input, big_jacobian};
    context c;

    for (a = 1; a < argc; a++) {
        if (strcmp(argv[a], "--stack") == 0 && a + 1 < argc) {
            stack_kib = (size_t)strtoul(argv[++a], NULL, 10);
        } else if (strcmp(argv[a], "--bisect") == 0) {
            bisect = 1;
        } else {
            fprintf(stderr, "usage: %s [--stack KIB] [--bisect]\n", argv[0]);
            return 2;
        }
    }
    if (stack_kib * 1024 < (size_t)PTHREAD_STACK_MIN || (stack_kib * 1024) % page != 0) {
        fprintf(stderr, "small_stack: --stack %zu: not a multiple of the page size or below PTHREAD_STACK_MIN\n",
                stack_kib);
        return 2;
    }

    memset(&c, 0, sizeof c);
    SETUP(mintime_model_new_acrobot(&c.acrobot));
    SETUP(mintime_model_new_acrobot(&c.actual));
    SETUP(mintime_model_set_param(c.actual, "m1", 1.4));
    SETUP(mintime_model_set_param(c.actual, "m2", 1.4));
    SETUP(mintime_model_new_user(2, 1, di_lo, di_hi, &di, &c.di));
    SETUP(mintime_model_new_user(BIG_N, BIG_R, big_lo, big_hi, &big, &c.big));
    SETUP(mintime_settings_new(&c.settings));
    SETUP(mintime_settings_set_strategy(c.settings, MINTIME_STRATEGY_PAPER));
    SETUP(mintime_settings_set_max_iterations(c.settings, 300));
    SETUP(mintime_acrobot_initial_guess(guess, MINTIME_MAX_INTERVALS, &n_guess));
    SETUP(mintime_schedule_new(guess, &n_guess, 1, &c.guess));
    SETUP(mintime_schedule_new(di_guess, di_counts, 1, &c.di_guess));
    SETUP(mintime_schedule_new(big_guess, big_counts, BIG_R, &c.big_guess));

    printf("mintime %s: steps on a %zu KiB stack%s\n", mintime_version(), stack_kib,
           bisect ? ", with bisection" : "");
    for (i = 0; i < sizeof STEPS / sizeof STEPS[0]; i++) {
        const step *s = &STEPS[i];
        mintime_status st = MINTIME_STATUS_PANIC;
        size_t used = 0;
        if (bisect) {
            /* The smallest stack, in pages, on which the step succeeds. */
            size_t lo = ((size_t)PTHREAD_STACK_MIN + page - 1) / page, hi = stack_kib * 1024 / page;
            if (works_on(s, &c, hi * page) != 1) {
                fprintf(stderr, "small_stack: %s fails on %zu KiB\n", s->name, stack_kib);
                failed++;
                continue;
            }
            while (lo < hi) {
                size_t mid = lo + (hi - lo) / 2;
                int w = works_on(s, &c, mid * page);
                if (w < 0) {
                    fprintf(stderr, "small_stack: fork failed\n");
                    return 1;
                }
                if (w) {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            printf("smallest %s = %zu KiB\n", s->name, hi * page / 1024);
        }
        if (run_on_stack(s, &c, stack_kib * 1024, &st, &used) != 0) {
            fprintf(stderr, "small_stack: could not run a thread on a %zu KiB stack\n", stack_kib);
            return 1;
        }
        printf("stack %s = %zu bytes\n", s->name, used);
        if (st == MINTIME_STATUS_OK) {
            passed++;
        } else {
            print_last_error(s->name, st);
            failed++;
        }
    }

    mintime_schedule_free(c.next);
    mintime_plant_free(c.di_plant);
    mintime_plant_free(c.plant);
    mintime_learner_free(c.di_learner);
    mintime_learner_free(c.exact);
    mintime_learner_free(c.paper);
    mintime_solution_free(c.big_solution);
    mintime_solution_free(c.di_solution);
    mintime_solution_free(c.verified);
    mintime_solution_free(c.solution);
    mintime_schedule_free(c.big_guess);
    mintime_schedule_free(c.di_guess);
    mintime_schedule_free(c.guess);
    mintime_settings_free(c.settings);
    mintime_model_free(c.big);
    mintime_model_free(c.di);
    mintime_model_free(c.actual);
    mintime_model_free(c.acrobot);
    printf("%zu steps passed, %zu failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
