//! The noise-aware stop: with measurement noise the terminal error never
//! falls below a fixed tolerance, so a learner stops instead when its
//! update is statistically indistinguishable from the noise.
//!
//! Both learners' updates are driven by the measured terminal error
//! `e = x_m(tf) − xf` (the paper's `−k_r A⁺ e`, the exact learner's bias
//! shift). When `e` is consistent with zero under the measurement noise,
//! what remains of the update is the noise itself (and, for the paper
//! learner, its deterministic null-space term, which must still be below
//! tolerance).
//!
//! - **Noise level**, model-free, from the trial's own samples: inside a
//!   constant-input stretch with uniform spacing `h`, the sixth difference
//!   `d⁶_k = Σ_j (−1)^j C(6, j) x_{k+j−3}` of white noise of variance `σ²`
//!   is Gaussian with variance `924 σ²`, and that of a smooth trajectory is
//!   `O(h⁶)`. The eighth difference of white noise has variance `12870 σ²`
//!   (ratio 13.9); of a smooth trajectory it is `O(h²)` times the sixth.
//!   Per state component, the medians of `(d⁶)²` and `(d⁸)²` over the
//!   windows (medians, not means: on the pendubot's fast swing a few
//!   windows' `h⁶ x⁽⁶⁾` outweighs a noise of 1e-4 in a mean and hid it; a
//!   median ignores any minority of windows). The samples are
//!   noise-dominated when the ratio of the medians' sums is above
//!   [`NOISE_RATIO`]; then `σ̂_i² = median((d⁶_i)²) / (924 · 0.4549)`, the
//!   median of χ² with one degree of freedom being 0.4549. Otherwise there
//!   is no noise to speak of, and the learners keep their fixed
//!   tolerances.
//! - **Test**: `χ² = Σ_i (e_i/σ̂_i)²` against the 99 % quantile of the
//!   χ² distribution with `N` degrees of freedom (Wilson–Hilferty),
//!   passed on [`NOISE_TRIALS`] consecutive trials.
//! - **The schedule's drift.** The paper learner's null-space term follows
//!   the model's Jacobian along the *measured* trajectory, so under noise
//!   it never falls below a fixed tolerance either; and where the plant
//!   amplifies the schedule's own jitter (the pendubot's unstable upright)
//!   the terminal error settles above the measurement noise, so the χ²
//!   test never passes. At a fixed point the trial-to-trial changes of
//!   `tf` have zero mean; before it they drift one way. Over the last
//!   [`DRIFT_WINDOW`] changes, the drift is indistinguishable from the
//!   noise when `|mean| ≤ 3.25 s/√W` (a two-sided t-test at 1 % with
//!   `W − 1 = 9` degrees of freedom, `s` the sample standard deviation), or
//!   when every change is below the step tolerance. The paper learner
//!   stops when both pass. The exact learner stops on the χ² test alone
//!   (its step is the noise's once on target), and only when its re-solve
//!   is a verified extremal: a final time that no longer drifts is not
//!   enough there, since under heavy noise its identification can settle
//!   for a while on a model whose optimum misses the target by far.

use nalgebra::SVector;

use super::measurement::Measurement;
use crate::trajectory::Plan;
use crate::Error;

/// The samples are noise-dominated when the ratio of the medians of `d⁸²`
/// and `d⁶²` is above this (white noise: 12870/924 = 13.9; a smooth
/// trajectory: ≪ 1).
pub const NOISE_RATIO: f64 = 7.0;
/// Consecutive trials the χ² test must pass before the learner stops.
pub const NOISE_TRIALS: usize = 3;
/// The test's level: the quantile's standard normal deviate (99 %).
const Z_99: f64 = 2.326_347_874_040_841;
/// Trial-to-trial changes of `tf` the drift test looks at.
pub const DRIFT_WINDOW: usize = 10;
/// The drift test's two-sided 1 % point: Student's t with 9 degrees of
/// freedom.
const T_995_9: f64 = 3.249_835_541_592_15;
/// A noise level below this is rounding, not measurement noise.
pub const NOISE_FLOOR: f64 = 1e-11;
/// Fewer difference windows than this give no estimate.
const MIN_WINDOWS: usize = 20;

/// The test made on one trial.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NoiseTest {
    /// Largest estimated noise standard deviation over the state components.
    pub sigma: f64,
    /// `Σ_i (e_i/σ̂_i)²`.
    pub chi2: f64,
    /// The 99 % quantile of χ² with `dof` degrees of freedom.
    pub threshold: f64,
    /// Degrees of freedom (the number of states).
    pub dof: usize,
    /// `chi2 ≤ threshold`.
    pub passed: bool,
}

