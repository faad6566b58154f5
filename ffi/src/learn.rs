//! Learning with the plant in the loop, eq. (12).
//!
//! The caller runs [`mintime_learner_next_schedule`] on its plant, measures
//! the trajectory (times from 0, strictly increasing, the last sample at the
//! schedule's `tf`; states row-major, `states[k * N + i]`), and hands it to
//! [`mintime_learner_record`], which updates the schedule:
//!
//! - `MINTIME_LEARNER_KIND_PAPER`: the paper's update
//!   `Δt⁺ = Δt − k_r A⁺ (x_m(tf) − xf) − k_n (I − A⁺A) ∇w` with `A` the
//!   model's Jacobian (9)–(10) along the measured trajectory. Any model.
//! - `MINTIME_LEARNER_KIND_EXACT`: identifies the model's parameters from
//!   the measurements and re-solves on the identified model (reaches the
//!   plant's true optimum). Needs an identifiable model: every built-in
//!   model (the core registry's) and a parametric user plant
//!   ([`crate::mintime_model_new_user_parametric`]: its declared `θ`,
//!   within the declared bounds, `∂f/∂θ` from its callback or by forward
//!   differences); a user plant without parameters
//!   ([`crate::mintime_model_new_user`]) is `MINTIME_STATUS_UNSUPPORTED`.
//!
//! A learner for a built-in model goes through the registry's
//! dimension-erased learners (`AnyModel::learn_start`, `learn_next`,
//! `learn_record`): the handle holds the model, its values, the boundary
//! states, the settings and the learner's state, nothing else. A learner
//! for a user plant holds the plant at its fixed dimensions (the paper
//! learner through the same `(N, R)` dispatch as the solver; the exact one
//! through the parametric plant's `Identifiable<N, R, 16>`, `θ` padded). A
//! measurement that is refused leaves the learner unchanged.

use mintime_core::learn::exact::ExactLearner;
use std::time::Duration;

use mintime_core::learn::paper::PaperLearner;
use mintime_core::learn::{
    LearnSettings, Learner, LearnerState, Measurement, ModelFit, Optimality, TrialOutcome,
};
use mintime_core::registry::LearnerKind;
use mintime_core::schedule::Schedule;
use mintime_core::{ControlAffine, Error};
use nalgebra::SVector;

use crate::error::mintime_status;
use crate::ffi::{self, Failure, Opaque};
use crate::model::{
    mintime_model, visit, visit_parametric, Builtin, CallDeadline, CallbackModel, Model, Visit,
    VisitParametric, PMAX,
};
use crate::schedule::{mintime_schedule, ScheduleData};
use crate::settings::{mintime_settings, or_default};
use crate::{K, MINTIME_MAX_INPUTS, MINTIME_MAX_SAMPLES, MINTIME_MAX_STATES, S};

/// Which learner (values fixed).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum mintime_learner_kind {
    /// The paper's eq. (12), along the measured trajectory.
    Paper = 0,
    /// Identify the parameters and re-solve (every built-in model, and a
    /// parametric user plant).
    Exact = 1,
}

/// What an update says of the schedule's optimality, besides its
/// feasibility (which the terminal error tells). Values fixed.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum mintime_optimality {
    /// The update is below tolerance with free intervals to spare (more
    /// than terminal constraints); for the exact learner the Pontryagin
    /// check on the identified model passes too: a stationary point.
    Stationary = 0,
    /// The schedule lands on target but has no more free intervals than
    /// terminal constraints: the update can only restore feasibility, and
    /// whether the time is optimal cannot be told.
    Collapsed = 1,
    /// Neither can be said (yet): every trial off target is this.
    Unknown = 2,
}

impl From<Optimality> for mintime_optimality {
    fn from(o: Optimality) -> Self {
        match o {
            Optimality::Stationary => mintime_optimality::Stationary,
            Optimality::Collapsed => mintime_optimality::Collapsed,
            Optimality::Unknown => mintime_optimality::Unknown,
        }
    }
}

