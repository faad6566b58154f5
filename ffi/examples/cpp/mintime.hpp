// mintime.hpp: a small C++17 RAII wrapper over the mintime C ABI.
//
// Every handle is a std::unique_ptr with the matching _free as deleter;
// every failing call throws mintime::Error with the status and the
// library's (thread-local) last error message. Header-only; link with
// -lmintime as for C.
//
// User plants: derive from mintime::UserPlant and implement drift, input
// matrix and Jacobian. The trampolines catch every exception (none may
// cross the C ABI) and report it as callback code -1; the plant object must
// outlive the Model and everything made from it.
#ifndef MINTIME_HPP
#define MINTIME_HPP

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "mintime.h"

namespace mintime {

/// The thread's last error message.
inline std::string last_error_message() {
    size_t len = 0;
    if (mintime_last_error(nullptr, 0, &len) != MINTIME_STATUS_OK || len == 0) return {};
    std::string message(len, '\0');
    if (mintime_last_error(&message[0], message.size(), &len) != MINTIME_STATUS_OK) return {};
    message.resize(len - 1);  // drop the NUL
    return message;
}

/// A failed call: its status and message.
class Error : public std::runtime_error {
public:
    Error(mintime_status status, const std::string& message)
        : std::runtime_error(std::string(mintime_status_name(status)) + ": " + message), status_(status) {}
    mintime_status status() const noexcept { return status_; }

private:
    mintime_status status_;
};

/// Throws unless `status` is MINTIME_STATUS_OK.
inline void check(mintime_status status) {
    if (status != MINTIME_STATUS_OK) throw Error(status, last_error_message());
}

template <class T, void (*Free)(T*)>
struct Deleter {
    void operator()(T* p) const noexcept { Free(p); }
};

template <class T, void (*Free)(T*)>
using Handle = std::unique_ptr<T, Deleter<T, Free>>;

/// A bang-bang schedule.
class Schedule {
public:
    explicit Schedule(mintime_schedule* raw) : h_(raw) {}

    /// One input's signed intervals (+ at u_max, − at u_min).
    static Schedule from_signed(const std::vector<double>& signed_intervals) {
        const size_t counts[1] = {signed_intervals.size()};
        mintime_schedule* raw = nullptr;
        check(mintime_schedule_new(signed_intervals.data(), counts, 1, &raw));
        return Schedule(raw);
    }

    double tf() const {
        double tf = 0.0;
        check(mintime_schedule_tf(get(), &tf));
        return tf;
    }

    std::vector<double> signed_intervals(size_t input = 0) const {
        size_t len = 0;
        check(mintime_schedule_signed(get(), input, nullptr, 0, &len));
        std::vector<double> out(len);
        check(mintime_schedule_signed(get(), input, out.data(), out.size(), &len));
        return out;
    }

    size_t inputs() const {
        size_t r = 0, n = 0;
        check(mintime_schedule_dims(get(), &r, &n));
        return r;
    }

    /// The input vector at time t (the later interval at a switch).
    std::vector<double> input_at(double t) const {
        std::vector<double> u(inputs());
        check(mintime_schedule_input_at(get(), t, u.data(), u.size()));
        return u;
    }

    /// The input vector of tick k of a loop with period T (t = k T).
    std::vector<double> input_at_tick(std::uint64_t tick, double period) const {
        std::vector<double> u(inputs());
        check(mintime_schedule_input_at_tick(get(), tick, period, u.data(), u.size()));
        return u;
    }

    /// Ticks of period T that start before tf.
    std::uint64_t tick_count(double period) const {
        std::uint64_t n = 0;
        check(mintime_schedule_tick_count(get(), period, &n));
        return n;
    }

