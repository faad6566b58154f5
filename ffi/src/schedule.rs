//! Bang-bang schedules: signed switching intervals (the paper's
//! parameterisation, `tf = Σ |Δt_i|`), and their evaluation in a control
//! loop.
//!
//! A schedule carries the input bounds it is evaluated with: a schedule
//! from a solve, a learner or a plant has its model's; one made by
//! [`mintime_schedule_new`] has `u_min = −1`, `u_max = +1` (the level's
//! sign) until [`mintime_schedule_set_bounds`].
//!
//! **Rounding rule.** At a switching instant the later interval wins:
//! [`mintime_schedule_input_at`] at exactly `t_i` gives the input of
//! interval `i + 1`. Tick `k` of a loop with period `T` covers
//! `[kT, (k+1)T)` and takes the input at `t = kT` (computed as
//! `(double)k * T`); so a switch takes effect on the first tick whose
//! start time is `≥` the switch instant. At and after `tf` the input of the
//! last interval is returned; [`mintime_schedule_tick_count`] gives the
//! number of ticks that start before `tf`.

use mintime_core::schedule::Schedule;

use crate::error::mintime_status;
use crate::ffi::{self, Failure, Opaque, Result};
use crate::{K, MINTIME_MAX_INPUTS};

/// A bang-bang schedule with its input bounds.
pub struct mintime_schedule {
    _private: [u8; 0],
}

/// The value behind a `mintime_schedule`.
#[derive(Clone, Debug)]
pub(crate) struct ScheduleData {
    pub schedule: Schedule<K>,
    pub lower: [f64; MINTIME_MAX_INPUTS],
    pub upper: [f64; MINTIME_MAX_INPUTS],
}

impl Opaque for mintime_schedule {
    type Inner = ScheduleData;
}

impl ScheduleData {
    /// A schedule evaluated with the given bounds.
    pub fn with_bounds(
        schedule: Schedule<K>,
        bounds: ([f64; MINTIME_MAX_INPUTS], [f64; MINTIME_MAX_INPUTS]),
    ) -> Self {
        Self {
            schedule,
            lower: bounds.0,
            upper: bounds.1,
        }
    }

    fn input_at(&self, t: f64, u: &mut [f64]) {
        for (j, slot) in u.iter_mut().enumerate() {
            // Validated schedules have intervals for every input.
            let level = self
                .schedule
                .level_at(j, t)
                .unwrap_or(mintime_core::Level::Upper);
            *slot = level.pick(self.lower[j], self.upper[j]);
        }
    }
}

/// Makes a schedule from signed intervals: `counts[j]` intervals for input
/// `j` (`n_inputs` entries), concatenated in `signed_intervals`. Every value
/// non-zero and finite; every input's total equal; at most
/// `MINTIME_MAX_INTERVALS` in all.
///
/// # Safety
///
/// `signed_intervals` is NULL or holds `Σ counts` doubles; `counts` is NULL
/// or holds `n_inputs` values; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_schedule_new(
    signed_intervals: *const f64,
    counts: *const usize,
    n_inputs: usize,
    out: *mut *mut mintime_schedule,
) -> mintime_status {
    ffi::boundary("mintime_schedule_new", || {
        let out = ffi::out(out, "out")?;
        if !(1..=MINTIME_MAX_INPUTS).contains(&n_inputs) {
            return Err(Failure::new(
                mintime_status::UnsupportedDimension,
                format!("{n_inputs} inputs: supported are 1..={MINTIME_MAX_INPUTS}"),
            ));
        }
        // SAFETY: forwarded contract.
        let counts = unsafe { ffi::slice(counts, n_inputs, "counts") }?;
        let total = counts.iter().try_fold(0usize, |a, &c| a.checked_add(c));
        let total = match total {
            Some(t) if t <= K => t,
            _ => {
                return Err(Failure::new(
                    mintime_status::Capacity,
                    format!("more than MINTIME_MAX_INTERVALS = {K} intervals"),
                ))
            }
        };
        // SAFETY: forwarded contract, `total` doubles.
        let values = unsafe { ffi::finite_slice(signed_intervals, total, "signed_intervals") }?;
        let mut lists: [&[f64]; MINTIME_MAX_INPUTS] = [&[]; MINTIME_MAX_INPUTS];
        let mut start = 0;
        for (j, &c) in counts.iter().enumerate() {
            lists[j] = &values[start..start + c];
            start += c;
        }
        let schedule = Schedule::<K>::from_signed_inputs(&lists[..n_inputs])?;
        if let Some((j, b)) = schedule.mismatched_end() {
            let a = schedule.tf();
            return Err(Failure::new(
                mintime_status::InvalidSchedule,
                format!("input {j} lasts {b} s, input 0 lasts {a} s: every input must end at the same tf"),
            ));
        }
        out.write(ffi::into_handle(ScheduleData::with_bounds(
            schedule,
            ([-1.0; MINTIME_MAX_INPUTS], [1.0; MINTIME_MAX_INPUTS]),
        )));
        Ok(())
    })
}

