/*
 * double_integrator: a user plant given through C callbacks.
 *
 * ẋ1 = x2, ẋ2 = u, |u| ≤ 1, from (1, 0) to the origin in minimum time. The
 * closed form: full brake then full throttle, u = −1 on [0, 1), u = +1 on
 * [1, 2], tf = 2. The program solves it through the ABI, checks the answer
 * against Pontryagin's principle, prints the input of a 100 Hz loop around
 * the switch, and exits non-zero unless tf and the switch are within 1e-6.
 */
#include <math.h>
#include <stdio.h>

#include "mintime.h"

/* Counts the callback calls, through the user pointer. */
typedef struct {
    unsigned long calls;
} plant_data;

static int drift(void *user, const double *x, double *xdot) {
    ((plant_data *)user)->calls++;
    xdot[0] = x[1];
    xdot[1] = 0.0;
    return 0;
}

static int input_matrix(void *user, const double *x, double *g) {
    (void)x;
    ((plant_data *)user)->calls++;
    g[0] = 0.0; /* row-major N x R: g[i * R + j] */
    g[1] = 1.0;
    return 0;
}

static int jacobian(void *user, const double *x, const double *u, double *jac) {
    (void)x;
    (void)u;
    ((plant_data *)user)->calls++;
    jac[0] = 0.0; /* row-major N x N: jac[i * N + k] = d(f + G u)_i / dx_k */
    jac[1] = 1.0;
    jac[2] = 0.0;
    jac[3] = 0.0;
    return 0;
}

static int fail(const char *what, mintime_status status) {
    char message[512];
    size_t len = 0;
    if (mintime_last_error(message, sizeof message, &len) != MINTIME_STATUS_OK) message[0] = '\0';
    fprintf(stderr, "double_integrator: %s: %s: %s\n", what, mintime_status_name(status), message);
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

int main(void) {
    plant_data data = {0};
    const mintime_callbacks callbacks = {&data, drift, input_matrix, jacobian};
    const double u_min[1] = {-1.0}, u_max[1] = {1.0};
    const double x0[2] = {1.0, 0.0}, xf[2] = {0.0, 0.0};
    const double guess[2] = {-0.5, 0.5};
    const size_t counts[1] = {2};
    double dt[MINTIME_MAX_INTERVALS], u = 0.0;
    size_t n_dt = 0;
    uint64_t ticks = 0, k;
    int rc = 0;
    mintime_model *model = NULL;
    mintime_schedule *initial = NULL, *schedule = NULL;
    mintime_solution *solution = NULL;
    mintime_solution_summary summary;
    mintime_pmp_summary pmp;

    CHECK(mintime_model_new_user(2, 1, u_min, u_max, &callbacks, &model));
    CHECK(mintime_schedule_new(guess, counts, 1, &initial));
    CHECK(mintime_solve_verified(model, x0, xf, 2, initial, NULL, &solution));
    CHECK(mintime_solution_get_summary(solution, &summary));
    CHECK(mintime_solution_get_pmp(solution, &pmp));
    CHECK(mintime_solution_schedule(solution, &schedule));
    CHECK(mintime_schedule_signed(schedule, 0, dt, MINTIME_MAX_INTERVALS, &n_dt));
    printf("tf = %.17g\n", summary.tf);
    printf("switch = %.17g\n", n_dt > 0 ? fabs(dt[0]) : -1.0);
    printf("intervals = %zu, outcome %u, terminal error %.3e, %lu callback calls\n", n_dt,
           (unsigned)summary.outcome, summary.terminal_error, data.calls);
    printf("Pontryagin: %s, max |H| = %.3e, lambda(0) = (%.9f, %.9f)\n", pmp.verified ? "verified" : "NOT verified",
           pmp.hamiltonian_max, pmp.lambda0[0], pmp.lambda0[1]);

    /* A 100 Hz loop: tick k takes the input at t = k * 0.01. */
    CHECK(mintime_schedule_tick_count(schedule, 0.01, &ticks));
    printf("100 Hz loop: %llu ticks;", (unsigned long long)ticks);
    for (k = 98; k <= 102; k++) {
        CHECK(mintime_schedule_input_at_tick(schedule, k, 0.01, &u, 1));
        printf(" u[%llu] = %+.0f", (unsigned long long)k, u);
    }
    printf("\n");

    if (n_dt != 2 || fabs(summary.tf - 2.0) > 1e-6 || fabs(fabs(dt[0]) - 1.0) > 1e-6 || dt[0] >= 0.0 ||
        !pmp.verified) {
        fprintf(stderr, "double_integrator: the solution is not the closed form (tf = 2, switch at 1)\n");
        rc = 1;
    }

done:
    mintime_schedule_free(schedule);
    mintime_solution_free(solution);
    mintime_schedule_free(initial);
    mintime_model_free(model);
    return rc;
}
