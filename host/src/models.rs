//! The model registry: builds a core plant, its boundary states and its
//! parameter list from `--model` and `--param`.
//!
//! | model | states, inputs | parameters (default) | x0 → xf |
//! | --- | --- | --- | --- |
//! | `acrobot` | 4, 1 | `m1 m2 l1 l2 lc1 lc2 i1 i2 g u_max` (nominal) | down → up, at rest |
//! | `double-integrator` | 2, 1 | `u_max` (1), `x0_1` (1), `x0_2` (0) | x0 → 0 |
//! | `harmonic-oscillator` | 2, 1 | `u_max` (1), `x0_1` (1), `x0_2` (0) | x0 → 0 |
//! | `planar-double-integrator` | 4, 2 | `b1` `b2` (1), `p1` `p2` (1), `v1` `v2` (0) | x0 → 0 |
//!
//! The acrobot's defaults are the paper's *nominal* parameters
//! (`m1 = m2 = 1`); the paper's actual plant is `--param m1=1.4 --param
//! m2=1.4`.

use mintime_core::model::Parameters;
use mintime_core::models::{
    acrobot, Acrobot, AcrobotParams, DoubleIntegrator, HarmonicOscillator, PlanarDoubleIntegrator,
};
use mintime_core::Schedule;
use nalgebra::SVector;

use crate::cli::{ModelArgs, ModelName, Param, SignedLists};
use crate::error::CliError;

/// Interval capacity of every schedule the command line builds.
pub const CAPACITY: usize = 32;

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

/// A built plant of any registered model.
#[derive(Clone, Debug)]
pub enum Loaded {
    /// `acrobot`.
    Acrobot(Instance<Acrobot<f64>, 4>),
    /// `double-integrator`.
    DoubleIntegrator(Instance<DoubleIntegrator<f64>, 2>),
    /// `harmonic-oscillator`.
    HarmonicOscillator(Instance<HarmonicOscillator<f64>, 2>),
    /// `planar-double-integrator`.
    PlanarDoubleIntegrator(Instance<PlanarDoubleIntegrator<f64>, 4>),
}

/// Runs a generic function `f::<M, N, R>(instance, args...)` on whichever
/// model is loaded (const generics cannot come from a trait on stable).
#[macro_export]
macro_rules! with_model {
    ($loaded:expr, $f:ident ( $($arg:expr),* $(,)? )) => {
        match $loaded {
            $crate::models::Loaded::Acrobot(m) => $f::<_, 4, 1>(m, $($arg),*),
            $crate::models::Loaded::DoubleIntegrator(m) => $f::<_, 2, 1>(m, $($arg),*),
            $crate::models::Loaded::HarmonicOscillator(m) => $f::<_, 2, 1>(m, $($arg),*),
            $crate::models::Loaded::PlanarDoubleIntegrator(m) => $f::<_, 4, 2>(m, $($arg),*),
        }
    };
}