/// Frees a schedule; NULL is a no-op.
///
/// # Safety
///
/// `schedule` is NULL or a live handle, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn mintime_schedule_free(schedule: *mut mintime_schedule) {
    // SAFETY: forwarded contract.
    ffi::boundary_void(|| unsafe { ffi::free(schedule) });
}

/// Sets the bounds the schedule is evaluated with (`n_inputs` values each,
/// equal to the schedule's inputs, `u_min[j] < u_max[j]`).
///
/// # Safety
///
/// `schedule` is NULL or live and not in use elsewhere; `u_min`, `u_max`
/// are NULL or hold `n_inputs` doubles.
#[no_mangle]
pub unsafe extern "C" fn mintime_schedule_set_bounds(
    schedule: *mut mintime_schedule,
    u_min: *const f64,
    u_max: *const f64,
    n_inputs: usize,
) -> mintime_status {
    ffi::boundary("mintime_schedule_set_bounds", || {
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow_mut(schedule, "schedule") }?;
        same_inputs(n_inputs, s.schedule.inputs())?;
        // SAFETY: forwarded contract.
        let lower = unsafe { ffi::finite_slice(u_min, n_inputs, "u_min") }?;
        // SAFETY: forwarded contract.
        let upper = unsafe { ffi::finite_slice(u_max, n_inputs, "u_max") }?;
        for j in 0..n_inputs {
            if lower[j] >= upper[j] {
                return Err(mintime_core::Error::BadBounds { input: j }.into());
            }
        }
        s.lower[..n_inputs].copy_from_slice(lower);
        s.upper[..n_inputs].copy_from_slice(upper);
        Ok(())
    })
}

pub(crate) fn same_inputs(given: usize, schedule: usize) -> Result<()> {
    if given == schedule {
        Ok(())
    } else {
        Err(Failure::new(
            mintime_status::DimensionMismatch,
            format!("{given} inputs given, the schedule has {schedule}"),
        ))
    }
}

/// Writes the schedule's number of inputs and of intervals (all inputs).
///
/// # Safety
///
/// `schedule` is NULL or live; the out-pointers are NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_schedule_dims(
    schedule: *const mintime_schedule,
    n_inputs: *mut usize,
    n_intervals: *mut usize,
) -> mintime_status {
    ffi::boundary("mintime_schedule_dims", || {
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow(schedule, "schedule") }?;
        let (a, b) = (
            ffi::out(n_inputs, "n_inputs")?,
            ffi::out(n_intervals, "n_intervals")?,
        );
        a.write(s.schedule.inputs());
        b.write(s.schedule.len());
        Ok(())
    })
}

/// Writes the final time `tf = Σ |Δt_i|` (of input 0).
///
/// # Safety
///
/// `schedule` is NULL or live; `tf` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_schedule_tf(
    schedule: *const mintime_schedule,
    tf: *mut f64,
) -> mintime_status {
    ffi::boundary("mintime_schedule_tf", || {
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow(schedule, "schedule") }?;
        ffi::out(tf, "tf")?.write(s.schedule.tf());
        Ok(())
    })
}

/// Copies input `input`'s signed intervals (`+` at `u_max`, `−` at
/// `u_min`), under the query-length convention.
///
/// # Safety
///
/// `schedule` is NULL or live; `buf` is NULL or holds `cap` doubles; `len`
/// is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_schedule_signed(
    schedule: *const mintime_schedule,
    input: usize,
    buf: *mut f64,
    cap: usize,
    len: *mut usize,
) -> mintime_status {
    ffi::boundary("mintime_schedule_signed", || {
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow(schedule, "schedule") }?;
        if input >= s.schedule.inputs() {
            return Err(ffi::invalid(format!(
                "input {input} out of range: the schedule has {} inputs",
                s.schedule.inputs()
            )));
        }
        let n = s.schedule.arcs_of(input).len();
        // SAFETY: forwarded contract.
        if let Some(dst) = unsafe { ffi::query_buffer(buf, cap, len, n, "buf") }? {
            for (d, v) in dst.iter_mut().zip(s.schedule.signed(input)) {
                *d = v;
            }
        }
        Ok(())
    })
}