/// What the stop remembers between trials.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NoiseRecord {
    /// Consecutive trials that passed the test, up to the last one.
    pub passed_in_a_row: usize,
    /// `tf` of the last trial.
    #[serde(default)]
    pub last_tf: Option<f64>,
    /// The last [`DRIFT_WINDOW`] changes of `tf` between trials, oldest
    /// first.
    #[serde(default)]
    pub tf_changes: heapless::Vec<f64, DRIFT_WINDOW>,
}

impl NoiseRecord {
    /// Checks a saved record.
    pub fn check(&self) -> Result<(), Error> {
        if self.passed_in_a_row > 1 << 30
            || self.last_tf.is_some_and(|t| !t.is_finite())
            || self.tf_changes.iter().any(|d| !d.is_finite())
        {
            return Err(Error::InvalidSchedule {
                reason: "saved noise record is implausible",
            });
        }
        Ok(())
    }

    /// The record after a trial of final time `tf` with this test, and
    /// whether the learner may stop on the noise (the test passed on
    /// [`NOISE_TRIALS`] trials in a row).
    pub fn after(&self, test: Option<&NoiseTest>, tf: f64) -> (Self, bool) {
        let passed_in_a_row = match test {
            Some(t) if t.passed => self.passed_in_a_row + 1,
            _ => 0,
        };
        let mut tf_changes = self.tf_changes.clone();
        if let Some(last) = self.last_tf {
            if tf_changes.is_full() {
                tf_changes.remove(0);
            }
            let _ = tf_changes.push(tf - last); // room made above
        }
        (
            Self {
                passed_in_a_row,
                last_tf: Some(tf),
                tf_changes,
            },
            passed_in_a_row >= NOISE_TRIALS,
        )
    }

    /// Whether the last [`DRIFT_WINDOW`] changes of `tf` are
    /// indistinguishable from zero drift (see the module doc), or all
    /// below `tolerance`; `false` until the window is full.
    pub fn drift_is_noise(&self, tolerance: f64) -> bool {
        let w = self.tf_changes.len();
        if w < DRIFT_WINDOW {
            return false;
        }
        if self.tf_changes.iter().all(|d| d.abs() <= tolerance) {
            return true;
        }
        let mean = self.tf_changes.iter().sum::<f64>() / w as f64;
        let var = self
            .tf_changes
            .iter()
            .map(|d| (d - mean) * (d - mean))
            .sum::<f64>()
            / (w - 1) as f64;
        mean.abs() <= T_995_9 * libm::sqrt(var / w as f64)
    }
}

/// The 99 % quantile of χ² with `dof` degrees of freedom, by the
/// Wilson–Hilferty cube approximation (relative error below 1 % from 2
/// degrees of freedom on).
pub fn chi2_quantile_99(dof: usize) -> f64 {
    let k = dof.max(1) as f64;
    let a = 2.0 / (9.0 * k);
    let c = 1.0 - a + Z_99 * libm::sqrt(a);
    k * c * c * c
}

/// The sixth and eighth differences of every window of nine uniformly
/// spaced samples inside one segment of `plan`, in time order.
fn for_each_window<const N: usize, const R: usize, const K: usize, const S: usize>(
    plan: &Plan<R, K>,
    measurement: &Measurement<N, S>,
    mut visit: impl FnMut(&SVector<f64, N>, &SVector<f64, N>),
) {
    let times = measurement.times();
    let states = measurement.states();
    let end = |s: &crate::trajectory::Segment<R>| s.start + s.duration + 1e-12;
    // The segments and the windows are both in time order: the only
    // segment that can hold a window is the first that ends after it.
    let mut segment = 0;
    for k in 4..times.len().saturating_sub(4) {
        let (t0, t1) = (times[k - 4], times[k + 4]);
        let h = times[k] - times[k - 1];
        let uniform = (1..9).all(|j| {
            let hj = times[k + j - 4] - times[k + j - 5];
            (hj - h).abs() <= 1e-9 * h
        });
        while plan.segments.get(segment).is_some_and(|s| end(s) < t1) {
            segment += 1;
        }
        // Inside one segment: no switch inside the window.
        let inside = plan
            .segments
            .get(segment)
            .is_some_and(|s| t0 >= s.start - 1e-12 && t1 <= end(s));
        if !(uniform && inside) {
            continue;
        }
        let x = |j: usize| states[k + j - 4];
        let d6 = x(1) - x(2) * 6.0 + x(3) * 15.0 - x(4) * 20.0 + x(5) * 15.0 - x(6) * 6.0 + x(7);
        let d8 = x(0) - x(1) * 8.0 + x(2) * 28.0 - x(3) * 56.0 + x(4) * 70.0 - x(5) * 56.0
            + x(6) * 28.0
            - x(7) * 8.0
            + x(8);
        visit(&d6, &d8);
    }
}

