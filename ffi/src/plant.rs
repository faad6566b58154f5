//! A built-in simulated plant: a model with its own parameters (the
//! model/plant mismatch of the learning experiment), integrated tightly
//! (Dormand–Prince, tolerances 1e-12), sampled every `period` seconds and
//! at `tf`, with optional seeded Gaussian measurement noise (the core's
//! `SimulatedPlant`). For tests and examples: a real controller measures
//! its real plant instead. A built-in model's plant runs through the
//! registry (`AnyModel::simulate`), a user plant's at its dimensions.

use mintime_core::learn::{Measurement, Plant, SimulatedPlant};
use mintime_core::registry::Sampling;
use mintime_core::schedule::Schedule;
use mintime_core::{ControlAffine, Error};
use nalgebra::SVector;

use crate::error::mintime_status;
use crate::ffi::{self, Opaque};
use crate::model::{mintime_model, visit, Builtin, Model, Visit};
use crate::schedule::mintime_schedule;
use crate::{K, MINTIME_MAX_SAMPLES, MINTIME_MAX_STATES, S};

/// A simulated plant.
pub struct mintime_plant {
    _private: [u8; 0],
}

/// A plant at erased dimensions; the last trial's samples are kept.
pub(crate) trait DynPlant {
    /// Runs a trial; returns the number of samples.
    fn run(&mut self, trial: usize, schedule: &Schedule<K>) -> Result<usize, Error>;
    /// Copies the last trial's samples (the buffers hold them all).
    fn copy(&self, times: &mut [f64], states: &mut [f64]);
}

struct PlantDyn<M, const N: usize, const R: usize> {
    plant: SimulatedPlant<M, N, R>,
    measurement: Box<Measurement<N, S>>,
}

impl<M, const N: usize, const R: usize> DynPlant for PlantDyn<M, N, R>
where
    M: ControlAffine<f64, N, R>,
{
    fn run(&mut self, trial: usize, schedule: &Schedule<K>) -> Result<usize, Error> {
        self.plant.run(trial, schedule, &mut self.measurement)?;
        Ok(self.measurement.len())
    }

    fn copy(&self, times: &mut [f64], states: &mut [f64]) {
        times.copy_from_slice(self.measurement.times());
        for (k, x) in self.measurement.states().iter().enumerate() {
            states[k * N..(k + 1) * N].copy_from_slice(x.as_slice());
        }
    }
}

/// A built-in model's plant: its values, initial state and sampling, and
/// the last trial's samples.
struct BuiltinPlant {
    model: Builtin,
    x0: [f64; MINTIME_MAX_STATES],
    n: usize,
    sampling: Sampling,
    times: Vec<f64>,
    states: Vec<f64>,
    len: usize,
}

impl DynPlant for BuiltinPlant {
    fn run(&mut self, trial: usize, schedule: &Schedule<K>) -> Result<usize, Error> {
        self.len = 0;
        let len = self.model.model.simulate(
            self.model.values(),
            &self.x0[..self.n],
            schedule,
            self.sampling,
            trial,
            &mut self.times,
            &mut self.states,
        )?;
        self.len = len;
        Ok(len)
    }

    fn copy(&self, times: &mut [f64], states: &mut [f64]) {
        times.copy_from_slice(&self.times[..self.len]);
        states.copy_from_slice(&self.states[..self.len * self.n]);
    }
}

/// The value behind a `mintime_plant`.
pub(crate) struct PlantData {
    inner: Box<dyn DynPlant>,
    n: usize,
    r: usize,
}

impl Opaque for mintime_plant {
    type Inner = PlantData;
}

struct PlantVisit {
    x0: [f64; MINTIME_MAX_STATES],
    period: f64,
    noise: f64,
    seed: u64,
}

impl Visit for PlantVisit {
    type Out = Result<Box<dyn DynPlant>, Error>;

    fn visit<M, const N: usize, const R: usize>(self, model: M) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Clone + 'static,
    {
        let x0 = SVector::<f64, N>::from_column_slice(&self.x0[..N]);
        let plant = SimulatedPlant::<M, N, R>::new(model, x0, self.period, self.noise, self.seed)?;
        Ok(Box::new(PlantDyn {
            plant,
            measurement: Box::new(Measurement::new()),
        }))
    }
}

