// learn_acrobot (C++): the learning experiment through the RAII wrapper.
//
// Nominal acrobot model, the library's simulated "actual" plant
// (m1 = m2 = 1.4, sampled at 100 Hz), the exact learner from the paper's
// initial guess; then the learned schedule as a 100 Hz control loop sees
// it, a user plant (double integrator) through a C++ class, and an error
// caught as an exception. Prints "learned tf = <%.17g>" last but one line.
#include <cmath>
#include <cstdio>

#include "mintime.hpp"

namespace {

// ẋ1 = x2, ẋ2 = u.
class DoubleIntegrator : public mintime::UserPlant {
public:
    void drift(const double* x, double* xdot) override {
        xdot[0] = x[1];
        xdot[1] = 0.0;
    }
    void input_matrix(const double*, double* g) override {
        g[0] = 0.0;
        g[1] = 1.0;
    }
    void jacobian(const double*, const double*, double* jac) override {
        jac[0] = 0.0;
        jac[1] = 1.0;
        jac[2] = 0.0;
        jac[3] = 0.0;
    }
};

int run() {
    const std::vector<double> x0 = {0.0, 0.0, 0.0, 0.0};
    const std::vector<double> xf = {3.14159265358979323846, 0.0, 0.0, 0.0};
    const mintime::Model model = mintime::Model::acrobot();
    const mintime::Schedule guess = mintime::Schedule::from_signed(mintime::acrobot_initial_guess());

    const mintime::Solution nominal = mintime::solve(model, x0, xf, guess, nullptr, true);
    const mintime_solution_summary s = nominal.summary();
    std::printf("nominal model: tf = %.17g s, %zu intervals, Pontryagin %s\n", s.tf, s.intervals,
                nominal.pmp().verified ? "verified" : "NOT verified");

    mintime::Model actual = mintime::Model::acrobot();
    actual.set_param("m1", 1.4);
    actual.set_param("m2", 1.4);
    mintime::SimulatedPlant plant(actual, x0, 0.01, 0.0, 11);

    mintime::Learner learner(model, x0, xf, guess, MINTIME_LEARNER_KIND_EXACT);
    mintime::Trajectory measured;
    bool converged = false;
    size_t trial = 0;
    for (; trial < 30 && !converged; ++trial) {
        const mintime::Schedule schedule = learner.next_schedule();
        plant.run(trial, schedule, measured);
        const mintime_trial_outcome o = learner.record(measured);
        converged = o.converged;
        std::printf("trial %zu: tf %.9f s, %zu intervals, |x(tf) - xf|_1 %.3e%s\n", o.trial, o.tf, o.intervals,
                    o.terminal_error_l1, converged ? ", converged" : "");
    }
    const mintime::Schedule learned = learner.next_schedule();

    // The learned schedule in a 100 Hz loop: the ticks where the torque flips.
    const double period = 0.01;
    const std::uint64_t ticks = learned.tick_count(period);
    double previous = learned.input_at_tick(0, period)[0];
    std::printf("100 Hz loop, %llu ticks: tick 0 u = %+.0f", static_cast<unsigned long long>(ticks), previous);
    for (std::uint64_t k = 1; k < ticks; ++k) {
        const double u = learned.input_at_tick(k, period)[0];
        if (u != previous) std::printf(", tick %llu u = %+.0f", static_cast<unsigned long long>(k), u);
        previous = u;
    }
    std::printf("\n");

    // A user plant through a C++ class.
    DoubleIntegrator di;
    const mintime::Model di_model = mintime::Model::user(2, {-1.0}, {1.0}, di);
    const mintime::Solution di_solution =
        mintime::solve(di_model, {1.0, 0.0}, {0.0, 0.0}, mintime::Schedule::from_signed({-0.5, 0.5}));
    std::printf("double integrator: tf = %.12f (closed form 2)\n", di_solution.summary().tf);

    // Errors are exceptions with the status and the message.
    try {
        actual.set_param("mass", 1.0);
    } catch (const mintime::Error& e) {
        std::printf("caught: %s\n", e.what());
    }

    std::printf("trials = %zu, converged = %s\n", trial, converged ? "yes" : "no");
    std::printf("learned tf = %.17g\n", learned.tf());
    const bool ok = converged && std::fabs(di_solution.summary().tf - 2.0) < 1e-6;
    std::printf("%s\n", ok ? "ok" : "FAILED");
    return ok ? 0 : 1;
}

}  // namespace

int main() {
    try {
        return run();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "learn_acrobot: %s\n", e.what());
        return 1;
    }
}
