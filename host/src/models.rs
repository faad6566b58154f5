//! The command line's models: the core's registry
//! ([`mintime_core::registry::MODELS`]) by name, with `--param` changes,
//! and the one way to run generic code on the chosen model at its own
//! dimensions ([`visit`]).
//!
//! `mintime models` lists every model with its parameters, units and
//! defaults; the acrobot's defaults are the paper's *nominal* parameters
//! (`m1 = m2 = 1`), and the paper's actual plant is `--param m1=1.4
//! --param m2=1.4`.

use mintime_core::learn::Identifiable;
use mintime_core::registry::{self, AnyModel, Values, Visitor};
use mintime_core::{ControlAffine, Schedule};
use nalgebra::SVector;

use crate::error::CliError;

/// One `--param NAME=VALUE`.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// The parameter's name.
    pub name: String,
    /// Its value (finite).
    pub value: f64,
}

/// Signed intervals, one list per input.
pub type SignedLists = Vec<Vec<f64>>;

pub use mintime_core::limits::CAPACITY;

/// The schedule type of the command line.
pub type Sched = Schedule<CAPACITY>;

/// A plant with its boundary states and the parameter values it was built
/// from (every parameter, defaults included, in the model's order).
#[derive(Clone, Debug)]
pub struct Instance<M, const N: usize> {
    /// The plant.
    pub model: M,
    /// `x(0)`.
    pub x0: SVector<f64, N>,
    /// `x(tf)`.
    pub xf: SVector<f64, N>,
    /// `(name, value)` of every parameter.
    pub params: Vec<(&'static str, f64)>,
    /// Input bounds per input, `(u_min, u_max)`.
    pub bounds: Vec<(f64, f64)>,
}

/// A registered model with every parameter's value (defaults and
/// `--param` changes, checked).
#[derive(Clone)]
pub struct Loaded {
    /// The model.
    pub model: &'static dyn AnyModel,
    /// Its parameter values, in table order.
    pub values: Values,
}

impl std::fmt::Debug for Loaded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Loaded")
            .field("model", &self.model.name())
            .field("values", &self.values)
            .finish()
    }
}

impl Loaded {
    /// The model's name.
    pub fn name(&self) -> &'static str {
        self.model.name()
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        self.model.inputs()
    }

    /// `(name, value)` of every parameter.
    pub fn params(&self) -> Vec<(&'static str, f64)> {
        self.model
            .parameters()
            .iter()
            .zip(self.values.iter())
            .map(|(p, v)| (p.name, *v))
            .collect()
    }

    /// The model's default guess for these values (the acrobot's at
    /// `u_max = 3` is the paper's).
    pub fn guess(&self) -> Result<SignedLists, CliError> {
        let guess: Sched = self
            .model
            .guess(&self.values)
            .map_err(CliError::usage("the model's default guess"))?;
        Ok((0..guess.inputs())
            .map(|j| guess.signed(j).collect())
            .collect())
    }
}

/// Generic code on an [`Instance`] of whichever model is loaded.
pub trait InstanceVisitor {
    /// What it gives.
    type Out;
    /// Called with the instance at its dimensions.
    fn visit<M, const N: usize, const R: usize>(self, inst: &Instance<M, N>) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Clone + 'static;
}

/// An [`InstanceVisitor`] as the registry's [`Visitor`], with the task of
/// the checked values.
struct Adapter<V> {
    visitor: V,
    task: (registry::State, registry::State),
}

impl<V: InstanceVisitor> Visitor for Adapter<V> {
    type Out = V::Out;

    fn visit<M, const N: usize, const R: usize, const P: usize>(
        self,
        model: M,
        values: &[f64],
        entry: &dyn AnyModel,
    ) -> V::Out
    where
        M: Identifiable<N, R, P> + Clone + 'static,
    {
        let (x0, xf) = self.task;
        let (lo, hi) = ControlAffine::<f64, N, R>::input_bounds(&model);
        let inst = Instance {
            model,
            x0: SVector::from_column_slice(&x0),
            xf: SVector::from_column_slice(&xf),
            params: entry
                .parameters()
                .iter()
                .zip(values)
                .map(|(p, v)| (p.name, *v))
                .collect(),
            bounds: (0..R).map(|j| (lo[j], hi[j])).collect(),
        };
        self.visitor.visit::<M, N, R>(&inst)
    }
}

