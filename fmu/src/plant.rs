//! The generic plant FMU: every registry model
//! ([`mintime_core::registry::MODELS`]) from one binary.
//!
//! The variables of a model's plant FMU come from its registry entry
//! ([`crate::tables`]): `time` (value reference 0); the parameter table
//! (names, units, descriptions, nominal start values); the input(s) `u`
//! (or `u1`, `u2`, …), saturated at the model's input bounds like the
//! actuator; the state outputs named after the registry's states. The
//! state starts at the task's initial state `x0` (for the acrobot straight
//! down at rest; for the integrators the `x0_…`/`p…`/`v…` task parameters).
//! Which model an instance is comes from the GUID it is instantiated with
//! (one per model, see [`crate::model::ModelInfo::guid`]).
//!
//! Each `fmi2DoStep` integrates the registry model (through
//! [`mintime_core::registry::visit`], at the model's own dimensions) with
//! the core's [`Integrator`] at `rtol = atol = 1e-12`
//! ([`plant_tolerances`], the simulated plant's), landing exactly on the
//! communication point; any step size is accepted
//! (`canHandleVariableCommunicationStepSize`), so a master that steps to the
//! switching instants applies the input change exactly there. The step
//! size control carries its step from one communication step to the next,
//! as the simulated plant's integrator does over a whole trial, so a
//! master that steps to the simulated plant's instants (the learner FMU's
//! `next_sample_time`/`next_switch_time`) reproduces its trajectory to the
//! bit. That carried step is part of the FMU state with the variables: it
//! can be copied and serialized (`canGetAndSetFMUstate`,
//! `canSerializeFMUstate`), and a restored state continues bit for bit. A
//! new trial (`fmi2Reset`, then initialization) starts it afresh.

use mintime_core::integrate::{Integrator, Sensitivity, Tolerances};
use mintime_core::learn::Identifiable;
use mintime_core::registry::{self, AnyModel, Visitor, MODELS};
use nalgebra::{SMatrix, SVector};

use crate::model::{DefaultExperiment, Log, Model, ModelInfo, Outcome};
use crate::tables;
use crate::variables::{Table, Value, Values, Variability};

/// The simulated plant's integrator tolerances.
pub fn plant_tolerances() -> Tolerances {
    Tolerances {
        rtol: 1e-12,
        atol: 1e-12,
        ..Tolerances::default()
    }
}

/// Where a model's variables are in its plant FMU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// The first parameter (table order); `time` is 0.
    pub params: u32,
    /// Number of parameters.
    pub n_params: usize,
    /// The first input.
    pub inputs: u32,
    /// Number of inputs.
    pub n_inputs: usize,
    /// The first state output.
    pub states: u32,
    /// Number of states.
    pub n_states: usize,
}

/// The plant FMU's variable table of `model`, and where its variables are.
pub fn table(model: &dyn AnyModel) -> (Table, Layout) {
    let mut t = Table::new();
    t.time();
    let params = tables::add_parameters(&mut t, model, "");
    let inputs = t.variables().len() as u32;
    for (name, (unit, bound)) in tables::input_names(model)
        .into_iter()
        .zip(tables::input_units(model))
    {
        let bound = bound.unwrap_or("the model's input bound");
        t.input(name, 0.0, unit, format!("Input (saturated at +-{bound})"));
    }
    let states = t.variables().len() as u32;
    for s in tables::states(model) {
        t.output(
            s.name,
            Variability::Continuous,
            Value::Real(0.0),
            s.unit,
            false,
            format!("State {}", s.registry),
        );
    }
    let layout = Layout {
        params,
        n_params: model.parameters().len(),
        inputs,
        n_inputs: model.inputs(),
        states,
        n_states: model.states().len(),
    };
    (t, layout)
}

/// The plant FMU of `model`.
pub fn info(model: &'static dyn AnyModel) -> ModelInfo {
    let (table, _) = table(model);
    let stop = model
        .values_with(&[])
        .and_then(|v| model.guess(&v))
        .map_or(10.0, |g| g.tf());
    ModelInfo {
        identifier: tables::plant_identifier(model),
        description: format!(
            "mintime registry model {}: {}",
            model.name(),
            model.summary()
        ),
        model: Some(model),
        model_file: None,
        table,
        can_get_and_set_state: true,
        can_serialize_state: true,
        has_events: false,
        experiment: DefaultExperiment {
            start: 0.0,
            stop,
            step: 0.01,
        },
    }
}

/// Reads `n` consecutive Reals from `first`.
pub fn reals(values: &Values, first: u32, n: usize) -> Vec<f64> {
    (0..n).map(|i| values.real(first + i as u32)).collect()
}

/// One step of the plant: `x` advanced over `h` with the input `u` held,
/// the integrator starting with the step `carried`.
struct Advance<'a> {
    x: &'a [f64],
    u: &'a [f64],
    h: f64,
    carried: f64,
}