/// Whether the identified model explains the measured trajectory (the
/// exact learner's structure test). Values fixed.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum mintime_model_fit {
    /// No test: the paper learner identifies nothing.
    NotTested = 0,
    /// The identification's residuals are at the measurement noise: the
    /// plant differs from the model in parameter values only.
    Consistent = 1,
    /// The residuals are far above the noise: the plant has dynamics the
    /// model lacks. The learner still lands; its time is the identified
    /// model's optimum, not certified as the plant's.
    StructuralMismatch = 2,
}

/// What one recorded trial gave.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct mintime_trial_outcome {
    /// Trial index (0-based).
    pub trial: usize,
    /// Final time of the schedule that ran (s).
    pub tf: f64,
    /// Its number of intervals.
    pub intervals: usize,
    /// Measured `‖x_m(tf) − xf‖∞`.
    pub terminal_error: f64,
    /// Measured `‖x_m(tf) − xf‖₁` (the paper's Table 1 norm).
    pub terminal_error_l1: f64,
    /// Paper learner: `‖(I − A⁺A)∇w‖∞`; exact learner: the largest change
    /// of an interval.
    pub step: f64,
    /// Whether the schedule was updated.
    pub updated: bool,
    /// Whether the convergence test is met (the schedule is final).
    pub converged: bool,
    /// What this update says of optimality: `MINTIME_OPTIMALITY_STATIONARY`
    /// once converged to a stationary schedule, `_COLLAPSED` when the
    /// schedule has no free intervals left to tell, `_UNKNOWN` otherwise.
    pub optimality: mintime_optimality,
    /// The exact learner's structure test on this trial.
    pub model_fit: mintime_model_fit,
    /// Its figure: the identification residuals' root mean square over
    /// the noise's (0 without a test); a mismatch above 3.
    pub fit_ratio: f64,
    /// Whether the update was held: it would have made `tf` more than twice
    /// the first schedule's, and the schedule that ran is run again.
    pub held: bool,
}

impl From<TrialOutcome> for mintime_trial_outcome {
    fn from(o: TrialOutcome) -> Self {
        Self {
            trial: o.trial,
            tf: o.tf,
            intervals: o.intervals,
            terminal_error: o.terminal_error,
            terminal_error_l1: o.terminal_error_l1,
            step: o.step,
            updated: o.updated,
            converged: o.converged,
            optimality: o.optimality.into(),
            model_fit: match o.fit_test.map(|t| t.fit) {
                None => mintime_model_fit::NotTested,
                Some(ModelFit::Consistent) => mintime_model_fit::Consistent,
                Some(ModelFit::StructuralMismatch) => mintime_model_fit::StructuralMismatch,
            },
            fit_ratio: o.fit_test.map_or(0.0, |t| t.ratio),
            held: o.held,
        }
    }
}

/// A learner.
pub struct mintime_learner {
    _private: [u8; 0],
}

/// A learner for a user plant at erased dimensions. The core's learners
/// borrow their model and hold configuration only, so the handle keeps
/// the model and the learner's state and makes the learner for each
/// trial.
pub(crate) trait DynLearner {
    fn record(&mut self, times: &[f64], states: &[f64])
        -> std::result::Result<TrialOutcome, Error>;
    fn state(&self) -> &LearnerState<K>;
}

/// A learner for a built-in model, through the registry.
struct BuiltinLearner {
    model: Builtin,
    kind: LearnerKind,
    n: usize,
    x0: [f64; MINTIME_MAX_STATES],
    xf: [f64; MINTIME_MAX_STATES],
    settings: LearnSettings,
    state: LearnerState<K>,
}

impl BuiltinLearner {
    fn boundary(&self) -> (&[f64], &[f64]) {
        (&self.x0[..self.n], &self.xf[..self.n])
    }
}

enum Inner {
    Builtin(Box<BuiltinLearner>),
    User(Box<dyn DynLearner>),
}

/// The value behind a `mintime_learner`.
pub(crate) struct LearnerData {
    inner: Inner,
    n: usize,
    bounds: ([f64; MINTIME_MAX_INPUTS], [f64; MINTIME_MAX_INPUTS]),
    /// The settings' deadline on each `mintime_learner_record`.
    deadline: Option<Duration>,
}

impl Opaque for mintime_learner {
    type Inner = LearnerData;
}

impl LearnerData {
    fn state(&self) -> &LearnerState<K> {
        match &self.inner {
            Inner::Builtin(b) => &b.state,
            Inner::User(u) => u.state(),
        }
    }

