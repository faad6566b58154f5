//! Signed switching intervals (the paper's parameterisation).
//!
//! Switching instants `0 = t_0 < t_1 < … < t_n = tf`; the i-th signed
//! interval is `Δt_i = t_i − t_{i−1}` when the input sits at its upper bound
//! and `t_{i−1} − t_i` at its lower bound, so `tf = w(Δt) = Σ |Δt_i|`.
//! With several inputs each input `j` has its own sequence, and all must end
//! at the same `tf` (the equal-duration constraint).
//!
//! Internally an interval is an [`Arc`]: input index, [`Level`], and a
//! non-negative duration, so that a zero-length interval keeps its sign.

use heapless::Vec;

use crate::Error;

/// Which bound an input sits at during an interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Level {
    /// `u_min` (negative signed interval).
    Lower,
    /// `u_max` (positive signed interval).
    Upper,
}

impl Level {
    /// The other bound.
    pub fn opposite(self) -> Self {
        match self {
            Level::Lower => Level::Upper,
            Level::Upper => Level::Lower,
        }
    }

    /// `+1` for the upper bound, `−1` for the lower.
    pub fn sign(self) -> f64 {
        match self {
            Level::Lower => -1.0,
            Level::Upper => 1.0,
        }
    }

    /// The level of a signed interval; `None` for zero or NaN.
    pub fn of_signed(value: f64) -> Option<Self> {
        if value > 0.0 {
            Some(Level::Upper)
        } else if value < 0.0 {
            Some(Level::Lower)
        } else {
            None
        }
    }

    /// Picks `lower` or `upper`.
    pub fn pick<T>(self, lower: T, upper: T) -> T {
        match self {
            Level::Lower => lower,
            Level::Upper => upper,
        }
    }
}

/// One interval of one input.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Arc {
    /// Index of the input.
    pub input: usize,
    /// The bound the input sits at.
    pub level: Level,
    /// Duration, `≥ 0`.
    pub duration: f64,
}

impl Arc {
    /// The signed interval `sgn · duration`.
    pub fn signed(&self) -> f64 {
        self.level.sign() * self.duration
    }
}

/// A bang-bang schedule of up to `K` intervals in all, grouped by input in
/// order (input 0's intervals first). A deserialized schedule is not yet
/// validated: call [`Schedule::validate`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Schedule<const K: usize> {
    arcs: Vec<Arc, K>,
    inputs: usize,
}

impl<const K: usize> Schedule<K> {
    /// An empty schedule for `inputs` inputs.
    pub fn new(inputs: usize) -> Self {
        Self {
            arcs: Vec::new(),
            inputs,
        }
    }

    /// A single-input schedule from signed intervals (non-zero, finite).
    pub fn from_signed(signed: &[f64]) -> Result<Self, Error> {
        Self::from_signed_inputs(&[signed])
    }

    /// A schedule from one signed list per input.
    pub fn from_signed_inputs(per_input: &[&[f64]]) -> Result<Self, Error> {
        let mut schedule = Self::new(per_input.len());
        for (j, list) in per_input.iter().enumerate() {
            for &value in list.iter() {
                if !value.is_finite() {
                    return Err(Error::NonFinite { what: "schedule" });
                }
                let level = Level::of_signed(value).ok_or(Error::InvalidSchedule {
                    reason: "a zero-length signed interval has no sign",
                })?;
                schedule.push(Arc {
                    input: j,
                    level,
                    duration: value.abs(),
                })?;
            }
        }
        schedule.validate()?;
        Ok(schedule)
    }

    /// Appends an interval; it must belong to the last input or a later one.
    pub fn push(&mut self, arc: Arc) -> Result<(), Error> {
        if arc.input >= self.inputs || self.arcs.last().is_some_and(|a| a.input > arc.input) {
            return Err(Error::InvalidSchedule {
                reason: "input index out of order or out of range",
            });
        }
        if !arc.duration.is_finite() {
            return Err(Error::NonFinite { what: "schedule" });
        }
        if arc.duration < 0.0 {
            return Err(Error::InvalidSchedule {
                reason: "negative duration",
            });
        }
        self.arcs.push(arc).map_err(|_| Error::Capacity {
            what: "schedule",
            capacity: K,
        })
    }