impl Visitor for Advance<'_> {
    type Out = Result<(Vec<f64>, f64), mintime_core::Error>;

    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        _values: &[f64],
        _entry: &dyn AnyModel,
    ) -> Self::Out
    where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        let u = SVector::<f64, R>::from_column_slice(self.u);
        let mut state = (
            SVector::<f64, N>::from_column_slice(self.x),
            SMatrix::<f64, N, 0>::zeros(),
        );
        let mut rhs =
            |_: f64, x: &SVector<f64, N>, m: &SMatrix<f64, N, 0>| Ok((model.dynamics(x, &u)?, *m));
        let mut integrator = Integrator::new(plant_tolerances(), Sensitivity::Variational)?;
        integrator.resume(self.carried)?;
        integrator.integrate(&mut rhs, &mut state, 0.0, self.h)?;
        Ok((state.0.as_slice().to_vec(), integrator.carried_step()))
    }
}

/// `x` advanced over `h` by `model` with `values`, the input `u` held: the
/// core's integrator at [`plant_tolerances`], starting with the step
/// `carried` (0: chosen afresh), as every `fmi2DoStep`. Returns the state
/// and the step the next piece starts with.
pub fn advance(
    model: &dyn AnyModel,
    values: &[f64],
    x: &[f64],
    u: &[f64],
    h: f64,
    carried: f64,
) -> Result<(Vec<f64>, f64), String> {
    if x.len() != model.states().len() || u.len() != model.inputs() {
        return Err("wrong number of states or inputs".into());
    }
    registry::visit(model, values, Advance { x, u, h, carried })
        .and_then(|r| r)
        .map_err(|e| format!("integrating the {} over {h} s: {e}", model.name()))
}

/// The plant.
#[derive(Clone)]
pub struct PlantFmu {
    model: &'static dyn AnyModel,
    layout: Layout,
    values: Vec<f64>,
    bounds: (Vec<f64>, Vec<f64>),
    /// The integrator's step carried to the next `fmi2DoStep` (0 at a
    /// trial's start).
    carried_step: f64,
}

fn registry_model(info: &ModelInfo) -> Result<&'static dyn AnyModel, String> {
    info.model
        .ok_or_else(|| format!("{} is not a registry model's FMU", info.identifier))
}

impl PlantFmu {
    fn build(info: &ModelInfo, values: &Values) -> Result<Self, String> {
        let model = registry_model(info)?;
        let (_, layout) = table(model);
        let params = reals(values, layout.params, layout.n_params);
        tables::check_values(model, &params)?;
        let (lo, hi) = model
            .input_bounds(&params)
            .map_err(|e| format!("input bounds: {e}"))?;
        Ok(Self {
            model,
            layout,
            values: params,
            bounds: (lo.to_vec(), hi.to_vec()),
            carried_step: 0.0,
        })
    }

    /// The registry model.
    pub fn model(&self) -> &'static dyn AnyModel {
        self.model
    }
}

impl Model for PlantFmu {
    /// The acrobot's (`Acrobot.fmu`).
    fn info() -> ModelInfo {
        info(registry::find("acrobot").unwrap_or(MODELS[0]))
    }

    /// One per registry model, in registry order.
    fn variants() -> Vec<ModelInfo> {
        MODELS.iter().map(|m| info(*m)).collect()
    }

    /// The model file's plant (`<Model>`).
    fn variants_of(model: &'static dyn AnyModel) -> Vec<ModelInfo> {
        vec![info(model)]
    }

    fn initialize(
        info: &ModelInfo,
        values: &mut Values,
        _start_time: f64,
        log: &Log,
    ) -> Result<Self, String> {
        let fmu = Self::build(info, values)?;
        let (x0, _) = fmu
            .model
            .task(&fmu.values)
            .map_err(|e| format!("task: {e}"))?;
        values.set_reals(fmu.layout.states, &x0);
        log.event(&format!(
            "{} plant initialized with {:?}",
            fmu.model.name(),
            fmu.values
        ));
        Ok(fmu)
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        _t: f64,
        h: f64,
        _log: &Log,
    ) -> Result<Outcome, String> {
        let l = self.layout;
        let mut u = reals(values, l.inputs, l.n_inputs);
        let names = tables::input_names(self.model);
        for (j, v) in u.iter_mut().enumerate() {
            if !v.is_finite() {
                return Err(format!("input {} = {v} is not finite", names[j]));
            }
            *v = v.clamp(self.bounds.0[j], self.bounds.1[j]);
        }
        let x = reals(values, l.states, l.n_states);
        let (x, carried) = advance(self.model, &self.values, &x, &u, h, self.carried_step)?;
        values.set_reals(l.states, &x);
        self.carried_step = carried;
        Ok(Outcome::Ok)
    }