    fn next_schedule(&self) -> std::result::Result<Schedule<K>, Error> {
        match &self.inner {
            Inner::Builtin(b) => b.model.model.learn_next(
                b.kind,
                b.model.values(),
                b.boundary(),
                &b.settings,
                &b.state,
            ),
            // Both learners of a user plant (the paper one with the model's
            // Jacobian, the exact one) run the working schedule.
            Inner::User(u) => Ok(u.state().schedule.normalized()),
        }
    }

    fn record(
        &mut self,
        times: &[f64],
        states: &[f64],
    ) -> std::result::Result<TrialOutcome, Error> {
        match &mut self.inner {
            Inner::Builtin(b) => {
                let b = &mut **b;
                b.model.model.learn_record(
                    b.kind,
                    b.model.values(),
                    (&b.x0[..b.n], &b.xf[..b.n]),
                    &b.settings,
                    &mut b.state,
                    times,
                    states,
                )
            }
            Inner::User(u) => u.record(times, states),
        }
    }
}

/// Fills a measurement from the caller's arrays (checked lengths).
fn fill<const N: usize>(
    m: &mut Measurement<N, S>,
    times: &[f64],
    states: &[f64],
) -> std::result::Result<(), Error> {
    m.clear();
    for (k, &t) in times.iter().enumerate() {
        m.push(
            t,
            &SVector::<f64, N>::from_column_slice(&states[k * N..(k + 1) * N]),
        )?;
    }
    Ok(())
}

struct PaperDyn<M, const N: usize, const R: usize> {
    model: M,
    x0: SVector<f64, N>,
    xf: SVector<f64, N>,
    settings: LearnSettings,
    state: LearnerState<K>,
    measurement: Box<Measurement<N, S>>,
}

impl<M, const N: usize, const R: usize> DynLearner for PaperDyn<M, N, R>
where
    M: ControlAffine<f64, N, R>,
{
    fn record(
        &mut self,
        times: &[f64],
        states: &[f64],
    ) -> std::result::Result<TrialOutcome, Error> {
        fill(&mut self.measurement, times, states)?;
        PaperLearner::<M, N, R>::new(&self.model, self.x0, self.xf, self.settings)?
            .record(&mut self.state, &*self.measurement)
    }

    fn state(&self) -> &LearnerState<K> {
        &self.state
    }
}

struct LearnerVisit {
    x0: [f64; MINTIME_MAX_STATES],
    xf: [f64; MINTIME_MAX_STATES],
    initial: Schedule<K>,
    settings: LearnSettings,
}

impl Visit for LearnerVisit {
    type Out = std::result::Result<Box<dyn DynLearner>, Error>;

    fn visit<M, const N: usize, const R: usize>(self, model: M) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Clone + 'static,
    {
        let x0 = SVector::<f64, N>::from_column_slice(&self.x0[..N]);
        let xf = SVector::<f64, N>::from_column_slice(&self.xf[..N]);
        let state =
            PaperLearner::<M, N, R>::new(&model, x0, xf, self.settings)?.start(&self.initial)?;
        Ok(Box::new(PaperDyn::<M, N, R> {
            model,
            x0,
            xf,
            settings: self.settings,
            state,
            measurement: Box::new(Measurement::new()),
        }))
    }
}

/// The exact learner of a parametric user plant (`θ` padded to [`PMAX`]).
struct ExactDyn<const N: usize, const R: usize> {
    model: CallbackModel<N, R>,
    x0: SVector<f64, N>,
    xf: SVector<f64, N>,
    settings: LearnSettings,
    state: LearnerState<K>,
    measurement: Box<Measurement<N, S>>,
}

impl<const N: usize, const R: usize> DynLearner for ExactDyn<N, R> {
    fn record(
        &mut self,
        times: &[f64],
        states: &[f64],
    ) -> std::result::Result<TrialOutcome, Error> {
        fill(&mut self.measurement, times, states)?;
        ExactLearner::<CallbackModel<N, R>, N, R, PMAX>::new(
            &self.model,
            self.x0,
            self.xf,
            self.settings,
        )?
        .record(&mut self.state, &*self.measurement)
    }

    fn state(&self) -> &LearnerState<K> {
        &self.state
    }
}

