//! Typed failures. An outcome such as "iteration limit reached" is not an
//! error: it is a [`crate::solver::Status`] with the best iterate.

use core::fmt;

/// Every failure the core reports. Small and `Copy`, with static context.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// A number that must be finite was NaN or infinite.
    NonFinite {
        /// What held the number.
        what: &'static str,
    },
    /// A fixed-capacity buffer would overflow.
    Capacity {
        /// Which buffer.
        what: &'static str,
        /// Its capacity.
        capacity: usize,
    },
    /// An input's bounds do not satisfy `u_min < u_max`.
    BadBounds {
        /// Index of the offending input.
        input: usize,
    },
    /// A schedule has no intervals, or an input has none.
    EmptySchedule,
    /// A schedule is malformed (negative duration, unequal input durations,
    /// input index out of range).
    InvalidSchedule {
        /// Why.
        reason: &'static str,
    },
    /// A model parameter is out of its domain.
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Why it was refused.
        reason: &'static str,
    },
    /// The acrobot's mass matrix is singular (or nearly so) for some angle.
    SingularMassMatrix,
    /// A compiled model's mass matrix is not positive definite at a state
    /// the solver, a learner or a plant reached.
    IndefiniteMassMatrix,
    /// An unknown parameter name.
    UnknownParameter,
    /// The integrator's step size fell below its floor.
    StepSizeUnderflow,
    /// The integrator took more steps than allowed on one interval.
    TooManySteps,
    /// A solve spent its whole step budget (`solver::Settings::max_solve_steps`):
    /// the dynamics are too fast for the task's time scale, or the
    /// schedules it tried far too long, for a solve of bounded time.
    WorkLimit {
        /// The budget, in integrator steps over every pass.
        steps: u64,
    },
    /// A user-supplied model (C callback, say) reported a failure.
    Model {
        /// The user's code.
        code: i32,
    },
    /// A user-supplied model (C callback, say) returned a NaN or an
    /// infinity.
    ModelOutput {
        /// Which of its outputs.
        what: &'static str,
    },
    /// Settings out of range.
    InvalidSettings {
        /// Which setting, and why.
        reason: &'static str,
    },
    /// A trial's measurement is unusable (non-finite, too few samples,
    /// inconsistent times).
    BadMeasurement {
        /// Why.
        reason: &'static str,
    },
    /// A state entry is finite but beyond [`MAX_STATE`] in magnitude: no
    /// model of a machine gets there, and integrating from it would only
    /// spend the integrator's whole step budget.
    OutOfRange {
        /// What held the number.
        what: &'static str,
    },
    /// The plant cannot be reached at all (a board that has never
    /// answered): running the trial again cannot help.
    Unreachable {
        /// Why.
        reason: &'static str,
    },
    /// The initial state is the target: the minimum time is 0, there is
    /// no switching schedule to search for or learn.
    NothingToDo,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::NonFinite { what } => write!(f, "non-finite number in {what}"),
            Error::Capacity { what, capacity } => {
                write!(f, "{what} exceeds its capacity of {capacity}")
            }
            Error::BadBounds { input } => {
                write!(f, "input {input}: bounds must satisfy u_min < u_max")
            }
            Error::EmptySchedule => write!(f, "the schedule is empty"),
            Error::InvalidSchedule { reason } => write!(f, "invalid schedule: {reason}"),
            Error::InvalidParameter { name, reason } => {
                write!(f, "invalid parameter {name}: {reason}")
            }
            Error::SingularMassMatrix => {
                write!(f, "the mass matrix is singular for these parameters")
            }
            Error::IndefiniteMassMatrix => write!(
                f,
                "the model's mass matrix is not positive definite at a state the trajectory reached"
            ),
            Error::UnknownParameter => write!(f, "unknown parameter name"),
            Error::StepSizeUnderflow => write!(f, "integrator step size underflow"),
            Error::TooManySteps => write!(f, "integrator exceeded its step budget"),
            Error::WorkLimit { steps } => write!(
                f,
                "the solve spent its budget of {steps} integrator steps: the dynamics are too fast for the task's time scale (a stiff or tiny parameter), or the schedules far too long"
            ),
            Error::Model { code } => write!(f, "the model reported failure (code {code})"),
            Error::ModelOutput { what } => write!(f, "non-finite number in {what}"),
            Error::InvalidSettings { reason } => write!(f, "invalid settings: {reason}"),
            Error::BadMeasurement { reason } => write!(f, "unusable measurement: {reason}"),
            Error::Unreachable { reason } => write!(f, "plant unreachable: {reason}"),
            Error::NothingToDo => write!(
                f,
                "the initial state equals the target: the minimum time is 0 and there is nothing to solve or learn"
            ),
            Error::OutOfRange { what } => {
                write!(f, "{what} has an entry beyond 1e9 in magnitude")
            }
        }
    }
}

impl Error {
    /// A user-supplied model's own failure ([`Error::Model`],
    /// [`Error::ModelOutput`]): never a step or a candidate to reject and
    /// try another, always reported to the caller.
    pub fn is_model_failure(&self) -> bool {
        matches!(self, Error::Model { .. } | Error::ModelOutput { .. })
    }
}

impl core::error::Error for Error {}

/// The largest magnitude of a state entry (initial, target or measured
/// state) the core accepts.
pub const MAX_STATE: f64 = 1e9;

/// Checks a state: every entry finite ([`Error::NonFinite`]) and at most
/// [`MAX_STATE`] in magnitude ([`Error::OutOfRange`]).
pub fn check_state<T: crate::Real>(values: &[T], what: &'static str) -> Result<(), Error> {
    check_finite(values, what)?;
    let limit = T::c(MAX_STATE);
    if values.iter().all(|v| *v <= limit && *v >= -limit) {
        Ok(())
    } else {
        Err(Error::OutOfRange { what })
    }
}

/// Checks a task's initial and target states ([`check_state`] each), and
/// that they differ ([`Error::NothingToDo`]).
pub fn check_task<T: crate::Real>(x0: &[T], xf: &[T]) -> Result<(), Error> {
    check_state(x0, "initial state")?;
    check_state(xf, "target state")?;
    if x0 == xf {
        return Err(Error::NothingToDo);
    }
    Ok(())
}

/// Returns `Err(NonFinite)` unless every entry is finite.
pub fn check_finite<T: crate::Real>(values: &[T], what: &'static str) -> Result<(), Error> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite { what })
    }
}