/// The median of χ² with one degree of freedom: that of `d²` for a
/// Gaussian `d` of unit variance.
const MEDIAN_CHI2_1: f64 = 0.454_936_423_119_572_7;
/// Bisection steps of the medians over the bit patterns of non-negative
/// `f64`s (monotone in the value, 52 mantissa bits): from below 2⁶³, 20
/// halvings leave a relative width below 2⁻⁹ (0.1 % in `σ̂`).
const MEDIAN_STEPS: usize = 20;

/// The per-component noise standard deviation of a measurement, `None`
/// when the samples are not noise-dominated (see the module doc).
pub fn noise_level<const N: usize, const R: usize, const K: usize, const S: usize>(
    plan: &Plan<R, K>,
    measurement: &Measurement<N, S>,
) -> Option<SVector<f64, N>> {
    let mut windows = 0usize;
    let mut top = [0.0f64; 2];
    for_each_window(plan, measurement, |d6, d8| {
        windows += 1;
        top[0] = top[0].max(d6.amax() * d6.amax());
        top[1] = top[1].max(d8.amax() * d8.amax());
    });
    if windows < MIN_WINDOWS || !(top[0].is_finite() && top[1].is_finite()) || top[0] == 0.0 {
        return None;
    }
    // Medians, not means, of the squared differences: the few windows
    // where the trajectory's own h⁶ x⁽⁶⁾ is large (a fast swing) dominate a
    // mean and hide the noise everywhere else. For white noise the
    // medians' ratio is the variances' (both are scaled χ²₁). Found by
    // bisection (no storage): the lower median, the smallest value with at
    // least half the windows at or below it.
    let half = windows.div_ceil(2);
    let mut lo = [[0u64; N]; 2];
    let mut hi = [[top[0].to_bits(); N], [top[1].to_bits(); N]];
    for _ in 0..MEDIAN_STEPS {
        let mut mid = [[0u64; N]; 2];
        let mut thresholds = [[0.0f64; N]; 2];
        for q in 0..2 {
            for i in 0..N {
                mid[q][i] = lo[q][i] + (hi[q][i] - lo[q][i]) / 2;
                thresholds[q][i] = f64::from_bits(mid[q][i]);
            }
        }
        let mut below = [[0usize; N]; 2];
        for_each_window(plan, measurement, |d6, d8| {
            for i in 0..N {
                below[0][i] += usize::from(d6[i] * d6[i] <= thresholds[0][i]);
                below[1][i] += usize::from(d8[i] * d8[i] <= thresholds[1][i]);
            }
        });
        for q in 0..2 {
            for i in 0..N {
                if below[q][i] >= half {
                    hi[q][i] = mid[q][i];
                } else {
                    lo[q][i] = mid[q][i];
                }
            }
        }
    }
    let median6 = SVector::<f64, N>::from_fn(|i, _| f64::from_bits(hi[0][i]));
    let median8 = SVector::<f64, N>::from_fn(|i, _| f64::from_bits(hi[1][i]));
    let (s6, s8) = (median6.sum(), median8.sum());
    if s8.partial_cmp(&(NOISE_RATIO * s6)) != Some(core::cmp::Ordering::Greater) {
        return None;
    }
    let sigma = median6.map(|m| libm::sqrt(m / (924.0 * MEDIAN_CHI2_1)));
    // Rounding is white too: below this floor the samples are exact for
    // every tolerance a learner uses.
    (sigma.max() > NOISE_FLOOR).then_some(sigma)
}