impl VisitParametric for LearnerVisit {
    type Out = std::result::Result<Box<dyn DynLearner>, Error>;

    fn visit<const N: usize, const R: usize>(self, model: CallbackModel<N, R>) -> Self::Out {
        let x0 = SVector::<f64, N>::from_column_slice(&self.x0[..N]);
        let xf = SVector::<f64, N>::from_column_slice(&self.xf[..N]);
        let state =
            ExactLearner::<CallbackModel<N, R>, N, R, PMAX>::new(&model, x0, xf, self.settings)?
                .start(&self.initial)?;
        Ok(Box::new(ExactDyn::<N, R> {
            model,
            x0,
            xf,
            settings: self.settings,
            state,
            measurement: Box::new(Measurement::new()),
        }))
    }
}

/// Makes a learner for the problem `model`, `x0 → xf` (`n_states` values
/// each) from the schedule `initial` (typically the model-based solution),
/// of kind `kind` (a `MINTIME_LEARNER_KIND_*` value). `settings` is
/// optional (NULL: the defaults). The learner keeps its own copy of the
/// model.
///
/// # Safety
///
/// Handles are NULL or live; `x0`, `xf` are NULL or hold `n_states`
/// doubles; `out` is NULL or writable.
#[allow(clippy::too_many_arguments)]
#[no_mangle]
pub unsafe extern "C" fn mintime_learner_new(
    model: *const mintime_model,
    x0: *const f64,
    xf: *const f64,
    n_states: usize,
    initial: *const mintime_schedule,
    kind: u32,
    settings: *const mintime_settings,
    out: *mut *mut mintime_learner,
) -> mintime_status {
    ffi::boundary_on_work_stack("mintime_learner_new", || {
        let out = ffi::out(out, "out")?;
        // SAFETY: forwarded contract.
        let model = unsafe { ffi::borrow(model, "model") }?.clone();
        // SAFETY: forwarded contract.
        let initial = unsafe { ffi::borrow(initial, "initial") }?;
        let (n, r) = model.dims();
        ffi::same_states(n_states, n)?;
        // SAFETY: forwarded contract.
        let x0s = unsafe { ffi::finite_slice(x0, n_states, "x0") }?;
        // SAFETY: forwarded contract.
        let xfs = unsafe { ffi::finite_slice(xf, n_states, "xf") }?;
        crate::schedule::same_inputs(r, initial.schedule.inputs())?;
        // SAFETY: forwarded contract.
        let settings = unsafe { or_default(settings) };
        let _deadline = CallDeadline::arm(settings.deadline);
        let (deadline, settings) = (settings.deadline, settings.learn);
        let kind = match kind {
            k if k == mintime_learner_kind::Paper as u32 => LearnerKind::Paper,
            k if k == mintime_learner_kind::Exact as u32 => LearnerKind::Exact,
            other => return Err(ffi::invalid(format!("unknown learner kind {other}"))),
        };
        let inner = match model {
            Model::Builtin(b) => {
                let state = b.model.learn_start(
                    kind,
                    b.values(),
                    (x0s, xfs),
                    &initial.schedule,
                    &settings,
                )?;
                let mut l = BuiltinLearner {
                    model: b,
                    kind,
                    n,
                    x0: [0.0; MINTIME_MAX_STATES],
                    xf: [0.0; MINTIME_MAX_STATES],
                    settings,
                    state,
                };
                l.x0[..n].copy_from_slice(x0s);
                l.xf[..n].copy_from_slice(xfs);
                Inner::Builtin(Box::new(l))
            }
            Model::User(_) => {
                let mut visitor = LearnerVisit {
                    x0: [0.0; MINTIME_MAX_STATES],
                    xf: [0.0; MINTIME_MAX_STATES],
                    initial: initial.schedule.clone(),
                    settings,
                };
                visitor.x0[..n].copy_from_slice(x0s);
                visitor.xf[..n].copy_from_slice(xfs);
                Inner::User(match kind {
                    LearnerKind::Paper => visit(&model, visitor)??,
                    // A user plant without parameters: UNSUPPORTED, the
                    // message names the parametric constructor.
                    LearnerKind::Exact => visit_parametric(&model, visitor)??,
                })
            }
        };
        out.write(ffi::into_handle(LearnerData {
            inner,
            n,
            bounds: model.bounds()?,
            deadline,
        }));
        Ok(())
    })
}