/// The caller's input vector, checked to be as long as the schedule has
/// inputs (`MINTIME_STATUS_DIMENSION_MISMATCH` otherwise).
///
/// # Safety
///
/// `u` is NULL or holds `u_len` doubles for `'a`.
unsafe fn check_u<'a>(s: &ScheduleData, u: *mut f64, u_len: usize) -> Result<&'a mut [f64]> {
    let r = s.schedule.inputs();
    if u_len != r {
        return Err(Failure::new(
            mintime_status::DimensionMismatch,
            format!("`u_len` is {u_len}, the schedule has {r} inputs"),
        ));
    }
    // SAFETY: `u` holds `u_len = r` doubles (contract).
    unsafe { ffi::slice_mut(u, r, "u") }
}

/// Writes the input vector at time `t ≥ 0` into `u` (`u_len` values, the
/// schedule's number of inputs; another length is
/// `MINTIME_STATUS_DIMENSION_MISMATCH`). At a switching instant the later
/// interval wins; at and after `tf`, the last interval's input.
/// Allocation-free: suitable for a control loop.
///
/// # Safety
///
/// `schedule` is NULL or live; `u` is NULL or holds `u_len` doubles.
#[no_mangle]
pub unsafe extern "C" fn mintime_schedule_input_at(
    schedule: *const mintime_schedule,
    t: f64,
    u: *mut f64,
    u_len: usize,
) -> mintime_status {
    ffi::boundary("mintime_schedule_input_at", || {
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow(schedule, "schedule") }?;
        ffi::finite_args(&[("t", t)])?;
        if t < 0.0 {
            return Err(ffi::invalid(format!("t = {t} is negative")));
        }
        // SAFETY: forwarded contract.
        let dst = unsafe { check_u(s, u, u_len) }?;
        s.input_at(t, dst);
        Ok(())
    })
}

/// Writes the input vector of tick `tick` of a loop with period `period`
/// (`> 0`) into `u` (`u_len` values, as [`mintime_schedule_input_at`]):
/// tick `k` covers `[kT, (k+1)T)` and takes the input at
/// `t = (double)k * T`, so a switch takes effect on the first tick whose
/// start is `≥` the switch instant.
///
/// # Safety
///
/// `schedule` is NULL or live; `u` is NULL or holds `u_len` doubles.
#[no_mangle]
pub unsafe extern "C" fn mintime_schedule_input_at_tick(
    schedule: *const mintime_schedule,
    tick: u64,
    period: f64,
    u: *mut f64,
    u_len: usize,
) -> mintime_status {
    ffi::boundary("mintime_schedule_input_at_tick", || {
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow(schedule, "schedule") }?;
        check_period(period)?;
        let t = tick as f64 * period;
        ffi::finite_args(&[("tick * period", t)])?;
        // SAFETY: forwarded contract.
        let dst = unsafe { check_u(s, u, u_len) }?;
        s.input_at(t, dst);
        Ok(())
    })
}

pub(crate) fn check_period(period: f64) -> Result<()> {
    ffi::finite_args(&[("period", period)])?;
    if period <= 0.0 {
        return Err(ffi::invalid(format!("period = {period} must be positive")));
    }
    Ok(())
}

/// Writes the number of ticks of period `period` that start before `tf`:
/// the smallest `n` with `(double)n * period ≥ tf`.
///
/// # Safety
///
/// `schedule` is NULL or live; `ticks` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn mintime_schedule_tick_count(
    schedule: *const mintime_schedule,
    period: f64,
    ticks: *mut u64,
) -> mintime_status {
    ffi::boundary("mintime_schedule_tick_count", || {
        // SAFETY: forwarded contract.
        let s = unsafe { ffi::borrow(schedule, "schedule") }?;
        check_period(period)?;
        let ticks = ffi::out(ticks, "ticks")?;
        let tf = s.schedule.tf();
        let estimate = (tf / period).ceil();
        if !estimate.is_finite() || estimate >= 1e15 {
            return Err(ffi::invalid(format!(
                "tf / period = {estimate} ticks is too many"
            )));
        }
        let mut n = estimate as u64;
        while n > 0 && (n - 1) as f64 * period >= tf {
            n -= 1;
        }
        while (n as f64) * period < tf {
            n += 1;
        }
        ticks.write(n);
        Ok(())
    })
}
