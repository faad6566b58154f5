//! A measured trajectory: samples `(t_k, x_m(t_k))` and the terminal state,
//! in a fixed-capacity buffer, interpolated for the Jacobian of eq. (12).

use heapless::Vec;
use nalgebra::SVector;

use crate::trajectory::MeasuredStates;
use crate::Error;

/// Up to `S` samples of an `N`-state trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurement<const N: usize, const S: usize> {
    times: Vec<f64, S>,
    states: Vec<SVector<f64, N>, S>,
    terminal: SVector<f64, N>,
    tf: f64,
}

impl<const N: usize, const S: usize> Default for Measurement<N, S> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const S: usize> Measurement<N, S> {
    /// An empty measurement.
    pub const fn new() -> Self {
        Self {
            times: Vec::new(),
            states: Vec::new(),
            terminal: SVector::from_array_storage(nalgebra::ArrayStorage([[0.0; N]; 1])),
            tf: 0.0,
        }
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.times.clear();
        self.states.clear();
        self.tf = 0.0;
    }

    /// Appends a sample; the last sample pushed is the terminal state.
    pub fn push(&mut self, t: f64, x: &SVector<f64, N>) -> Result<(), Error> {
        let full = Error::Capacity {
            what: "measurement samples",
            capacity: S,
        };
        self.times.push(t).map_err(|_| full)?;
        if self.states.push(*x).is_err() {
            self.times.pop();
            return Err(full);
        }
        self.terminal = *x;
        self.tf = t;
        Ok(())
    }