/// Frees a learner; NULL is a no-op.
///
/// # Safety
///
/// `learner` is NULL or a live handle, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn mintime_learner_free(learner: *mut mintime_learner) {
    // SAFETY: forwarded contract.
    ffi::boundary_void(|| unsafe { ffi::free(learner) });
}

/// Hands out the schedule the next trial must run (zero-length intervals
/// removed, evaluated with the model's bounds): a new handle, to be freed
/// with [`crate::mintime_schedule_free`].
///
/// # Safety
///
/// `learner` is NULL or live; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_learner_next_schedule(
    learner: *const mintime_learner,
    out: *mut *mut mintime_schedule,
) -> mintime_status {
    ffi::boundary("mintime_learner_next_schedule", || {
        // SAFETY: forwarded contract.
        let l = unsafe { ffi::borrow(learner, "learner") }?;
        let out = ffi::out(out, "out")?;
        out.write(ffi::into_handle(ScheduleData::with_bounds(
            l.next_schedule()?,
            l.bounds,
        )));
        Ok(())
    })
}

/// Records the measured trial of the schedule last handed out by
/// [`mintime_learner_next_schedule`] and updates the schedule: `n_samples`
/// sample times in `times` (the first 0, strictly increasing, the last at
/// the schedule's `tf`) and the states in `states`, row-major, `states_len
/// = n_samples × N` values. At most `MINTIME_MAX_SAMPLES` samples.
/// `outcome` is optional (NULL: not wanted). A refused measurement
/// (`MINTIME_STATUS_NON_FINITE`, `_BAD_MEASUREMENT`, `_DIMENSION_MISMATCH`,
/// `_CAPACITY`) leaves the learner unchanged.
///
/// # Safety
///
/// `learner` is NULL or live and not in use elsewhere; `times` is NULL or
/// holds `n_samples` doubles, `states` NULL or `states_len`; `outcome` is
/// NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_learner_record(
    learner: *mut mintime_learner,
    times: *const f64,
    n_samples: usize,
    states: *const f64,
    states_len: usize,
    outcome: *mut mintime_trial_outcome,
) -> mintime_status {
    ffi::boundary_on_work_stack("mintime_learner_record", || {
        // SAFETY: forwarded contract.
        let l = unsafe { ffi::borrow_mut(learner, "learner") }?;
        let outcome = ffi::out_opt(outcome, "outcome")?;
        if n_samples.checked_mul(l.n) != Some(states_len) {
            return Err(Failure::new(
                mintime_status::DimensionMismatch,
                format!(
                    "`states_len` is {states_len}, expected n_samples × {} = {n_samples} × {}",
                    l.n, l.n
                ),
            ));
        }
        if n_samples > MINTIME_MAX_SAMPLES {
            return Err(Failure::new(
                mintime_status::Capacity,
                format!("{n_samples} samples: at most MINTIME_MAX_SAMPLES = {MINTIME_MAX_SAMPLES}"),
            ));
        }
        // SAFETY: forwarded contract.
        let times = unsafe { ffi::finite_slice(times, n_samples, "times") }?;
        // SAFETY: forwarded contract.
        let states = unsafe { ffi::finite_slice(states, states_len, "states") }?;
        let _deadline = CallDeadline::arm(l.deadline);
        let o = l.record(times, states)?;
        if let Some(out) = outcome {
            out.write(o.into());
        }
        Ok(())
    })
}

/// Writes the number of trials recorded and whether the last one met the
/// convergence test.
///
/// # Safety
///
/// `learner` is NULL or live; the out-pointers are NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_learner_progress(
    learner: *const mintime_learner,
    trials: *mut usize,
    converged: *mut bool,
) -> mintime_status {
    ffi::boundary("mintime_learner_progress", || {
        // SAFETY: forwarded contract.
        let l = unsafe { ffi::borrow(learner, "learner") }?;
        let (t, c) = (
            ffi::out(trials, "trials")?,
            ffi::out(converged, "converged")?,
        );
        let state = l.state();
        t.write(state.trial);
        c.write(state.converged);
        Ok(())
    })
}
