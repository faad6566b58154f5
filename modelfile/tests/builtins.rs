//! The 8 built-in models written as files (`models/*.toml`) against the
//! compiled ones: the same default solve (tf and every interval within
//! 1e-9 s), the same exact learning (trials, tf within 1e-9 %), and the
//! files' exact derivatives against central differences.

use mintime_core::learn::Identifiable;
use mintime_core::registry::{self, AnyModel, Visitor, MODELS};
use nalgebra::SVector;

mod common;
use common::{file, learn, solve};

fn solve_nominal(model: &dyn AnyModel) -> (f64, Vec<Vec<f64>>, bool) {
    solve(model, &model.values_with(&[]).unwrap())
}

#[test]
fn every_builtin_as_a_file_solves_as_the_compiled_one() {
    for builtin in MODELS {
        let loaded = mintime_modelfile::load(&file(builtin.name())).unwrap();
        let (tf_b, lists_b, verified_b) = solve_nominal(*builtin);
        let (tf_f, lists_f, verified_f) = solve_nominal(loaded);
        let name = builtin.name();
        assert!(
            verified_b && verified_f,
            "{name}: verified {verified_b} {verified_f}"
        );
        assert!((tf_b - tf_f).abs() <= 1e-9, "{name}: tf {tf_b} vs {tf_f}");
        assert_eq!(lists_b.len(), lists_f.len(), "{name}");
        for (b, f) in lists_b.iter().zip(&lists_f) {
            assert_eq!(b.len(), f.len(), "{name}: intervals {b:?} vs {f:?}");
            for (x, y) in b.iter().zip(f) {
                assert!((x - y).abs() <= 1e-9, "{name}: intervals {b:?} vs {f:?}");
            }
        }
        println!(
            "{name}: tf {tf_b:.12} (compiled) {tf_f:.12} (file), {} intervals",
            lists_b.iter().map(Vec::len).sum::<usize>()
        );
    }
}

#[test]
fn every_builtin_as_a_file_learns_as_the_compiled_one() {
    for builtin in MODELS {
        let loaded = mintime_modelfile::load(&file(builtin.name())).unwrap();
        let b = learn(*builtin);
        let f = learn(loaded);
        let (trials_b, tf_b, conv_b) = (b.trials, b.tf, b.converged);
        let (trials_f, tf_f, conv_f) = (f.trials, f.tf, f.converged);
        let name = builtin.name();
        println!("{name}: exact learner {trials_b} trials, tf {tf_b:.12} (compiled); {trials_f} trials, tf {tf_f:.12} (file)");
        assert!(conv_b && conv_f, "{name}: converged {conv_b} {conv_f}");
        assert_eq!(trials_b, trials_f, "{name}: trials");
        assert!(
            (tf_b - tf_f).abs() <= 1e-11 * tf_b,
            "{name}: tf {tf_b} vs {tf_f}"
        );
    }
}

/// `∂f/∂x` and `∂f/∂θ` of a compiled file model against central
/// differences of its dynamics.
struct Derivatives;

impl Visitor for Derivatives {
    type Out = ();
    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        _values: &[f64],
        entry: &dyn AnyModel,
    ) where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        let name = entry.name();
        let (lo, hi) = model.input_bounds();
        let theta = model.parameters();
        let mut seed = 7u64;
        let mut unit = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..20 {
            let x = SVector::<f64, N>::from_fn(|_, _| 2.0 * unit() - 1.0);
            let u = SVector::<f64, R>::from_fn(|j, _| lo[j] + (hi[j] - lo[j]) * unit());
            let (f, jac, sens) = model.parameter_sensitivity(&x, &u).unwrap().unwrap();
            assert_eq!(f, model.dynamics(&x, &u).unwrap(), "{name}");
            for c in 0..N {
                let h = 1e-6;
                let (mut xp, mut xm) = (x, x);
                xp[c] += h;
                xm[c] -= h;
                let d = (model.dynamics(&xp, &u).unwrap() - model.dynamics(&xm, &u).unwrap())
                    / (2.0 * h);
                assert!(
                    (d - jac.column(c)).amax() <= 1e-7 * (1.0 + jac.amax()),
                    "{name} ∂f/∂x{c}"
                );
            }
            for p in 0..entry
                .parameters()
                .iter()
                .filter(|p| p.role == mintime_core::family::Role::Physical)
                .count()
            {
                let h = 1e-6 * theta[p].abs().max(1e-3);
                let (mut tp, mut tm) = (theta, theta);
                tp[p] += h;
                tm[p] -= h;
                let Ok(mp) = model.with_parameters(&tp) else {
                    continue;
                };
                let Ok(mm) = model.with_parameters(&tm) else {
                    continue;
                };
                let d = (mp.dynamics(&x, &u).unwrap() - mm.dynamics(&x, &u).unwrap()) / (2.0 * h);
                assert!(
                    (d - sens.column(p)).amax() <= 1e-6 * (1.0 + sens.amax()),
                    "{name} ∂f/∂θ{p}"
                );
            }
        }
    }
}

#[test]
fn every_shipped_file_has_exact_derivatives() {
    let files = common::shipped();
    for (_, model) in &files {
        let values = model.values_with(&[]).unwrap();
        registry::visit(*model, &values, Derivatives).unwrap();
    }
    assert!(files.len() >= 11, "{} files", files.len());
}
