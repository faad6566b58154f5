//! What a model implements to enter the registry: its parameter table
//! ([`Parameter`], [`Role`]) and [`Family`] (the table, the task, the
//! default guess and experiment, and the constructor from the table's
//! values). The catalogue and its type erasure are [`crate::registry`].

use nalgebra::SVector;

use crate::learn::Identifiable;
use crate::schedule::Schedule;
use crate::Error;

/// What a parameter is to the plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Enters the dynamics; a plant may differ from its model in it, and
    /// the exact learner identifies it (directly or through the model's
    /// identifiable combinations, see its [`Identifiable`]).
    Physical,
    /// An input bound: the actuator's limit, known exactly.
    Bound,
    /// Defines the task (a boundary state, a distance), not the plant.
    Task,
}

/// One entry of a model's parameter table.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Parameter {
    /// Name, as `--param NAME=VALUE` takes it.
    pub name: &'static str,
    /// SI unit (`kg`, `m`, `kg m²`, `m/s²`, `N`, `N m`, `1` for none).
    pub unit: &'static str,
    /// One line.
    pub description: &'static str,
    /// The model's nominal value.
    pub nominal: f64,
    /// Smallest accepted value (inclusive, unless `lower_open`).
    pub lower: f64,
    /// Whether `lower` itself is refused (a mass, a bound: positive).
    pub lower_open: bool,
    /// Largest accepted value (inclusive).
    pub upper: f64,
    /// What it is.
    pub role: Role,
}

impl Parameter {
    /// A physical parameter in `(0, 1e6]`, the usual case.
    pub const fn positive(
        name: &'static str,
        unit: &'static str,
        description: &'static str,
        nominal: f64,
    ) -> Self {
        Self {
            name,
            unit,
            description,
            nominal,
            lower: 0.0,
            lower_open: true,
            upper: 1e6,
            role: Role::Physical,
        }
    }

    /// An input bound `|u| ≤ value`, in `(0, 1e6]`.
    pub const fn bound(
        name: &'static str,
        unit: &'static str,
        description: &'static str,
        nominal: f64,
    ) -> Self {
        Self {
            role: Role::Bound,
            ..Self::positive(name, unit, description, nominal)
        }
    }

    /// A task parameter in `[-1e6, 1e6]`.
    pub const fn task(
        name: &'static str,
        unit: &'static str,
        description: &'static str,
        nominal: f64,
    ) -> Self {
        Self {
            lower: -1e6,
            lower_open: false,
            role: Role::Task,
            ..Self::positive(name, unit, description, nominal)
        }
    }

    /// The same entry with other bounds, both inclusive.
    pub const fn within(self, lower: f64, upper: f64) -> Self {
        Self {
            lower,
            lower_open: false,
            upper,
            ..self
        }
    }

    /// Whether `value` is within the bounds.
    pub fn admits(&self, value: f64) -> bool {
        let above = if self.lower_open {
            value > self.lower
        } else {
            value >= self.lower
        };
        above && value <= self.upper
    }
}

/// A built-in model family at its own dimensions: `N` states, `R` inputs,
/// `P` identified parameters.
pub trait Family<const N: usize, const R: usize, const P: usize>:
    Identifiable<N, R, P> + Clone
{
    /// Name on the command line and in every front end (`cart-pole`).
    const NAME: &'static str;
    /// One line: what the model is.
    const SUMMARY: &'static str;
    /// The state components, with units (`x (m)`, `θ (rad)`, …): `N` of
    /// them.
    const STATES: &'static [&'static str];
    /// The parameter table; `values` slices are in this order.
    const PARAMETERS: &'static [Parameter];
    /// The default learning experiment's plant: the parameters in which it
    /// differs from the model, with the plant's values (the acrobot's
    /// masses 40 % heavier, in that spirit).
    const PLANT_MISMATCH: &'static [(&'static str, f64)];

    /// Builds the model from every parameter's value in table order. The
    /// caller has checked the count and each value against its table
    /// bounds; `build` refuses what the bounds cannot express (a singular
    /// mass matrix).
    fn build(values: &[f64]) -> Result<Self, Error>;

    /// `(x0, xf)` of the model's task with these values.
    fn task(values: &[f64]) -> (SVector<f64, N>, SVector<f64, N>);

    /// The default cold-start guess for the task with these values: one
    /// the solver takes to the verified optimum.
    fn guess<const K: usize>(values: &[f64]) -> Result<Schedule<K>, Error>;
}
