//! When the model's structure does not fit the plant (issue 23): the
//! exact learner's structure test, and the correction that lands it anyway.
//!
//! **Structure test.** The identification ([`super::identify`]) minimises
//! the windows' prediction residuals `r_k(θ) = x_m(t_{k+H}) −
//! φ_θ(x_m(t_k), u, t_{k+H} − t_k)`. Where the model family holds the plant
//! (only its parameters differ), what remains at the estimate is the
//! measurement noise: each residual holds the noise of two samples, `E‖r_k‖²
//! ≈ 2 Σ_i σ̂_i²` (the flow over a window of a few samples is near the
//! identity), with `σ̂` the trial's own model-free noise estimate
//! ([`super::noise`]). The test's figure is the ratio of the residuals'
//! root mean square to that,
//!
//! ```text
//! ρ = √( Σ_k ‖r_k‖² / (W · 2 Σ_i σ̂_i²) ),
//! ```
//!
//! about 1 when the model explains the trial, and far above when friction,
//! a lag, an offset or a flexible link that the family lacks is in the
//! data. Without noise the residuals are integration error, and `σ̂` is
//! replaced by the floor [`FIT_FLOOR`] (relative to the size of the state).
//! The model is a [`ModelFit::StructuralMismatch`] when `ρ >`
//! [`FIT_RATIO`].
//!
//! **Landing under a mismatch.** The exact learner re-solves on the
//! identified model `θ` with the target shifted by `c`, `x_θ(tf) = xf − c`,
//! which picks the schedule `s(c)`; the plant then lands at `xf + e(c)`.
//! The learner wants `e(c) = 0`: `N` equations in `N` unknowns, whatever
//! the plant is. Let `c̃ = xf − x_θ(s)` be the shift that gives the schedule
//! that ran on the current model, and `ê` its measured terminal error.
//! Where the model's structure is right the plant moves as the model does,
//! and Newton's step is the bias shift `c = c̃ + ê = x̂_m(tf) − x_θ(tf)`
//! ([`super::exact`]). Where it is wrong, that step converges slowly or
//! runs away (the acrobot with joint friction), so the learner takes
//!
//! ```text
//! c = c̃ + α J_θ J_m⁺ ê,
//! ```
//!
//! with `J_m` the identified model's Jacobian (9)–(10) along the
//! *measured* trajectory (as the paper learner's (12)), `J_θ` along the
//! model's own, both at the schedule that ran: `−J_m⁺ ê` is the schedule
//! step that lands the plant to first order, and `J_θ` turns it into the
//! target shift that makes the model's re-solve take it. With the structure
//! right `J_m = J_θ` and the step is the bias shift. The gain `α ∈ [0.05, 1]`
//! is a secant estimate from the last step: `γ = −δeᵀ ê_prev / (α_prev
//! ‖ê_prev‖²)` is the fraction of the predicted change the last step
//! achieved, and `α = 1/γ` (halved when `γ ≤ 0`); errors within the noise
//! leave it alone. The identified model is kept for the direction (the
//! minimum-time schedule of the shifted problem) and the optimality check;
//! the landing comes from the measured errors, so it does not need the
//! model to be exact. Far from the target each trial's estimate replaces
//! the last (no running mean): under a mismatch the best parameters depend
//! on the trajectory, and estimates from far-off early schedules would
//! linger in a mean. Near it the parameters move in proportion to the
//! error and so settle: the landing then converges on a fixed model.

use nalgebra::SVector;

use crate::limits::MAX_STATES;
use crate::linalg::{Column, RankTolerance, RowSvd};
use crate::trajectory::Evaluation;
use crate::Error;

/// Residuals more than this many times the noise's root mean square are
/// a structural mismatch.
pub const FIT_RATIO: f64 = 3.0;
/// Without measurement noise, the residuals' expected root mean square per
/// state, relative to the size of the state (`max(1, ‖x‖∞)`): the
/// integration error of the windows' predictions and of the plant's own
/// samples is below it (at most a fifth of it, on the pendubot's fast
/// swing, of the built-in models' default experiments).
pub const FIT_FLOOR: f64 = 1e-7;

/// The smallest gain of the landing's step.
pub const MIN_GAIN: f64 = 0.05;
/// Singular values below this (relative) count as zero in `J_m⁺`.
const CONDITION: f64 = 1e-6;

/// Whether the identified model explains the measured trajectory.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelFit {
    /// Residuals at the noise: only parameters differ.
    #[default]
    Consistent,
    /// Residuals far above the noise: the plant has dynamics the model
    /// family lacks.
    StructuralMismatch,
}

impl ModelFit {
    /// The name in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            ModelFit::Consistent => "consistent",
            ModelFit::StructuralMismatch => "structural-mismatch",
        }
    }
}

