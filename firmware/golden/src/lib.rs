//! Code the firmware shares with the host: the golden vectors.
//!
//! Golden vectors: numeric routines whose results the board (Cortex-M4F,
//! hardware single precision) and the host (x86-64, SSE) must produce bit
//! for bit. Both print [`write_report`]'s lines; `firmware/test.sh` diffs
//! them.
//!
//! - `rk4`: 100 steps of [`rk4_step`] on `Acrobot<f32>` (the paper's plant,
//!   `u = u_max`, `h = 1 ms`) from a fixed state: exercises the FPU's
//!   `+ − × ÷`, the core's `f32` `sincosf` and the mass-matrix solve;
//! - `crc32`: the frame CRC of a fixed 1 KiB buffer;
//! - `trial`: the terminal sample of the board's real-time tasks in their
//!   zero-latency discrete-event loop ([`mintime_board::VirtualPlant`]:
//!   the executor at 25 MHz counts, the sampler, the simulated `f32`
//!   acrobot with its steps split at the switches) running the paper's
//!   learned schedule. `golden-host`'s tests bound it against the `f64`
//!   plant.
//!
//! IEEE 754 makes `+ − × ÷ √` and fused multiply-add correctly rounded on
//! both sides, and `libm` is the same Rust source on both, so any
//! difference is a real portability bug (flush-to-zero, a fused operation
//! on one side only, a different `sin`).
#![no_std]

use core::fmt::Write;

use mintime_board::crc::crc32;
use mintime_board::plants::acrobot_param_list;
use mintime_board::{BoardPlant, PlantSetup, VirtualPlant};
use mintime_core::integrate::rk4_step;
use mintime_core::models::{acrobot, Acrobot, AcrobotParams};
use mintime_core::{ControlAffine, Schedule};
use nalgebra::{SVector, Vector1};

/// Samples the golden trial's plant holds (the paper's schedule at 10 ms
/// needs 761).
pub const TRIAL_SAMPLES: usize = 1024;

/// The plant of the golden trial.
pub type GoldenPlant = VirtualPlant<4, 1, 32, TRIAL_SAMPLES>;

/// The board's timer clock (Hz).
pub const CLOCK_HZ: u32 = 25_000_000;

/// 100 RK4 steps of the f32 acrobot from a fixed state.
pub fn rk4_acrobot() -> Result<[f32; 4], mintime_core::Error> {
    let model = Acrobot::<f32>::new(AcrobotParams::paper_plant())?;
    let u = Vector1::new(model.input_bounds().1[0]);
    let mut x = SVector::<f32, 4>::new(0.1, -0.2, 0.3, -0.4);
    let mut rhs = |x: &SVector<f32, 4>| model.dynamics(x, &u);
    for _ in 0..100 {
        x = rk4_step(&mut rhs, &x, 1e-3)?;
    }
    Ok([x[0], x[1], x[2], x[3]])
}

/// The CRC-32 of bytes `(i * 7 + i / 256) mod 256`, `i < 1024`.
pub fn crc_buffer() -> u32 {
    let mut buf = [0u8; 1024];
    for (i, b) in buf.iter_mut().enumerate() {
        *b = (i * 7 + i / 256) as u8;
    }
    crc32(&buf)
}

/// The plant setup of the golden trial (and of the selftest's trials).
pub fn setup(period: f64) -> PlantSetup {
    let mut params = heapless::Vec::new();
    for v in acrobot_param_list(&AcrobotParams::paper_plant()) {
        let _ = params.push(v);
    }
    let mut x0 = heapless::Vec::new();
    for _ in 0..4 {
        let _ = x0.push(0.0);
    }
    PlantSetup {
        model: mintime_board::protocol::PlantModel::Builtin(
            heapless::String::try_from(mintime_board::model::ACROBOT).unwrap_or_default(),
        ),
        params,
        x0,
        period,
        noise: 0.0,
        seed: 1,
    }
}

/// Runs the paper's learned schedule on `plant` (10 ms samples); returns
/// the sample count and the terminal sample.
pub fn trial(plant: &mut GoldenPlant) -> Result<(usize, f64, [f32; 4]), mintime_core::Error> {
    plant.configure(&setup(0.01))?;
    let schedule = Schedule::<32>::from_signed(&acrobot::PAPER_LEARNED)?;
    plant.start(0, &schedule)?;
    let n = plant
        .poll()
        .ok_or(mintime_core::Error::InvalidSettings {
            reason: "the golden trial did not finish",
        })??
        .samples;
    let s = plant
        .sample(n - 1)
        .ok_or(mintime_core::Error::InvalidSettings {
            reason: "no terminal sample",
        })?;
    let mut x = [0f32; 4];
    for (d, v) in x.iter_mut().zip(s.1.iter()) {
        *d = *v as f32; // exact: the samples are f32 values widened
    }
    Ok((n, s.0, x))
}

/// Writes the golden lines (`golden <name> <hex bits>…`).
pub fn write_report<W: Write>(out: &mut W, plant: &mut GoldenPlant) -> core::fmt::Result {
    match rk4_acrobot() {
        Ok(x) => writeln!(
            out,
            "golden rk4 {:08x} {:08x} {:08x} {:08x}",
            x[0].to_bits(),
            x[1].to_bits(),
            x[2].to_bits(),
            x[3].to_bits()
        )?,
        Err(e) => writeln!(out, "golden rk4 error {e:?}")?,
    }
    writeln!(out, "golden crc32 {:08x}", crc_buffer())?;
    match trial(plant) {
        Ok((n, t, x)) => writeln!(
            out,
            "golden trial {n} {:016x} {:08x} {:08x} {:08x} {:08x}",
            t.to_bits(),
            x[0].to_bits(),
            x[1].to_bits(),
            x[2].to_bits(),
            x[3].to_bits()
        )?,
        Err(e) => writeln!(out, "golden trial error {e:?}")?,
    }
    Ok(())
}