/// Runs `visitor` on the loaded model's instance.
pub fn visit<V: InstanceVisitor>(loaded: &Loaded, visitor: V) -> Result<V::Out, CliError> {
    let task = loaded
        .model
        .task(&loaded.values)
        .map_err(CliError::usage("--param"))?;
    registry::visit(loaded.model, &loaded.values, Adapter { visitor, task })
        .map_err(CliError::usage("--param"))
}

/// Refuses a parameter given twice to `flag`.
pub fn refuse_repeats(flag: &str, params: &[Param]) -> Result<(), CliError> {
    for (i, p) in params.iter().enumerate() {
        if let Some(q) = params[..i].iter().find(|q| q.name == p.name) {
            return Err(CliError::Usage(format!(
                "{flag} {} is given twice ({} and {}); give each parameter once",
                p.name, q.value, p.value
            )));
        }
    }
    Ok(())
}

/// `base` (values in `model`'s table order) with `flag`'s changes: each
/// name known and given once, each value within the table's bounds, the
/// whole set checked by the model at the end (so the order of the changes
/// does not matter).
pub fn with_changes(
    model: &dyn AnyModel,
    base: &[f64],
    changes: &[Param],
    flag: &'static str,
) -> Result<Values, CliError> {
    refuse_repeats(flag, changes)?;
    let table = model.parameters();
    let mut values = Values::new();
    for v in base {
        values
            .push(*v)
            .map_err(|_| CliError::Usage(format!("{flag}: too many parameter values")))?;
    }
    for p in changes {
        let k = table.iter().position(|q| q.name == p.name).ok_or_else(|| {
            CliError::Usage(format!(
                "{}unknown parameter '{}' for model {} (expected one of: {})",
                // `--param` is the only flag of its commands that takes one.
                if flag == "--param" {
                    String::new()
                } else {
                    format!("{flag}: ")
                },
                p.name,
                model.name(),
                table.iter().map(|q| q.name).collect::<Vec<_>>().join(", ")
            ))
        })?;
        let q = &table[k];
        if !q.admits(p.value) {
            let number = |v: f64| {
                if v != 0.0 && !(1e-3..1e4).contains(&v.abs()) {
                    format!("{v:e}")
                } else {
                    format!("{v}")
                }
            };
            return Err(CliError::Usage(format!(
                "{flag} {}={}: {} must be {} {} and at most {} ({})",
                p.name,
                p.value,
                q.description,
                if q.lower_open { "above" } else { "at least" },
                number(q.lower),
                number(q.upper),
                q.unit
            )));
        }
        values[k] = p.value;
    }
    model.check(&values).map_err(CliError::usage(flag))?;
    Ok(values)
}

/// A model file an experiment was defined with: its path and the content
/// hash of the text it was compiled from.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct FileRef {
    /// The path as given.
    pub path: String,
    /// [`mintime_modelfile::content_hash`] of its text, in hex.
    pub hash: String,
}

/// Loads a model file (a usage error, exit 2, names its file, line and
/// column), and the reference a state file records.
pub fn load_file(path: &std::path::Path) -> Result<(&'static dyn AnyModel, FileRef), CliError> {
    let usage = |e: mintime_modelfile::Error| CliError::Usage(e.to_string());
    let text = mintime_modelfile::read(path).map_err(usage)?;
    let entry = mintime_modelfile::from_text(&text, &path.display().to_string()).map_err(usage)?;
    Ok((
        entry,
        FileRef {
            path: path.display().to_string(),
            hash: format!("{:016x}", mintime_modelfile::content_hash(&text)),
        },
    ))
}

/// The model `--model NAME` or `--model-file PATH` names.
pub fn resolve(
    name: &str,
    file: Option<&std::path::Path>,
) -> Result<&'static dyn AnyModel, CliError> {
    match file {
        Some(path) => Ok(load_file(path)?.0),
        None => {
            registry::find(name).ok_or_else(|| CliError::Usage(format!("unknown model '{name}'")))
        }
    }
}

