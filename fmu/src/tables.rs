//! Variable names, units and parameter checks from the core's model
//! registry ([`mintime_core::registry`]): what the generic plant
//! ([`crate::plant`]) and learner ([`crate::learner`]) FMUs declare for a
//! registry model, with no code per model.
//!
//! - FMU names: the registry name in CamelCase (`cart-pole` → `CartPole`)
//!   for the plant, with `Learner` appended for the learner
//!   (`CartPoleLearner`); the acrobot's learner is also packed under its
//!   historical name `BangBangLearner` ([`LEGACY_LEARNER`]).
//! - Parameters: the registry's table, by name, in table order, with its
//!   units ([`fmi_unit`]) and descriptions, nominal values as start values.
//! - Inputs: `u` for one input, `u1`, `u2`, … for more; each one's unit is
//!   that of the model's matching input-bound parameter (role
//!   [`Role::Bound`], in table order).
//! - States: the registry's state names transliterated to ASCII
//!   ([`state_name`]: `θ̇1 (rad/s)` → `dtheta1`, unit `rad/s`); a state
//!   whose name is taken (a parameter of the same name, as the planar double
//!   integrator's initial state `p1`, or one of the learner's own names
//!   such as `theta`) is `state.NAME` instead.

use mintime_core::family::Role;
use mintime_core::registry::AnyModel;

use crate::variables::Table;

/// The acrobot learner's historical FMU name (packed besides
/// `AcrobotLearner`, with the same variables).
pub const LEGACY_LEARNER: (&str, &str) = ("acrobot", "BangBangLearner");

/// Base names the learner FMU uses for its own variables: a state may not
/// be named so (it becomes `state.NAME`).
pub const RESERVED: &[&str] = &[
    "time",
    "u",
    "k_r",
    "k_n",
    "sample_period",
    "terminal_tol",
    "step_tol",
    "schedule",
    "theta",
    "learner",
    "n_intervals",
    "trial",
    "estimates",
    "tf",
    "next_sample_time",
    "next_switch_time",
    "terminal_error",
    "terminal_error_l1",
    "step",
    "next_tf",
    "next_schedule",
    "next_theta",
    "next_n_intervals",
    "next_trial",
    "next_estimates",
    "trial_index",
    "n_samples",
    "status",
    "intervals",
    "trial_done",
    "converged",
    "schedule_capacity",
];

/// `cart-pole` → `CartPole`.
pub fn camel(name: &str) -> String {
    name.split(['-', '_', ' '])
        .filter(|w| !w.is_empty())
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect()
}

/// The plant FMU's `modelIdentifier` of a registry model.
pub fn plant_identifier(model: &dyn AnyModel) -> String {
    camel(model.name())
}

/// The learner FMU's `modelIdentifier` of a registry model.
pub fn learner_identifier(model: &dyn AnyModel) -> String {
    format!("{}Learner", camel(model.name()))
}

/// The FMI unit (one of [`crate::variables::UNITS`]) of a registry unit:
/// `kg m²` → `kg.m2`, `m/s²` → `m/s2`, `N m` → `N.m`, `1` → `1`. An input
/// gain's `m/s² per unit u` is `m/s2` (its input is dimensionless). `None`
/// for a unit the FMUs do not define (a test keeps the registry covered).
pub fn fmi_unit(unit: &str) -> Option<&'static str> {
    Some(match unit.trim() {
        "kg" => "kg",
        "m" => "m",
        "s" => "s",
        "rad" => "rad",
        "rad/s" => "rad/s",
        "m/s" => "m/s",
        "m/s²" | "m/s2" | "m/s² per unit u" => "m/s2",
        "1/s²" | "1/s2" => "1/s2",
        "kg m²" | "kg.m2" => "kg.m2",
        "N m" | "N.m" => "N.m",
        "N" => "N",
        "1" => "1",
        _ => return None,
    })
}

/// A registry state name (`θ̇1 (rad/s)`) as an ASCII variable name and its
/// unit (`dtheta1`, `rad/s`): Greek letters spelled out, a dot above (time
/// derivative) as a leading `d`, anything else not alphanumeric as `_`.
pub fn state_name(state: &str) -> (String, Option<&'static str>) {
    let (name, unit) = match state.rfind(" (") {
        Some(i) if state.ends_with(')') => (&state[..i], Some(&state[i + 2..state.len() - 1])),
        _ => (state, None),
    };
    let mut out = String::new();
    let mut derivative = false;
    for c in name.chars() {
        match c {
            '\u{307}' => derivative = true,
            'ẋ' => {
                derivative = true;
                out.push('x');
            }
            'θ' => out.push_str("theta"),
            'φ' => out.push_str("phi"),
            'ψ' => out.push_str("psi"),
            'α' => out.push_str("alpha"),
            'β' => out.push_str("beta"),
            'ω' => out.push_str("omega"),
            c if c.is_ascii_alphanumeric() || c == '_' => out.push(c),
            _ => out.push('_'),
        }
    }
    if derivative {
        out.insert(0, 'd');
    }
    (out, unit.and_then(fmi_unit))
}

/// One state variable of a model: FMU name, unit, description.
#[derive(Clone, Debug, PartialEq)]
pub struct StateVar {
    /// The variable name (see the module docs).
    pub name: String,
    /// Its unit.
    pub unit: Option<&'static str>,
    /// The registry's state name, for the description.
    pub registry: &'static str,
}