    const mintime_schedule* get() const noexcept { return h_.get(); }

private:
    Handle<mintime_schedule, mintime_schedule_free> h_;
};

/// A user plant's dynamics, for Model::user.
class UserPlant {
public:
    virtual ~UserPlant() = default;
    /// f(x): N values.
    virtual void drift(const double* x, double* xdot) = 0;
    /// G(x): N x R values, row-major.
    virtual void input_matrix(const double* x, double* g) = 0;
    /// d(f + G u)/dx: N x N values, row-major.
    virtual void jacobian(const double* x, const double* u, double* jac) = 0;
};

namespace detail {
inline int drift(void* user, const double* x, double* xdot) noexcept {
    try {
        static_cast<UserPlant*>(user)->drift(x, xdot);
        return 0;
    } catch (...) {
        return -1;
    }
}
inline int input_matrix(void* user, const double* x, double* g) noexcept {
    try {
        static_cast<UserPlant*>(user)->input_matrix(x, g);
        return 0;
    } catch (...) {
        return -1;
    }
}
inline int jacobian(void* user, const double* x, const double* u, double* jac) noexcept {
    try {
        static_cast<UserPlant*>(user)->jacobian(x, u, jac);
        return 0;
    } catch (...) {
        return -1;
    }
}
}  // namespace detail

/// A plant model.
class Model {
public:
    /// The acrobot with the paper's nominal parameters.
    static Model acrobot() {
        mintime_model* raw = nullptr;
        check(mintime_model_new_acrobot(&raw));
        return Model(raw);
    }

    /// A user plant with n states and u_min.size() inputs.
    static Model user(size_t n_states, const std::vector<double>& u_min, const std::vector<double>& u_max,
                      UserPlant& plant) {
        if (u_min.size() != u_max.size()) throw Error(MINTIME_STATUS_DIMENSION_MISMATCH, "u_min and u_max differ");
        const mintime_callbacks callbacks = {&plant, detail::drift, detail::input_matrix, detail::jacobian};
        mintime_model* raw = nullptr;
        check(mintime_model_new_user(n_states, u_min.size(), u_min.data(), u_max.data(), &callbacks, &raw));
        return Model(raw);
    }

    void set_param(const std::string& name, double value) {
        check(mintime_model_set_param(h_.get(), name.c_str(), value));
    }

    double param(const std::string& name) const {
        double v = 0.0;
        check(mintime_model_get_param(get(), name.c_str(), &v));
        return v;
    }

    size_t states() const {
        size_t n = 0, r = 0;
        check(mintime_model_dims(get(), &n, &r));
        return n;
    }

    const mintime_model* get() const noexcept { return h_.get(); }

private:
    explicit Model(mintime_model* raw) : h_(raw) {}
    Handle<mintime_model, mintime_model_free> h_;
};

/// Solver and learner settings (the defaults until changed).
class Settings {
public:
    Settings() {
        mintime_settings* raw = nullptr;
        check(mintime_settings_new(&raw));
        h_.reset(raw);
    }
    Settings& strategy(mintime_strategy s) {
        check(mintime_settings_set_strategy(h_.get(), s));
        return *this;
    }
    Settings& gains(double k_r, double k_n) {
        check(mintime_settings_set_gains(h_.get(), k_r, k_n));
        return *this;
    }
    Settings& max_iterations(size_t n) {
        check(mintime_settings_set_max_iterations(h_.get(), n));
        return *this;
    }
    const mintime_settings* get() const noexcept { return h_.get(); }

private:
    Handle<mintime_settings, mintime_settings_free> h_;
};

/// The result of a search.
class Solution {
public:
    explicit Solution(mintime_solution* raw) : h_(raw) {}

    mintime_solution_summary summary() const {
        mintime_solution_summary s;
        check(mintime_solution_get_summary(h_.get(), &s));
        return s;
    }

    /// The Pontryagin report (solutions of solve_verified only).
    mintime_pmp_summary pmp() const {
        mintime_pmp_summary p;
        check(mintime_solution_get_pmp(h_.get(), &p));
        return p;
    }