/// A model's parameter names with their defaults, and its input count.
pub fn describe(name: ModelName) -> (Vec<(&'static str, f64)>, usize) {
    match name {
        ModelName::Acrobot => {
            let p = AcrobotParams::nominal();
            let list = AcrobotParams::NAMES
                .iter()
                .map(|&n| (n, p.get(n).unwrap_or(f64::NAN)))
                .collect();
            (list, 1)
        }
        ModelName::DoubleIntegrator | ModelName::HarmonicOscillator => {
            (vec![("u_max", 1.0), ("x0_1", 1.0), ("x0_2", 0.0)], 1)
        }
        ModelName::PlanarDoubleIntegrator => (
            vec![
                ("b1", 1.0),
                ("b2", 1.0),
                ("p1", 1.0),
                ("p2", 1.0),
                ("v1", 0.0),
                ("v2", 0.0),
            ],
            2,
        ),
    }
}

fn unknown(model: ModelName, name: &str, known: &[(&'static str, f64)]) -> CliError {
    let names: Vec<&str> = known.iter().map(|(n, _)| *n).collect();
    CliError::Usage(format!(
        "unknown parameter '{name}' for model {} (expected one of: {})",
        model.as_str(),
        names.join(", ")
    ))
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

/// The value given for every name, after checking each name exists and
/// is given once.
fn overrides(model: ModelName, params: &[Param]) -> Result<Vec<(&'static str, f64)>, CliError> {
    refuse_repeats("--param", params)?;
    let (known, _) = describe(model);
    let mut out: Vec<(&'static str, f64)> = Vec::new();
    for p in params {
        let name = known
            .iter()
            .map(|(n, _)| *n)
            .find(|n| *n == p.name)
            .ok_or_else(|| unknown(model, &p.name, &known))?;
        match out.iter_mut().find(|(n, _)| *n == name) {
            Some(slot) => slot.1 = p.value,
            None => out.push((name, p.value)),
        }
    }
    Ok(out)
}

/// Applies every override at once ([`Parameters::with_all`] validates the
/// set only at the end, so the order on the command line does not matter).
fn acrobot_params(changes: &[(&'static str, f64)]) -> Result<AcrobotParams, CliError> {
    AcrobotParams::nominal()
        .with_all(changes)
        .map_err(CliError::usage("--param"))
}

/// Builds the model named in `args`.
pub fn load(args: &ModelArgs) -> Result<Loaded, CliError> {
    let changes = overrides(args.model, &args.params)?;
    let (defaults, _) = describe(args.model);
    let value = |name: &str| {
        changes
            .iter()
            .chain(defaults.iter())
            .find(|(n, _)| *n == name)
            .map_or(f64::NAN, |(_, v)| *v)
    };
    let listed = |list: &[(&'static str, f64)]| -> Vec<(&'static str, f64)> {
        list.iter().map(|&(n, _)| (n, value(n))).collect()
    };
    Ok(match args.model {
        ModelName::Acrobot => {
            let p = acrobot_params(&changes)?;
            let model = Acrobot::<f64>::new(p).map_err(CliError::usage("--param"))?;
            let params = AcrobotParams::NAMES
                .iter()
                .map(|&n| (n, p.get(n).unwrap_or(f64::NAN)))
                .collect();
            Loaded::Acrobot(Instance {
                model,
                x0: acrobot::x0(),
                xf: acrobot::xf(),
                params,
                bounds: vec![(-p.u_max, p.u_max)],
            })
        }
        ModelName::DoubleIntegrator => {
            let u_max = value("u_max");
            Loaded::DoubleIntegrator(Instance {
                model: DoubleIntegrator::new(u_max).map_err(CliError::usage("--param"))?,
                x0: SVector::<f64, 2>::new(value("x0_1"), value("x0_2")),
                xf: SVector::zeros(),
                params: listed(&defaults),
                bounds: vec![(-u_max, u_max)],
            })
        }
        ModelName::HarmonicOscillator => {
            let u_max = value("u_max");
            Loaded::HarmonicOscillator(Instance {
                model: HarmonicOscillator::new(u_max).map_err(CliError::usage("--param"))?,
                x0: SVector::<f64, 2>::new(value("x0_1"), value("x0_2")),
                xf: SVector::zeros(),
                params: listed(&defaults),
                bounds: vec![(-u_max, u_max)],
            })
        }
        ModelName::PlanarDoubleIntegrator => {
            let (b1, b2) = (value("b1"), value("b2"));
            Loaded::PlanarDoubleIntegrator(Instance {
                model: PlanarDoubleIntegrator::new(b1, b2).map_err(CliError::usage("--param"))?,
                x0: SVector::<f64, 4>::new(value("p1"), value("v1"), value("p2"), value("v2")),
                xf: SVector::zeros(),
                params: listed(&defaults),
                bounds: vec![(-b1, b1), (-b2, b2)],
            })
        }
    })
}

impl Loaded {
    /// The model's command-line name.
    pub fn name(&self) -> ModelName {
        match self {
            Loaded::Acrobot(_) => ModelName::Acrobot,
            Loaded::DoubleIntegrator(_) => ModelName::DoubleIntegrator,
            Loaded::HarmonicOscillator(_) => ModelName::HarmonicOscillator,
            Loaded::PlanarDoubleIntegrator(_) => ModelName::PlanarDoubleIntegrator,
        }
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        describe(self.name()).1
    }

    /// The paper's initial guess, where the model has one.
    pub fn paper_guess(&self) -> Option<SignedLists> {
        match self {
            Loaded::Acrobot(_) => Some(vec![acrobot::paper_initial_guess().to_vec()]),
            _ => None,
        }
    }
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
            loaded.name().as_str(),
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

#[cfg(test)]
mod tests {
    use super::*;

    fn args(model: ModelName, params: &[(&str, f64)]) -> ModelArgs {
        ModelArgs {
            model,
            params: params
                .iter()
                .map(|&(n, v)| Param {
                    name: n.into(),
                    value: v,
                })
                .collect(),
        }
    }

    #[test]
    fn acrobot_overrides_do_not_depend_on_order() {
        // i2 = 0 alone (lc2 = 0) is singular; with lc2 = 0.5 it is not.
        for order in [[("i2", 0.0), ("lc2", 0.5)], [("lc2", 0.5), ("i2", 0.0)]] {
            let Loaded::Acrobot(a) = load(&args(ModelName::Acrobot, &order)).unwrap() else {
                panic!("not an acrobot")
            };
            assert_eq!(a.model.params().i2, 0.0);
            assert_eq!(a.model.params().lc2, 0.5);
        }
        assert!(load(&args(ModelName::Acrobot, &[("i2", 0.0), ("lc2", 0.0)])).is_err());
        assert!(matches!(
            load(&args(ModelName::Acrobot, &[("bogus", 1.0)])),
            Err(CliError::Usage(_))
        ));
    }

    #[test]
    fn a_repeated_parameter_is_refused_and_defaults_are_listed() {
        assert!(matches!(
            load(&args(
                ModelName::DoubleIntegrator,
                &[("x0_1", 2.0), ("x0_1", 3.0)]
            )),
            Err(CliError::Usage(m)) if m.contains("given twice")
        ));
        let Loaded::DoubleIntegrator(d) =
            load(&args(ModelName::DoubleIntegrator, &[("x0_1", 3.0)])).unwrap()
        else {
            panic!("not a double integrator")
        };
        assert_eq!(d.x0[0], 3.0);
        assert_eq!(d.params, vec![("u_max", 1.0), ("x0_1", 3.0), ("x0_2", 0.0)]);
    }
}