    /// Sample times.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// Sampled states.
    pub fn states(&self) -> &[SVector<f64, N>] {
        &self.states
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// The time of the last sample.
    pub fn tf(&self) -> f64 {
        self.tf
    }

    /// Checks the measurement can be used for an update: at least two
    /// samples, the first at `t = 0`, strictly increasing times, every
    /// number finite, every state entry at most
    /// [`crate::error::MAX_STATE`] in magnitude, and the last sample at `tf`
    /// (relative `1e-9`).
    pub fn validate(&self, tf: f64) -> Result<(), Error> {
        if self.len() < 2 {
            return Err(Error::BadMeasurement {
                reason: "fewer than two samples",
            });
        }
        if self.times.iter().any(|t| !t.is_finite())
            || self.states.iter().any(|x| x.iter().any(|v| !v.is_finite()))
        {
            return Err(Error::BadMeasurement {
                reason: "non-finite sample",
            });
        }
        // Every entry is finite by now: what check_state refuses here is
        // the magnitude bound.
        if self
            .states
            .iter()
            .any(|x| crate::error::check_state(x.as_slice(), "sample").is_err())
        {
            return Err(Error::BadMeasurement {
                reason: "a sampled state entry beyond 1e9 in magnitude",
            });
        }
        if self.times[0].abs() > 1e-12 {
            return Err(Error::BadMeasurement {
                reason: "the first sample must be at t = 0",
            });
        }
        if self.times.windows(2).any(|w| w[1] <= w[0]) {
            return Err(Error::BadMeasurement {
                reason: "sample times must increase strictly",
            });
        }
        if (self.tf - tf).abs() > 1e-9 * tf.max(1.0) {
            return Err(Error::BadMeasurement {
                reason: "the last sample is not at the schedule's final time",
            });
        }
        Ok(())
    }

    /// Checks a valid measurement against the trial it claims to be
    /// (issue 27, item 8): it must start at the trial's initial state `x0`,
    /// within `FIRST_SAMPLE_SIGMAS` of the estimated noise `sigma` (per
    /// state component, where there is noise) plus a `1e-6` relative
    /// rounding allowance (a board measures in `f32`); and it must not be
    /// constant, which no bang-bang trial is (its input is never zero):
    /// a dead or frozen sensor.
    pub fn check_trial(
        &self,
        x0: &SVector<f64, N>,
        sigma: Option<&SVector<f64, N>>,
    ) -> Result<(), Error> {
        let first = self.states[0];
        if self.states.iter().all(|x| *x == first) {
            return Err(Error::BadMeasurement {
                reason: "every sample is the same state: a dead or frozen sensor (a bang-bang trial always moves the plant)",
            });
        }
        let off = (0..N).any(|i| {
            let noise = sigma.map_or(0.0, |s| FIRST_SAMPLE_SIGMAS * s[i]);
            (first[i] - x0[i]).abs() > 1e-6 * x0[i].abs().max(1.0) + noise
        });
        if off {
            return Err(Error::BadMeasurement {
                reason: "the first sample is not the trial's initial state x0 (beyond 6 noise deviations and 1e-6 relative): the plant did not start where the task says, or a sensor is offset or dead",
            });
        }
        Ok(())
    }

    /// Index `k` with `t_k ≤ t < t_{k+1}` (clamped to the ends).
    fn bracket(&self, t: f64) -> usize {
        let n = self.times.len();
        match self.times.binary_search_by(|p| p.total_cmp(&t)) {
            Ok(k) => k.min(n - 2),
            Err(k) => k.saturating_sub(1).min(n - 2),
        }
    }
}

/// How many estimated noise deviations the first sample may be off `x0`
/// ([`Measurement::check_trial`]): a false refusal once in 5·10⁸ samples
/// per state component.
pub const FIRST_SAMPLE_SIGMAS: f64 = 6.0;

impl<const N: usize, const S: usize> MeasuredStates<N> for Measurement<N, S> {
    /// Cubic (Catmull–Rom) interpolation between samples, linear in the
    /// first and last interval.
    fn state_at(&self, t: f64) -> SVector<f64, N> {
        let n = self.times.len();
        if n == 0 {
            return SVector::zeros();
        }
        if n == 1 {
            return self.states[0];
        }
        let k = self.bracket(t);
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let (x0, x1) = (self.states[k], self.states[k + 1]);
        let h = t1 - t0;
        let s = ((t - t0) / h).clamp(0.0, 1.0);
        if k == 0 || k + 2 >= n {
            return x0 + (x1 - x0) * s;
        }
        // Slopes by central differences over the neighbouring samples.
        let m0 = (x1 - self.states[k - 1]) * (h / (t1 - self.times[k - 1]));
        let m1 = (self.states[k + 2] - x0) * (h / (self.times[k + 2] - t0));
        let s2 = s * s;
        let s3 = s2 * s;
        x0 * (2.0 * s3 - 3.0 * s2 + 1.0)
            + m0 * (s3 - 2.0 * s2 + s)
            + x1 * (-2.0 * s3 + 3.0 * s2)
            + m1 * (s3 - s2)
    }

    fn terminal(&self) -> SVector<f64, N> {
        self.terminal
    }

    fn spacing(&self) -> f64 {
        if self.len() < 2 {
            return self.tf;
        }
        self.tf / (self.len() - 1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn interpolation_is_accurate_and_validation_catches_bad_samples() {
        let mut m = Measurement::<2, 256>::new();
        for k in 0..=100 {
            let t = k as f64 * 0.01;
            m.push(t, &Vector2::new(t.sin(), t.cos())).unwrap();
        }
        m.validate(1.0).unwrap();
        let x = m.state_at(0.505);
        assert!((x[0] - 0.505f64.sin()).abs() < 1e-7);
        assert!(m.validate(2.0).is_err());
        let mut bad = m.clone();
        bad.push(1.01, &Vector2::new(f64::NAN, 0.0)).unwrap();
        assert!(matches!(
            bad.validate(1.01),
            Err(Error::BadMeasurement { .. })
        ));
        let mut small = Measurement::<2, 2>::new();
        small.push(0.0, &Vector2::zeros()).unwrap();
        small.push(0.1, &Vector2::zeros()).unwrap();
        assert!(matches!(
            small.push(0.2, &Vector2::zeros()),
            Err(Error::Capacity { .. })
        ));
    }
}
