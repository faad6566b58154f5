//! The identification steps its windows in lanes ([`Identifiable::batched`]):
//! for a compiled model, its tape runs at four points at once. Each lane's
//! arithmetic is that of its window alone, so the identified parameters
//! and cost are the bits of the one-window-at-a-time evaluation.

use mintime_core::learn::identify::{identify, IdentifySettings};
use mintime_core::learn::{Identifiable, Measurement, Plant, SimulatedPlant};
use mintime_core::registry::{self, AnyModel, Visitor};
use mintime_core::{ControlAffine, Error, Schedule};
use nalgebra::{SMatrix, SVector};

mod common;

/// A model evaluated one point at a time: `batched` left at its default.
#[derive(Clone)]
struct OneAtATime<M>(M);

impl<M: ControlAffine<f64, N, R>, const N: usize, const R: usize> ControlAffine<f64, N, R>
    for OneAtATime<M>
{
    fn drift(&self, x: &SVector<f64, N>) -> Result<SVector<f64, N>, Error> {
        self.0.drift(x)
    }
    fn input_matrix(&self, x: &SVector<f64, N>) -> Result<SMatrix<f64, N, R>, Error> {
        self.0.input_matrix(x)
    }
    fn jacobian(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
    ) -> Result<SMatrix<f64, N, N>, Error> {
        self.0.jacobian(x, u)
    }
    fn input_bounds(&self) -> (SVector<f64, R>, SVector<f64, R>) {
        self.0.input_bounds()
    }
    fn dynamics(&self, x: &SVector<f64, N>, u: &SVector<f64, R>) -> Result<SVector<f64, N>, Error> {
        self.0.dynamics(x, u)
    }
}

impl<M: Identifiable<N, R, P>, const N: usize, const R: usize, const P: usize> Identifiable<N, R, P>
    for OneAtATime<M>
{
    fn parameters(&self) -> [f64; P] {
        self.0.parameters()
    }
    fn with_parameters(&self, theta: &[f64; P]) -> Result<Self, Error> {
        self.0.with_parameters(theta).map(OneAtATime)
    }
    fn identified(&self) -> usize {
        self.0.identified()
    }
    fn parameter_sensitivity_into(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
        jx: &mut SMatrix<f64, N, N>,
        jp: &mut SMatrix<f64, N, P>,
    ) -> Option<Result<SVector<f64, N>, Error>> {
        self.0.parameter_sensitivity_into(x, u, jx, jp)
    }
    #[allow(clippy::type_complexity)]
    fn parameter_sensitivity(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, R>,
    ) -> Option<Result<(SVector<f64, N>, SMatrix<f64, N, N>, SMatrix<f64, N, P>), Error>> {
        self.0.parameter_sensitivity(x, u)
    }
}

/// Identifies, in lanes and one at a time, from a trial of the file's
/// guess on its own nominal model, starting 10 % off; returns how many
/// parameters moved.
struct Compare;

impl Visitor for Compare {
    type Out = usize;
    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        values: &[f64],
        entry: &dyn AnyModel,
    ) -> usize
    where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        let name = entry.name();
        let (x0, _) = entry.task(values).unwrap();
        let x0 = SVector::<f64, N>::from_column_slice(&x0);
        let guess: Schedule<32> = entry.guess(values).unwrap();
        let mut plant = SimulatedPlant::<_, N, R>::new(model.clone(), x0, 0.01, 0.0, 1).unwrap();
        let mut measurement = Box::new(Measurement::<N, 4096>::new());
        plant.run(0, &guess, &mut measurement).unwrap();
        let mut theta = model.parameters();
        for t in theta.iter_mut().take(model.identified()) {
            *t *= 1.1;
        }
        let start = model.with_parameters(&theta).unwrap();
        let settings = IdentifySettings::default();
        let lanes = identify(&start, &guess, &measurement, &settings);
        let single = identify(&OneAtATime(start), &guess, &measurement, &settings);
        let (lanes, single) = (lanes.unwrap(), single.unwrap());
        let (lanes_cost, single_cost) = (lanes.cost, single.cost);
        let (lanes, single) = (lanes.theta, single.theta);
        assert_eq!(lanes_cost.to_bits(), single_cost.to_bits(), "{name}: cost");
        for p in 0..P {
            assert_eq!(lanes[p].to_bits(), single[p].to_bits(), "{name}: θ{p}");
        }
        (0..P).filter(|&p| lanes[p] != theta[p]).count()
    }
}

#[test]
fn identification_in_lanes_gives_the_bits_of_one_window_at_a_time() {
    let files = common::shipped();
    for (path, model) in &files {
        let values = model.values_with(&[]).unwrap();
        let moved = registry::visit(*model, &values, Compare).unwrap();
        assert!(
            moved > 0,
            "{}: the identification did not move",
            path.display()
        );
    }
    assert!(files.len() >= 11, "{} files", files.len());
}