/// The χ² test of the terminal error `e` against the noise level `sigma`
/// (components with zero noise are left out).
pub fn terminal_test<const N: usize>(e: &SVector<f64, N>, sigma: &SVector<f64, N>) -> NoiseTest {
    let mut chi2 = 0.0;
    let mut dof = 0;
    for i in 0..N {
        if sigma[i] > 0.0 {
            let z = e[i] / sigma[i];
            chi2 += z * z;
            dof += 1;
        }
    }
    let threshold = chi2_quantile_99(dof);
    NoiseTest {
        sigma: sigma.max(),
        chi2,
        threshold,
        dof,
        passed: dof > 0 && chi2 <= threshold,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::plant::SplitMix64;
    use crate::schedule::Schedule;
    use crate::trajectory::Plan;

    fn sampled(noise: f64, seed: u64) -> (Plan<1, 4>, Measurement<2, 1024>) {
        let schedule = Schedule::<4>::from_signed(&[2.0, -3.0]).unwrap();
        let plan = Plan::new(&schedule).unwrap();
        let mut rng = SplitMix64::new(seed);
        let mut m = Measurement::new();
        for k in 0..=500 {
            let t = k as f64 * 0.01;
            let x = nalgebra::Vector2::new(libm::sin(t), libm::cos(2.0 * t));
            let n = nalgebra::Vector2::new(rng.next_gaussian(), rng.next_gaussian()) * noise;
            m.push(t, &(x + n)).unwrap();
        }
        (plan, m)
    }

    #[test]
    fn the_noise_level_is_recovered_and_a_smooth_trajectory_has_none() {
        assert_eq!(noise_level(&sampled(0.0, 1).0, &sampled(0.0, 1).1), None);
        for sigma in [1e-6, 1e-4, 1e-2] {
            let (plan, m) = sampled(sigma, 7);
            let s = noise_level(&plan, &m).expect("noise-dominated");
            for i in 0..2 {
                assert!((s[i] / sigma - 1.0).abs() < 0.15, "{} vs {sigma}", s[i]);
            }
        }
    }

    #[test]
    fn a_fast_stretch_of_the_trajectory_does_not_hide_the_noise() {
        // 0.4 s of the 5 s oscillate at 100 rad/s: there h⁶ x⁽⁶⁾ ≈ 1e-2, far
        // above the noise's sixth difference (3e-4), and it would dominate
        // a mean over the windows.
        let schedule = Schedule::<4>::from_signed(&[5.0]).unwrap();
        let plan: Plan<1, 4> = Plan::new(&schedule).unwrap();
        let mut rng = SplitMix64::new(11);
        let sigma = 1e-5;
        let mut m = Measurement::<2, 1024>::new();
        for k in 0..=500 {
            let t = k as f64 * 0.01;
            let fast = if (1.0..1.4).contains(&t) {
                1e-2 * libm::sin(100.0 * t)
            } else {
                0.0
            };
            let x = nalgebra::Vector2::new(libm::sin(t) + fast, libm::cos(t) - fast);
            let n = nalgebra::Vector2::new(rng.next_gaussian(), rng.next_gaussian()) * sigma;
            m.push(t, &(x + n)).unwrap();
        }
        let s = noise_level(&plan, &m).expect("noise-dominated");
        // A tenth of the windows overlap the fast stretch: the median then
        // sits at the noise's 56th percentile (σ̂ ≈ 1.14 σ), give or take
        // the median's sampling error (about 10 % here).
        for i in 0..2 {
            assert!(
                (0.85..1.45).contains(&(s[i] / sigma)),
                "{} vs {sigma}",
                s[i]
            );
        }
    }

    #[test]
    fn the_chi2_quantile_matches_tables_and_the_stop_needs_consecutive_passes() {
        // Tabulated 99 % points: 2 → 9.210, 4 → 13.277, 8 → 20.090.
        for (dof, q) in [(2, 9.210), (4, 13.277), (8, 20.090)] {
            assert!((chi2_quantile_99(dof) / q - 1.0).abs() < 0.01, "{dof}");
        }
        let sigma = nalgebra::Vector2::new(1e-3, 1e-3);
        let pass = terminal_test(&nalgebra::Vector2::new(1e-3, -1e-3), &sigma);
        let fail = terminal_test(&nalgebra::Vector2::new(1e-2, 0.0), &sigma);
        assert!(pass.passed && !fail.passed);
        let mut record = NoiseRecord::default();
        let mut stops = [false; 5];
        for (i, t) in [&pass, &pass, &fail, &pass, &pass].iter().enumerate() {
            let (next, stop) = record.after(Some(t), 1.0);
            record = next;
            stops[i] = stop;
        }
        assert_eq!(stops, [false; 5]);
        assert!(record.after(Some(&pass), 1.0).1);
    }

    #[test]
    fn a_steady_drift_is_told_from_noise() {
        let mut rng = SplitMix64::new(3);
        let (mut drifting, mut steady) = (NoiseRecord::default(), NoiseRecord::default());
        for k in 0..DRIFT_WINDOW + 1 {
            let noise = 1e-4 * rng.next_gaussian();
            drifting = drifting.after(None, 7.8 - 1e-3 * k as f64 + noise).0;
            steady = steady.after(None, 7.5 + noise).0;
            // Not judged before the window is full.
            assert!(k == DRIFT_WINDOW || !steady.drift_is_noise(1e-7));
        }
        assert!(steady.drift_is_noise(1e-7));
        assert!(!drifting.drift_is_noise(1e-7));
    }
}
