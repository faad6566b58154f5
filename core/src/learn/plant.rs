//! "The actual system": something that executes a schedule and returns the
//! measured trajectory. [`SimulatedPlant`] builds one from any model with
//! its own parameters (the model/plant mismatch), sampling at a fixed rate
//! with optional seeded Gaussian measurement noise.

use nalgebra::SVector;

use super::measurement::Measurement;
use crate::integrate::{Integrator, Sensitivity, Tolerances};
use crate::schedule::Schedule;
use crate::trajectory::{sample_count, simulate_sampled_lagged};
use crate::{ControlAffine, Error};

/// Executes a schedule and measures it.
pub trait Plant<const N: usize, const K: usize, const S: usize> {
    /// Runs `schedule` as trial number `trial` and fills `out` with the
    /// samples (the last one at `tf` is the terminal state).
    fn run(
        &mut self,
        trial: usize,
        schedule: &Schedule<K>,
        out: &mut Measurement<N, S>,
    ) -> Result<(), Error>;
}

impl<P, const N: usize, const K: usize, const S: usize> Plant<N, K, S> for &mut P
where
    P: Plant<N, K, S> + ?Sized,
{
    fn run(
        &mut self,
        trial: usize,
        schedule: &Schedule<K>,
        out: &mut Measurement<N, S>,
    ) -> Result<(), Error> {
        (**self).run(trial, schedule, out)
    }
}

/// A small, seedable generator (SplitMix64) for reproducible noise.
#[derive(Clone, Copy, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `(0, 1]`.
    pub fn next_unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// Standard normal, by Box–Muller.
    pub fn next_gaussian(&mut self) -> f64 {
        let (u1, u2) = (self.next_unit(), self.next_unit());
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(core::f64::consts::TAU * u2)
    }
}

/// A simulated plant: a model with its own parameters, integrated tightly,
/// sampled every `period` seconds, with noise of standard deviation
/// `noise` on every measured state (seeded per trial, so a trial's noise
/// does not depend on what ran before it).
#[derive(Clone, Debug)]
pub struct SimulatedPlant<M, const N: usize, const R: usize> {
    model: M,
    x0: SVector<f64, N>,
    integrator: Integrator,
    period: f64,
    noise: f64,
    seed: u64,
    input_lag: f64,
    inputs: core::marker::PhantomData<[(); R]>,
}

impl<M, const N: usize, const R: usize> SimulatedPlant<M, N, R> {
    /// A plant from a model, its initial state, the sample period and the
    /// noise level (`0` for exact measurements).
    pub fn new(
        model: M,
        x0: SVector<f64, N>,
        period: f64,
        noise: f64,
        seed: u64,
    ) -> Result<Self, Error> {
        crate::error::check_state(x0.as_slice(), "plant initial state")?;
        if !(period.is_finite() && period > 0.0) {
            return Err(Error::InvalidSettings {
                reason: "sample period must be positive and finite",
            });
        }
        if !(noise.is_finite() && noise >= 0.0) {
            return Err(Error::InvalidSettings {
                reason: "noise level must be finite and non-negative",
            });
        }
        let tol = Tolerances {
            rtol: 1e-12,
            atol: 1e-12,
            ..Tolerances::default()
        };
        Ok(Self {
            model,
            x0,
            integrator: Integrator::new(tol, Sensitivity::Variational)?,
            period,
            noise,
            seed,
            input_lag: 0.0,
            inputs: core::marker::PhantomData,
        })
    }

    /// The plant with actuators that lag behind the schedule by a
    /// first-order filter of time constant `lag` seconds
    /// ([`crate::trajectory::simulate_sampled_lagged`]; `0`: none).
    pub fn with_input_lag(mut self, lag: f64) -> Result<Self, Error> {
        if !(lag.is_finite() && lag >= 0.0) {
            return Err(Error::InvalidSettings {
                reason: "input lag must be finite and non-negative",
            });
        }
        self.input_lag = lag;
        Ok(self)
    }

    /// The plant's model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The sample period.
    pub fn period(&self) -> f64 {
        self.period
    }
}

impl<M, const N: usize, const R: usize, const K: usize, const S: usize> Plant<N, K, S>
    for SimulatedPlant<M, N, R>
where
    M: ControlAffine<f64, N, R>,
{
    fn run(
        &mut self,
        trial: usize,
        schedule: &Schedule<K>,
        out: &mut Measurement<N, S>,
    ) -> Result<(), Error> {
        out.clear();
        let schedule = schedule.normalized();
        // Refused before anything is integrated: a tiny period or a huge
        // final time would otherwise integrate up to the capacity first.
        sample_count(schedule.tf(), self.period, S, "measurement samples")?;
        let mut rng =
            SplitMix64::new(self.seed ^ (trial as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
        let noise = self.noise;
        simulate_sampled_lagged::<M, N, R, K>(
            &self.model,
            &self.x0,
            &schedule,
            &mut self.integrator,
            Some(self.period),
            self.input_lag,
            &mut |t, x| {
                let measured = if noise > 0.0 {
                    x.map(|v| v + noise * rng.next_gaussian())
                } else {
                    *x
                };
                out.push(t, &measured)
            },
        )?;
        Ok(())
    }
}