    Schedule schedule() const {
        mintime_schedule* raw = nullptr;
        check(mintime_solution_schedule(h_.get(), &raw));
        return Schedule(raw);
    }

private:
    Handle<mintime_solution, mintime_solution_free> h_;
};

inline Solution solve(const Model& model, const std::vector<double>& x0, const std::vector<double>& xf,
                      const Schedule& initial, const Settings* settings = nullptr, bool verified = false) {
    if (x0.size() != xf.size()) throw Error(MINTIME_STATUS_DIMENSION_MISMATCH, "x0 and xf differ in length");
    mintime_solution* raw = nullptr;
    auto fn = verified ? mintime_solve_verified : mintime_solve;
    check(fn(model.get(), x0.data(), xf.data(), x0.size(), initial.get(), settings ? settings->get() : nullptr,
             &raw));
    return Solution(raw);
}

/// The paper's 13-interval initial guess for the acrobot.
inline std::vector<double> acrobot_initial_guess() {
    size_t len = 0;
    check(mintime_acrobot_initial_guess(nullptr, 0, &len));
    std::vector<double> out(len);
    check(mintime_acrobot_initial_guess(out.data(), out.size(), &len));
    return out;
}

/// Measured samples of one trial: times, and states row-major.
struct Trajectory {
    std::vector<double> times;
    std::vector<double> states;
};

/// Learning from measured trials.
class Learner {
public:
    Learner(const Model& model, const std::vector<double>& x0, const std::vector<double>& xf,
            const Schedule& initial, mintime_learner_kind kind, const Settings* settings = nullptr)
        : n_(x0.size()) {
        if (x0.size() != xf.size()) throw Error(MINTIME_STATUS_DIMENSION_MISMATCH, "x0 and xf differ in length");
        mintime_learner* raw = nullptr;
        check(mintime_learner_new(model.get(), x0.data(), xf.data(), x0.size(), initial.get(), kind,
                                  settings ? settings->get() : nullptr, &raw));
        h_.reset(raw);
    }

    Schedule next_schedule() const {
        mintime_schedule* raw = nullptr;
        check(mintime_learner_next_schedule(h_.get(), &raw));
        return Schedule(raw);
    }

    mintime_trial_outcome record(const Trajectory& measured) {
        mintime_trial_outcome outcome;
        check(mintime_learner_record(h_.get(), measured.times.data(), measured.times.size(),
                                     measured.states.data(), measured.states.size(), &outcome));
        return outcome;
    }

private:
    size_t n_;
    Handle<mintime_learner, mintime_learner_free> h_;
};

/// The library's simulated plant.
class SimulatedPlant {
public:
    SimulatedPlant(const Model& model, const std::vector<double>& x0, double period, double noise,
                   std::uint64_t seed)
        : n_(x0.size()) {
        mintime_plant* raw = nullptr;
        check(mintime_plant_new_simulated(model.get(), x0.data(), x0.size(), period, noise, seed, &raw));
        h_.reset(raw);
    }

    /// Runs a trial; the buffers grow to fit (query-length convention).
    void run(size_t trial, const Schedule& schedule, Trajectory& out) {
        size_t n = 0;
        if (!out.times.empty()) {
            out.states.resize(out.times.size() * n_);
            const mintime_status st = mintime_plant_run(h_.get(), trial, schedule.get(), out.times.data(),
                                                        out.states.data(), out.times.size(), &n);
            if (st != MINTIME_STATUS_BUFFER_TOO_SMALL) {
                check(st);
                out.times.resize(n);
                out.states.resize(n * n_);
                return;
            }
        } else {
            check(mintime_plant_run(h_.get(), trial, schedule.get(), nullptr, nullptr, 0, &n));
        }
        out.times.resize(n);
        out.states.resize(n * n_);
        check(mintime_plant_run(h_.get(), trial, schedule.get(), out.times.data(), out.states.data(),
                                out.times.size(), &n));
    }

private:
    size_t n_;
    Handle<mintime_plant, mintime_plant_free> h_;
};

}  // namespace mintime

#endif  // MINTIME_HPP