/// Builds the registered model `name` with `params` changed.
pub fn load(name: &str, params: &[Param]) -> Result<Loaded, CliError> {
    load_model(resolve(name, None)?, params)
}

/// Builds `model` with `params` changed.
pub fn load_model(model: &'static dyn AnyModel, params: &[Param]) -> Result<Loaded, CliError> {
    let nominal = model
        .values_with(&[])
        .map_err(CliError::core("the model's nominal values"))?;
    Ok(Loaded {
        model,
        values: with_changes(model, &nominal, params, "--param")?,
    })
}

/// Builds a capacity-[`CAPACITY`] schedule from one signed list per input,
/// after checking the number of lists against the model.
pub fn schedule(
    loaded: &Loaded,
    lists: &SignedLists,
    what: &'static str,
) -> Result<Sched, CliError> {
    let inputs = loaded.inputs();
    if lists.len() != inputs {
        return Err(CliError::Usage(format!(
            "model {} has {inputs} input{}: give {} (got {})",
            loaded.name(),
            if inputs == 1 { "" } else { "s" },
            if inputs == 1 {
                "one comma-separated list".to_string()
            } else {
                format!("{inputs} comma-separated lists separated by ';'")
            },
            lists.len()
        )));
    }
    let refs: Vec<&[f64]> = lists.iter().map(Vec::as_slice).collect();
    Sched::from_signed_inputs(&refs).map_err(CliError::usage(what))
}

/// [`schedule`] for a schedule that runs as given (`simulate`, `verify`,
/// `plot`): every input must end at the same `tf`, since an input whose
/// list ends early would otherwise run at its upper bound to `tf`. (A
/// solver's initial guess may end unevenly: the search reshapes it.)
pub fn schedule_to_run(
    loaded: &Loaded,
    lists: &SignedLists,
    what: &'static str,
) -> Result<Sched, CliError> {
    let schedule = schedule(loaded, lists, what)?;
    if let Some((j, t)) = schedule.mismatched_end() {
        return Err(CliError::Usage(format!(
            "{what}: input {} lasts {} s, input 1 lasts {} s: every input must end at the same tf",
            j + 1,
            crate::output::compact(t),
            crate::output::compact(schedule.tf())
        )));
    }
    Ok(schedule)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load_with(model: &str, params: &[(&str, f64)]) -> Result<Loaded, CliError> {
        let params: Vec<Param> = params
            .iter()
            .map(|&(n, v)| Param {
                name: n.into(),
                value: v,
            })
            .collect();
        load(model, &params)
    }

    #[test]
    fn acrobot_overrides_do_not_depend_on_order() {
        // i2 = 0 alone (lc2 = 0) is singular; with lc2 = 0.5 it is not.
        for order in [[("i2", 0.0), ("lc2", 0.5)], [("lc2", 0.5), ("i2", 0.0)]] {
            let a = load_with("acrobot", &order).unwrap();
            assert_eq!(a.model.value(&a.values, "i2"), Some(0.0));
            assert_eq!(a.model.value(&a.values, "lc2"), Some(0.5));
        }
        assert!(load_with("acrobot", &[("i2", 0.0), ("lc2", 0.0)]).is_err());
        assert!(matches!(
            load_with("acrobot", &[("bogus", 1.0)]),
            Err(CliError::Usage(_))
        ));
    }

    #[test]
    fn a_repeated_parameter_is_refused_and_defaults_are_listed() {
        assert!(matches!(
            load_with("double-integrator", &[("x0_1", 2.0), ("x0_1", 3.0)]),
            Err(CliError::Usage(m)) if m.contains("given twice")
        ));
        let d = load_with("double-integrator", &[("x0_1", 3.0)]).unwrap();
        assert_eq!(
            d.params(),
            vec![("b", 1.0), ("u_max", 1.0), ("x0_1", 3.0), ("x0_2", 0.0)]
        );
    }
}
