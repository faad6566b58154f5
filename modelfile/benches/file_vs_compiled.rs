//! The acrobot from its model file (`models/acrobot.toml`, compiled to the
//! core's tape) against the compiled-in acrobot, side by side: the default
//! cold solve on the paper's plant (`m1 = m2 = 1.4`, the paper's guess),
//! and one update of the exact learner (identification and re-solve) after
//! the guess ran on that plant. Both go through the registry's `visit`, so
//! the only difference is the model.
//!
//! `cargo bench -p mintime-modelfile --bench file_vs_compiled`

// `criterion_group!` defines an undocumented public function.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use mintime_core::learn::{
    exact::ExactLearner, Identifiable, LearnSettings, Learner, Measurement, Plant, SimulatedPlant,
};
use mintime_core::registry::{self, AnyModel, Visitor};
use mintime_core::solver::{solve, Problem, Settings, Status};
use mintime_core::Schedule;
use nalgebra::SVector;

/// Benchmarks `label` at the model's own type and dimensions.
struct Bench<'a> {
    criterion: &'a mut Criterion,
    label: &'static str,
    /// The model's nominal values (the exact learner's model).
    nominal: Vec<f64>,
}

impl Visitor for Bench<'_> {
    type Out = ();
    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        plant: M,
        _values: &[f64],
        entry: &dyn AnyModel,
    ) where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        let (x0, xf) = entry.task(&self.nominal).expect("the task");
        let (x0, xf) = (
            SVector::<f64, N>::from_column_slice(&x0),
            SVector::<f64, N>::from_column_slice(&xf),
        );
        let guess: Schedule<32> = entry.guess(&self.nominal).expect("the guess");
        let problem = Problem {
            model: &plant,
            x0,
            xf,
        };
        let mut group = self.criterion.benchmark_group("acrobot_file_vs_compiled");
        group.bench_function(format!("default_cold_solve/{}", self.label), |b| {
            b.iter(|| {
                let sol = solve::<_, N, R, 32>(
                    black_box(&problem),
                    black_box(&guess),
                    &Settings::default(),
                )
                .expect("solves");
                debug_assert_eq!(sol.status, Status::Converged);
                sol
            })
        });
        // The learner's model: the nominal acrobot, built by the same visit.
        let model: M = registry::visit(entry, &self.nominal, Take::<M>(Default::default()))
            .expect("the nominal model")
            .expect("the same type");
        let mut sim =
            SimulatedPlant::<_, N, R>::new(plant.clone(), x0, 0.01, 0.0, 1).expect("a plant");
        let mut measurement = Box::new(Measurement::<N, 4096>::new());
        sim.run(0, &guess, &mut measurement).expect("runs");
        group.bench_function(format!("exact_learner_update/{}", self.label), |b| {
            b.iter(|| {
                let learner =
                    ExactLearner::<_, N, R, P>::new(&model, x0, xf, LearnSettings::default())
                        .expect("a learner");
                let mut state = learner.start(&guess).expect("a valid guess");
                learner
                    .record(&mut state, black_box(&measurement))
                    .expect("updates")
            })
        });
        group.finish();
    }
}

/// The model a visit builds, when it is an `M`.
struct Take<M>(std::marker::PhantomData<M>);

impl<T: 'static> Visitor for Take<T> {
    type Out = Option<T>;
    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        _values: &[f64],
        _entry: &dyn AnyModel,
    ) -> Option<T>
    where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        (Box::new(model) as Box<dyn std::any::Any>)
            .downcast::<T>()
            .ok()
            .map(|b| *b)
    }
}

fn side_by_side(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/acrobot.toml");
    let file = mintime_modelfile::load(std::path::Path::new(path)).expect("models/acrobot.toml");
    let compiled = registry::find("acrobot").expect("the built-in acrobot");
    for (label, model) in [("compiled", compiled), ("file", file as &dyn AnyModel)] {
        let nominal = model.values_with(&[]).expect("nominal values").to_vec();
        let plant = model
            .values_with(&[("m1", 1.4), ("m2", 1.4)])
            .expect("the paper's plant");
        registry::visit(
            model,
            &plant,
            Bench {
                criterion: c,
                label,
                nominal: nominal.clone(),
            },
        )
        .expect("visits");
    }
}

criterion_group!(benches, side_by_side);
criterion_main!(benches);