/// The structure test of one trial.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FitTest {
    /// `ρ`: the residuals' root mean square over the noise's.
    pub ratio: f64,
    /// [`FIT_RATIO`].
    pub threshold: f64,
    /// The verdict, `ratio > threshold`.
    pub fit: ModelFit,
}

/// The structure test from the identification's residual `cost` over
/// `windows` windows, the noise estimate `sigma` (`None`: no noise above
/// the floor) and the size of the measured states `scale` (`‖x‖∞`).
pub fn fit_test<const N: usize>(
    cost: f64,
    windows: usize,
    sigma: Option<&SVector<f64, N>>,
    scale: f64,
) -> FitTest {
    let floor = FIT_FLOOR * scale.max(1.0);
    let variance: f64 = (0..N)
        .map(|i| {
            let s = sigma.map_or(0.0, |s| s[i]).max(floor);
            2.0 * s * s
        })
        .sum();
    let ratio = libm::sqrt(cost / (windows.max(1) as f64 * variance));
    // A non-finite cost is no evidence of a fit.
    let ratio = if ratio.is_finite() { ratio } else { f64::MAX };
    FitTest {
        ratio,
        threshold: FIT_RATIO,
        fit: if ratio > FIT_RATIO {
            ModelFit::StructuralMismatch
        } else {
            ModelFit::Consistent
        },
    }
}

/// The landing's memory between trials (see the module doc).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Correction {
    /// `ê` of the last trial.
    pub error: heapless::Vec<f64, MAX_STATES>,
    /// The gain `α` of the last step.
    pub gain: f64,
}

impl Correction {
    /// Checks a saved correction for a model of `N` states.
    pub fn check<const N: usize>(&self) -> Result<(), Error> {
        if self.error.len() == N
            && self.error.iter().all(|v| v.is_finite())
            && (MIN_GAIN..=1.0).contains(&self.gain)
        {
            Ok(())
        } else {
            Err(Error::InvalidSchedule {
                reason: "saved landing correction is implausible",
            })
        }
    }
}

/// The Newton step of the target shift, `δc = J_θ J_m⁺ ê`: `J_m` the
/// identified model's Jacobian along the measured trajectory (`measured`),
/// `J_θ` along its own (`predicted`), both at the schedule that ran, and
/// `ê` the measured terminal error (`N` rows; a multi-input schedule's
/// equal-final-time rows are met and get zero).
pub fn newton_step<const N: usize, const K: usize>(
    measured: &Evaluation<N, K>,
    predicted: &Evaluation<N, K>,
    error: &SVector<f64, N>,
) -> SVector<f64, N> {
    let svd = RowSvd::new(
        &measured.jacobian,
        measured.rows,
        measured.cols,
        RankTolerance(CONDITION),
    );
    let mut e = Column::<K>::zeros();
    for r in 0..N {
        e[r] = error[r];
    }
    let ds = svd.solve(&e);
    SVector::<f64, N>::from_fn(|r, _| {
        (0..predicted.cols)
            .map(|c| predicted.jacobian[(r, c)] * ds[c])
            .sum()
    })
}

/// The next target shift under a structural mismatch, `c̃ + α δc`, and
/// the correction to keep (`noise`: the largest noise standard
/// deviation, 0 without noise).
pub fn corrected_shift<const N: usize>(
    previous: Option<&Correction>,
    shift: &SVector<f64, N>,
    step: &SVector<f64, N>,
    error: &SVector<f64, N>,
    noise: f64,
) -> Result<(SVector<f64, N>, Correction), Error> {
    let mut gain = 1.0;
    if let Some(p) = previous {
        p.check::<N>()?;
        let last = SVector::<f64, N>::from_column_slice(&p.error);
        // What the last step did of what it predicted (`−ê` per unit gain):
        // γ = 1 when the Newton step is exact, 2 when it overshoots by as
        // much again (the error flips sign), ≤ 0 when it made things worse.
        // An error within the noise says nothing.
        if last.amax() > 10.0 * noise {
            let achieved = -(error - last).dot(&last) / (p.gain * last.norm_squared());
            gain = if achieved > 0.0 {
                (1.0 / achieved).clamp(MIN_GAIN, 1.0)
            } else {
                (0.5 * p.gain).max(MIN_GAIN)
            };
        } else {
            gain = p.gain;
        }
    }
    // A step that is not finite (a Jacobian without rank) is Newton's with
    // the consistent structure's `δc = ê`.
    let step = if step.iter().all(|v| v.is_finite()) {
        *step
    } else {
        *error
    };
    let mut correction = Correction {
        error: heapless::Vec::new(),
        gain,
    };
    for i in 0..N {
        correction
            .error
            .push(error[i])
            .map_err(|_| Error::Capacity {
                what: "landing correction",
                capacity: MAX_STATES,
            })?;
    }
    Ok((shift + step * gain, correction))
}