/// The model's state variables, in state order.
pub fn states(model: &dyn AnyModel) -> Vec<StateVar> {
    model
        .states()
        .iter()
        .map(|s| {
            let (name, unit) = state_name(s);
            let taken = model.parameters().iter().any(|p| p.name == name)
                || RESERVED.contains(&name.as_str())
                || input_names(model).contains(&name);
            StateVar {
                name: if taken { format!("state.{name}") } else { name },
                unit,
                registry: s,
            }
        })
        .collect()
}

/// The input names: `u`, or `u1`, `u2`, ….
pub fn input_names(model: &dyn AnyModel) -> Vec<String> {
    match model.inputs() {
        1 => vec!["u".into()],
        n => (1..=n).map(|j| format!("u{j}")).collect(),
    }
}

/// Per input: the unit of its bound (the model's `j`-th parameter of role
/// [`Role::Bound`]) and that parameter's name.
pub fn input_units(model: &dyn AnyModel) -> Vec<(Option<&'static str>, Option<&'static str>)> {
    let bounds: Vec<_> = model
        .parameters()
        .iter()
        .filter(|p| p.role == Role::Bound)
        .collect();
    (0..model.inputs())
        .map(|j| {
            bounds
                .get(j)
                .map_or((None, None), |p| (fmi_unit(p.unit), Some(p.name)))
        })
        .collect()
}

/// Adds the model's parameter table (start values: nominal), each
/// description prefixed by `prefix`; returns the first value reference.
pub fn add_parameters(table: &mut Table, model: &dyn AnyModel, prefix: &str) -> u32 {
    let first = table.variables().len() as u32;
    for p in model.parameters() {
        let unit = fmi_unit(p.unit);
        // A unit the FMUs do not define (a model file's own) stays readable.
        let unit_text = match unit {
            None if !p.unit.trim().is_empty() => format!(" [{}]", p.unit.trim()),
            _ => String::new(),
        };
        table.parameter(
            p.name,
            p.nominal,
            unit,
            format!(
                "{prefix}{}{unit_text}{}",
                upper_first(p.description),
                bounds_text(p)
            ),
        );
    }
    first
}

fn upper_first(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
        .unwrap_or_default()
}

fn bounds_text(p: &mintime_core::family::Parameter) -> String {
    format!(
        " [{}{}, {}]",
        if p.lower_open { "(" } else { "" },
        number(p.lower),
        number(p.upper)
    )
    .replace("[(", "(")
}

/// `x` for a message: plain between 1e-4 and 1e6 (and 0), else in exponent
/// form (`1e-7`, `3e298`, not 298 digits).
pub fn number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..=1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Checks parameter values against the model's table and its own checks
/// ([`AnyModel::check`]); the error names the parameter and the reason
/// (`invalid parameter m1: must be positive`).
pub fn check_values(model: &dyn AnyModel, values: &[f64]) -> Result<(), String> {
    for (p, &v) in model.parameters().iter().zip(values) {
        if !v.is_finite() {
            return Err(format!("invalid parameter {}: must be finite", p.name));
        }
        if !p.admits(v) {
            let reason = if p.lower == 0.0 && (v < 0.0 || (v == 0.0 && p.lower_open)) {
                if p.lower_open {
                    "must be positive".to_string()
                } else {
                    "must be positive or zero".to_string()
                }
            } else {
                format!(
                    "{} is outside the table's bounds{}",
                    number(v),
                    bounds_text(p)
                )
            };
            return Err(format!("invalid parameter {}: {reason}", p.name));
        }
    }
    model
        .check(values)
        .map_err(|e| format!("refused parameters: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mintime_core::registry::MODELS;

    #[test]
    fn names_and_units_of_every_registry_model() {
        assert_eq!(camel("planar-double-integrator"), "PlanarDoubleIntegrator");
        assert_eq!(
            state_name("θ̇1 (rad/s)"),
            ("dtheta1".to_string(), Some("rad/s"))
        );
        assert_eq!(state_name("ẋ (m/s)"), ("dx".to_string(), Some("m/s")));
        for model in MODELS {
            for p in model.parameters() {
                assert!(fmi_unit(p.unit).is_some(), "{}: {}", model.name(), p.unit);
            }
            for s in states(*model) {
                assert!(s.unit.is_some(), "{}: {}", model.name(), s.registry);
                assert!(
                    s.name
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.'),
                    "{}",
                    s.name
                );
            }
            for (unit, bound) in input_units(*model) {
                assert!(unit.is_some() && bound.is_some(), "{}", model.name());
            }
        }
        let acrobot = mintime_core::registry::find("acrobot").unwrap();
        let names: Vec<String> = states(acrobot).into_iter().map(|s| s.name).collect();
        assert_eq!(names, ["theta1", "theta2", "dtheta1", "dtheta2"]);
        let planar = mintime_core::registry::find("planar-double-integrator").unwrap();
        assert_eq!(states(planar)[0].name, "state.p1");
    }

    #[test]
    fn parameter_refusals_name_the_parameter() {
        let acrobot = mintime_core::registry::find("acrobot").unwrap();
        let mut v = acrobot.values_with(&[]).unwrap().to_vec();
        check_values(acrobot, &v).unwrap();
        v[1] = f64::NAN;
        assert!(check_values(acrobot, &v)
            .unwrap_err()
            .contains("m2: must be finite"));
        v[1] = 1.0;
        v[9] = 0.0;
        assert!(check_values(acrobot, &v)
            .unwrap_err()
            .contains("u_max: must be positive"));
    }
}