/// Makes a simulated plant from a model (copied: set its parameters
/// first, e.g. `m1 = m2 = 1.4` for the paper's actual acrobot, or a
/// built-in model's documented mismatch), its initial
/// state `x0` (`n_states` values), the sample period (`> 0`), the standard
/// deviation of the measurement noise (`≥ 0`; 0 for exact samples) and the
/// noise seed. Trial `c`'s noise depends only on the seed and `c`.
///
/// # Safety
///
/// `model` is NULL or live; `x0` is NULL or holds `n_states` doubles; `out`
/// is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_plant_new_simulated(
    model: *const mintime_model,
    x0: *const f64,
    n_states: usize,
    period: f64,
    noise: f64,
    seed: u64,
    out: *mut *mut mintime_plant,
) -> mintime_status {
    ffi::boundary_on_work_stack("mintime_plant_new_simulated", || {
        let out = ffi::out(out, "out")?;
        // SAFETY: forwarded contract.
        let model = unsafe { ffi::borrow(model, "model") }?.clone();
        let (n, r) = model.dims();
        ffi::same_states(n_states, n)?;
        // SAFETY: forwarded contract.
        let x0s = unsafe { ffi::finite_slice(x0, n_states, "x0") }?;
        crate::schedule::check_period(period)?;
        ffi::finite_args(&[("noise", noise)])?;
        if noise < 0.0 {
            return Err(ffi::invalid(format!("noise = {noise} is negative")));
        }
        let mut x0 = [0.0; MINTIME_MAX_STATES];
        x0[..n].copy_from_slice(x0s);
        let inner: Box<dyn DynPlant> = match model {
            Model::Builtin(b) => Box::new(BuiltinPlant {
                model: b,
                x0,
                n,
                sampling: Sampling::new(period, noise, seed),
                times: vec![0.0; MINTIME_MAX_SAMPLES],
                states: vec![0.0; MINTIME_MAX_SAMPLES * n],
                len: 0,
            }),
            Model::User(_) => visit(
                &model,
                PlantVisit {
                    x0,
                    period,
                    noise,
                    seed,
                },
            )??,
        };
        out.write(ffi::into_handle(PlantData { inner, n, r }));
        Ok(())
    })
}

/// Frees a plant; NULL is a no-op.
///
/// # Safety
///
/// `plant` is NULL or a live handle, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn mintime_plant_free(plant: *mut mintime_plant) {
    // SAFETY: forwarded contract.
    ffi::boundary_void(|| unsafe { ffi::free(plant) });
}

/// Runs `schedule` as trial number `trial` and copies the samples: times
/// into `times` (`cap` doubles), states row-major into `states`
/// (`cap × N` doubles), the count into `*n_samples`. Query-length
/// convention on samples: `times == NULL && states == NULL && cap == 0`
/// only writes `*n_samples`; with `cap` too small the call returns
/// `MINTIME_STATUS_BUFFER_TOO_SMALL`, writes `*n_samples` and leaves the
/// buffers untouched. The run is deterministic, so querying first and
/// running again gives the same samples.
///
/// # Safety
///
/// `plant`, `schedule` are NULL or live; `times` is NULL or holds `cap`
/// doubles, `states` NULL or `cap × N`; `n_samples` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_plant_run(
    plant: *mut mintime_plant,
    trial: usize,
    schedule: *const mintime_schedule,
    times: *mut f64,
    states: *mut f64,
    cap: usize,
    n_samples: *mut usize,
) -> mintime_status {
    ffi::boundary_on_work_stack("mintime_plant_run", || {
        // SAFETY: forwarded contract.
        let p = unsafe { ffi::borrow_mut(plant, "plant") }?;
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow(schedule, "schedule") }?;
        let len = ffi::out(n_samples, "n_samples")?;
        crate::schedule::same_inputs(p.r, s.schedule.inputs())?;
        let query = times.is_null() && states.is_null() && cap == 0;
        if !query && times.is_null() {
            return Err(ffi::null("times"));
        }
        if !query && states.is_null() {
            return Err(ffi::null("states"));
        }
        if cap.checked_mul(p.n).is_none() {
            return Err(ffi::invalid("`cap` × N overflows"));
        }
        let n = p.inner.run(trial, &s.schedule)?;
        if query {
            len.write(n);
            return Ok(());
        }
        if cap < n {
            len.write(n);
            return Err(ffi::too_small("times", cap, n));
        }
        // SAFETY: forwarded contract: `times` holds `cap ≥ n` doubles.
        let t = unsafe { ffi::slice_mut(times, n, "times") }?;
        // SAFETY: forwarded contract: `states` holds `cap × N ≥ n × N`
        // doubles, and does not overlap `times`.
        let x = unsafe { ffi::slice_mut(states, n * p.n, "states") }?;
        p.inner.copy(t, x);
        len.write(n);
        Ok(())
    })
}