    /// Checks the schedule is usable: every input has an interval, every
    /// duration is finite and non-negative, and the total time is positive.
    pub fn validate(&self) -> Result<(), Error> {
        if self.arcs.is_empty() || self.inputs == 0 {
            return Err(Error::EmptySchedule);
        }
        if self.arcs.iter().any(|arc| arc.input >= self.inputs) {
            return Err(Error::InvalidSchedule {
                reason: "an interval's input is past the schedule's inputs",
            });
        }
        for j in 0..self.inputs {
            if self.arcs_of(j).is_empty() {
                return Err(Error::EmptySchedule);
            }
        }
        for arc in self.arcs.iter() {
            if !arc.duration.is_finite() {
                return Err(Error::NonFinite { what: "schedule" });
            }
            if arc.duration < 0.0 {
                return Err(Error::InvalidSchedule {
                    reason: "negative duration",
                });
            }
        }
        if self.tf() <= 0.0 {
            return Err(Error::InvalidSchedule {
                reason: "total duration must be positive",
            });
        }
        Ok(())
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Every interval, grouped by input.
    pub fn arcs(&self) -> &[Arc] {
        &self.arcs
    }

    /// Mutable access to the intervals (durations only may be changed
    /// through it without breaking the grouping).
    pub fn arcs_mut(&mut self) -> &mut [Arc] {
        &mut self.arcs
    }

    /// The index range of input `j`'s intervals in [`Self::arcs`].
    pub fn range_of(&self, j: usize) -> core::ops::Range<usize> {
        let start = self
            .arcs
            .iter()
            .position(|a| a.input >= j)
            .unwrap_or(self.arcs.len());
        let end = self
            .arcs
            .iter()
            .position(|a| a.input > j)
            .unwrap_or(self.arcs.len());
        start..end
    }

    /// Input `j`'s intervals.
    pub fn arcs_of(&self, j: usize) -> &[Arc] {
        &self.arcs[self.range_of(j)]
    }

    /// Total duration of input `j`.
    pub fn tf_of(&self, j: usize) -> f64 {
        self.arcs_of(j).iter().map(|a| a.duration).sum()
    }

    /// The first input `j ≥ 1` whose intervals do not end at input 0's
    /// final time (beyond `1e-12` relative), and how long it lasts. A
    /// schedule that runs as given on a plant must have none (a plant runs
    /// every input until `tf`); a solver's guess, or its own intermediate
    /// schedule, may let an input other than 0 end early or late.
    pub fn mismatched_end(&self) -> Option<(usize, f64)> {
        let tf = self.tf();
        (1..self.inputs)
            .map(|j| (j, self.tf_of(j)))
            .find(|&(_, t)| libm::fabs(t - tf) > 1e-12 * tf.max(1.0))
    }

    /// The final time: input 0's total duration.
    pub fn tf(&self) -> f64 {
        self.tf_of(0)
    }

    /// Number of intervals in all.
    pub fn len(&self) -> usize {
        self.arcs.len()
    }

    /// Whether there are no intervals.
    pub fn is_empty(&self) -> bool {
        self.arcs.is_empty()
    }

    /// Input `j`'s signed intervals, in order.
    pub fn signed(&self, j: usize) -> impl Iterator<Item = f64> + '_ {
        self.arcs_of(j).iter().map(Arc::signed)
    }

    /// The same schedule without zero-length intervals and with adjacent
    /// equal-level intervals of one input merged.
    pub fn normalized(&self) -> Self {
        let mut out = Self::new(self.inputs);
        for arc in self.arcs.iter().filter(|a| a.duration > 0.0) {
            match out.arcs.last_mut() {
                Some(last) if last.input == arc.input && last.level == arc.level => {
                    last.duration += arc.duration
                }
                // Cannot overflow: `out` holds at most as many as `self`.
                _ => {
                    let _ = out.arcs.push(*arc);
                }
            }
        }
        out
    }

    /// The level of input `j` at time `t` (`t` past the end: the last
    /// interval's level). At a switching instant the later interval wins.
    pub fn level_at(&self, j: usize, t: f64) -> Option<Level> {
        let arcs = self.arcs_of(j);
        let mut end = 0.0;
        for arc in arcs {
            end += arc.duration;
            if t < end {
                return Some(arc.level);
            }
        }
        arcs.last().map(|a| a.level)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_round_trip_and_errors() {
        let s = Schedule::<8>::from_signed(&[-0.5, 1.0, -0.25]).unwrap();
        assert_eq!(s.tf(), 1.75);
        assert_eq!(
            s.signed(0).collect::<std::vec::Vec<_>>(),
            [-0.5, 1.0, -0.25]
        );
        assert_eq!(s.level_at(0, 0.49), Some(Level::Lower));
        assert_eq!(s.level_at(0, 0.5), Some(Level::Upper));
        assert_eq!(s.level_at(0, 9.0), Some(Level::Lower));
        assert!(matches!(
            Schedule::<8>::from_signed(&[]),
            Err(Error::EmptySchedule)
        ));
        assert!(matches!(
            Schedule::<8>::from_signed(&[1.0, f64::NAN]),
            Err(Error::NonFinite { .. })
        ));
        assert!(matches!(
            Schedule::<8>::from_signed(&[1.0, 0.0]),
            Err(Error::InvalidSchedule { .. })
        ));
        assert!(matches!(
            Schedule::<2>::from_signed(&[1.0, -1.0, 1.0]),
            Err(Error::Capacity { capacity: 2, .. })
        ));
    }

    #[test]
    fn normalized_merges_and_drops() {
        let mut s = Schedule::<8>::new(1);
        for (l, d) in [
            (Level::Upper, 1.0),
            (Level::Lower, 0.0),
            (Level::Upper, 2.0),
        ] {
            s.push(Arc {
                input: 0,
                level: l,
                duration: d,
            })
            .unwrap();
        }
        let n = s.normalized();
        assert_eq!(n.signed(0).collect::<std::vec::Vec<_>>(), [3.0]);
    }
}