    /// The carried step (8 bytes, little endian); the rest is in `values`.
    fn serialize(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.carried_step.to_bits().to_le_bytes());
    }

    fn deserialize(
        info: &ModelInfo,
        values: &Values,
        _start_time: f64,
        bytes: &[u8],
    ) -> Result<Self, String> {
        let wrong_size = || {
            format!(
                "the plant's part of the serialized state has {} bytes, not 8 (the carried step)",
                bytes.len()
            )
        };
        let mut r = crate::instance::Reader::new(bytes);
        let carried_step = f64::from_bits(r.u64().map_err(|_| wrong_size())?);
        if !r.done() {
            return Err(wrong_size());
        }
        if !(carried_step.is_finite() && carried_step >= 0.0) {
            return Err(format!(
                "the serialized carried step {carried_step} is not finite and non-negative"
            ));
        }
        // Every value a plant holds (time, states, inputs, parameters) is
        // finite; the parameters are checked again by `build`.
        let table = info.table.variables();
        if let Some((var, v)) = table.iter().zip(&values.0).find_map(|(var, v)| match v {
            Value::Real(x) if !x.is_finite() => Some((var, *x)),
            _ => None,
        }) {
            return Err(format!(
                "the serialized value of {} is {v}: a plant's values are finite",
                var.name
            ));
        }
        Ok(Self {
            carried_step,
            ..Self::build(info, values)?
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::Causality;

    #[test]
    fn every_models_table_follows_the_registry() {
        let variants = PlantFmu::variants();
        assert_eq!(variants.len(), MODELS.len());
        for (model, info) in MODELS.iter().zip(&variants) {
            info.table.check().unwrap();
            let (t, l) = table(*model);
            assert_eq!(t.canonical(), info.table.canonical());
            assert_eq!(t.variables().len(), l.states as usize + l.n_states);
            for (i, p) in model.parameters().iter().enumerate() {
                let v = t.get(l.params + i as u32).unwrap();
                assert_eq!(v.name, p.name);
                assert_eq!(v.start, Value::Real(p.nominal));
                assert_eq!(v.causality, Causality::Parameter);
                assert!(v.unit.is_some() && !v.description.is_empty(), "{}", v.name);
            }
            for j in 0..l.n_inputs {
                let v = t.get(l.inputs + j as u32).unwrap();
                assert_eq!(v.causality, Causality::Input);
                assert!(v.unit.is_some(), "{}", v.name);
            }
            for i in 0..l.n_states {
                let v = t.get(l.states + i as u32).unwrap();
                assert_eq!(v.causality, Causality::Output);
                assert!(v.unit.is_some(), "{}", v.name);
            }
        }
        let guids: std::collections::HashSet<String> = variants.iter().map(|v| v.guid()).collect();
        assert_eq!(guids.len(), variants.len());
        assert_eq!(PlantFmu::info().identifier, "Acrobot");
    }

    /// The FMU's steps, switching at the schedule's instants, land on the
    /// core's simulation of the same schedule (the simulated plant), to the
    /// bit.
    #[test]
    fn stepping_every_model_follows_the_cores_simulation() {
        for model in MODELS {
            let values = model.values_with(&[]).unwrap();
            let (x0, _) = model.task(&values).unwrap();
            let guess = model.guess(&values).unwrap().normalized();
            let mut times = vec![0.0; mintime_core::limits::SAMPLES];
            let mut states = vec![0.0; times.len() * x0.len()];
            let n = model
                .simulate(
                    &values,
                    &x0,
                    &guess,
                    registry::Sampling::new(1e3, 0.0, 1),
                    0,
                    &mut times,
                    &mut states,
                )
                .unwrap();
            let core = &states[(n - 1) * x0.len()..n * x0.len()];
            // Step segment by segment (the union of the inputs' switches).
            let (lo, hi) = model.input_bounds(&values).unwrap();
            let mut cuts: Vec<f64> = (0..model.inputs())
                .flat_map(|j| {
                    let mut t = 0.0;
                    guess
                        .arcs_of(j)
                        .iter()
                        .map(move |a| {
                            t += a.duration;
                            t
                        })
                        .collect::<Vec<_>>()
                })
                .filter(|t| *t < guess.tf())
                .collect();
            cuts.push(guess.tf());
            cuts.sort_by(f64::total_cmp);
            cuts.dedup();
            let mut x = x0.to_vec();
            let (mut t, mut carried) = (0.0, 0.0);
            for &stop in &cuts {
                let mid = 0.5 * (t + stop);
                let u: Vec<f64> = (0..model.inputs())
                    .map(|j| guess.level_at(j, mid).unwrap().pick(lo[j], hi[j]))
                    .collect();
                (x, carried) = advance(*model, &values, &x, &u, stop - t, carried).unwrap();
                t = stop;
            }
            // The carried step makes the pieces the core's one integration.
            assert_eq!(x, core, "{}", model.name());
        }
    }
}
