//! What the models' tests share: central differences of a model's
//! dynamics in the state and in its identified parameters, RK4 steps for
//! power balances, the energy of a double pendulum from the Cartesian
//! kinematics of its centres of mass, and the default task's verified
//! solve.

use nalgebra::{SMatrix, SVector};

use crate::family::Family;
use crate::learn::Identifiable;
use crate::pmp::{solve_verified, PmpSettings};
use crate::solver::{Problem, Settings, Status};
use crate::ControlAffine;

/// `∂(f + G u)/∂x` by five-point central differences.
pub fn fd_jacobian<M, const N: usize, const R: usize>(
    m: &M,
    x: &SVector<f64, N>,
    u: &SVector<f64, R>,
) -> SMatrix<f64, N, N>
where
    M: ControlAffine<f64, N, R>,
{
    let mut j = SMatrix::<f64, N, N>::zeros();
    for c in 0..N {
        // Five points (error O(h⁴)): near a singular mass matrix the third
        // derivatives reach 1e4, which the three-point difference's h²/6
        // turned into errors above the check's tolerance.
        let h = 1e-4 * (1.0 + x[c].abs());
        let at = |k: f64| {
            let mut xk = *x;
            xk[c] += k * h;
            m.dynamics(&xk, u).unwrap()
        };
        let d = ((at(1.0) - at(-1.0)) * 8.0 - (at(2.0) - at(-2.0))) / (12.0 * h);
        j.set_column(c, &d);
    }
    j
}

/// Checks the model's Jacobian against [`fd_jacobian`] (relative `1e-6`),
/// `dynamics_and_jacobian` against `dynamics` and `jacobian`, and the split
/// `f + G u` against `dynamics`.
pub fn check_jacobian<M, const N: usize, const R: usize>(
    m: &M,
    x: &SVector<f64, N>,
    u: &SVector<f64, R>,
) -> Result<(), String>
where
    M: ControlAffine<f64, N, R>,
{
    let j = m.jacobian(x, u).unwrap();
    let jfd = fd_jacobian(m, x, u);
    if (j - jfd).amax() > 1e-6 * (1.0 + j.amax()) {
        return Err(format!("∂f/∂x {j} vs differences {jfd}"));
    }
    let (f, jj) = m.dynamics_and_jacobian(x, u).unwrap();
    if (f, jj) != (m.dynamics(x, u).unwrap(), j) {
        return Err("dynamics_and_jacobian differs from dynamics and jacobian".into());
    }
    let split = m.drift(x).unwrap() + m.input_matrix(x).unwrap() * u;
    if (f - split).amax() > 1e-12 * (1.0 + f.amax()) {
        return Err(format!("f + G u = {split} vs dynamics {f}"));
    }
    Ok(())
}

/// Checks the closed-form `∂f/∂θ` against central differences through
/// `with_parameters` (relative `1e-6`; a perturbation the model refuses is
/// skipped), and its `f`, `∂f/∂x` against `dynamics`, `jacobian`.
pub fn check_parameter_sensitivity<M, const N: usize, const R: usize, const P: usize>(
    m: &M,
    x: &SVector<f64, N>,
    u: &SVector<f64, R>,
) -> Result<(), String>
where
    M: Identifiable<N, R, P>,
{
    let (f, j, jp) = m.parameter_sensitivity(x, u).unwrap().unwrap();
    if f != m.dynamics(x, u).unwrap() || j != m.jacobian(x, u).unwrap() {
        return Err("parameter_sensitivity's f, ∂f/∂x differ from dynamics, jacobian".into());
    }
    let theta = m.parameters();
    for c in 0..P {
        let h = 1e-6 * theta[c].abs().max(0.1);
        let at = |d: f64| {
            let mut t = theta;
            t[c] += d;
            m.with_parameters(&t).map(|m| m.dynamics(x, u).unwrap())
        };
        let (Ok(fp), Ok(fm)) = (at(h), at(-h)) else {
            continue;
        };
        let fd = (fp - fm) / (2.0 * h);
        if (fd - jp.column(c)).amax() > 1e-6 * (1.0 + fd.amax()) {
            return Err(format!("θ[{c}]: differences {fd} vs {}", jp.column(c)));
        }
    }
    Ok(())
}

/// One classical RK4 step of `dt` at the input `u`.
pub fn rk4<M, const N: usize, const R: usize>(
    m: &M,
    x: &SVector<f64, N>,
    u: &SVector<f64, R>,
    dt: f64,
) -> SVector<f64, N>
where
    M: ControlAffine<f64, N, R>,
{
    let k1 = m.dynamics(x, u).unwrap();
    let k2 = m.dynamics(&(x + k1 * (dt / 2.0)), u).unwrap();
    let k3 = m.dynamics(&(x + k2 * (dt / 2.0)), u).unwrap();
    let k4 = m.dynamics(&(x + k3 * dt), u).unwrap();
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

/// A double pendulum's links: masses, length of link 1, centres of mass,
/// inertias about them, gravity.
#[derive(Clone, Copy, Debug)]
pub struct Links {
    /// Mass of link 1.
    pub m1: f64,
    /// Mass of link 2.
    pub m2: f64,
    /// Length of link 1.
    pub l1: f64,
    /// Joint 1 to link 1's centre of mass.
    pub lc1: f64,
    /// Joint 2 to link 2's centre of mass.
    pub lc2: f64,
    /// Inertia of link 1.
    pub i1: f64,
    /// Inertia of link 2.
    pub i2: f64,
    /// Gravity.
    pub g: f64,
}

/// Total energy `T + V` of the double pendulum at `x = [θ1, θ2, θ̇1, θ̇2]`
/// (θ1 from the downward vertical, θ2 relative), from the Cartesian
/// velocities of the two centres of mass: independent of the model's `D`.
pub fn two_link_energy(p: &Links, x: &SVector<f64, 4>) -> f64 {
    let (t1, t2, w1, w2) = (x[0], x[1], x[2], x[3]);
    let v1 = (p.lc1 * t1.cos() * w1, p.lc1 * t1.sin() * w1);
    let v2 = (
        p.l1 * t1.cos() * w1 + p.lc2 * (t1 + t2).cos() * (w1 + w2),
        p.l1 * t1.sin() * w1 + p.lc2 * (t1 + t2).sin() * (w1 + w2),
    );
    let kin = 0.5 * p.m1 * (v1.0 * v1.0 + v1.1 * v1.1)
        + 0.5 * p.i1 * w1 * w1
        + 0.5 * p.m2 * (v2.0 * v2.0 + v2.1 * v2.1)
        + 0.5 * p.i2 * (w1 + w2) * (w1 + w2);
    kin - (p.m1 * p.lc1 + p.m2 * p.l1) * p.g * t1.cos() - p.m2 * p.lc2 * p.g * (t1 + t2).cos()
}

/// Solves the model's default task at its nominal values from its default
/// guess, asserts a converged, Pontryagin-verified optimum within `1e-9`
/// of the target, and returns `(tf, intervals)`.
pub fn verified_default<M, const N: usize, const R: usize, const P: usize>() -> (f64, usize)
where
    M: Family<N, R, P>,
{
    let values: heapless::Vec<f64, { crate::limits::MAX_PARAMETERS }> =
        M::PARAMETERS.iter().map(|p| p.nominal).collect();
    let m = M::build(&values).unwrap();
    let (x0, xf) = M::task(&values);
    let guess = M::guess::<32>(&values).unwrap();
    let problem = Problem { model: &m, x0, xf };
    let v = solve_verified::<M, N, R, 32>(
        &problem,
        &guess,
        &Settings::default(),
        &PmpSettings::default(),
        &mut |_| {},
    )
    .unwrap();
    assert!(
        v.report.verified && v.solution.status == Status::Converged,
        "{}: not verified",
        M::NAME
    );
    assert!(
        v.report.terminal_error <= 1e-9,
        "{}",
        v.report.terminal_error
    );
    (v.solution.tf, v.solution.schedule.len())
}
