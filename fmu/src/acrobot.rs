//! The `Acrobot` FMU: the plant.
//!
//! The acrobot of the paper's case study (see
//! [`mintime_core::models::acrobot`]): `D(θ2) q̈ + h(q, q̇) + φ(q) = [0, u]ᵀ`,
//! state `x = [θ1, θ2, θ̇1, θ̇2]` from straight down at rest. Parameters:
//! the ten physical parameters (nominal by default); input: the torque `u`
//! at joint 2, saturated at `±u_max` like the actuator; outputs: the state.
//!
//! Each `fmi2DoStep` integrates with the core's Dormand–Prince 5(4) at
//! `rtol = atol = 1e-12`, the simulated plant's tolerances, landing exactly
//! on the communication point; any step size is accepted
//! (`canHandleVariableCommunicationStepSize`), so a master that steps to the
//! switching instants applies the input change exactly there. The step size
//! control starts afresh at every communication step, so the FMU state is
//! the variables alone: it can be copied and serialized
//! (`canGetAndSetFMUstate`, `canSerializeFMUstate`) and a restored state
//! continues bit for bit.

use mintime_core::integrate::{Integrator, Sensitivity, Tolerances};
use mintime_core::models::acrobot::{Acrobot, AcrobotParams};
use mintime_core::ControlAffine;
use nalgebra::{SMatrix, SVector, Vector1};

use crate::model::{DefaultExperiment, Log, Model, ModelInfo, Outcome};
use crate::variables::{Table, Value, Values, Variability};

/// Value references.
pub mod vr {
    /// `time`.
    pub const TIME: u32 = 0;
    /// The ten parameters, in [`super::PARAMETERS`] order.
    pub const PARAMS: u32 = 1;
    /// Input torque `u`.
    pub const U: u32 = 11;
    /// Outputs `theta1, theta2, dtheta1, dtheta2`.
    pub const STATE: u32 = 12;
}

/// The physical parameters: name, unit, description (the order of
/// [`mintime_core::model::Parameters::NAMES`] for the acrobot).
pub const PARAMETERS: [(&str, &str, &str); 10] = [
    ("m1", "kg", "Mass of link 1"),
    ("m2", "kg", "Mass of link 2"),
    ("l1", "m", "Length of link 1"),
    ("l2", "m", "Length of link 2 (does not enter the dynamics)"),
    (
        "lc1",
        "m",
        "Distance from joint 1 to the centre of mass of link 1",
    ),
    (
        "lc2",
        "m",
        "Distance from joint 2 to the centre of mass of link 2",
    ),
    (
        "i1",
        "kg.m2",
        "Moment of inertia of link 1 about its centre of mass",
    ),
    (
        "i2",
        "kg.m2",
        "Moment of inertia of link 2 about its centre of mass",
    ),
    ("g", "m/s2", "Gravitational acceleration"),
    ("u_max", "N.m", "Torque bound |u| <= u_max"),
];

/// The state variables: name, unit, description.
pub const STATES: [(&str, &str, &str); 4] = [
    ("theta1", "rad", "Angle of link 1 from straight down"),
    ("theta2", "rad", "Angle of link 2 relative to link 1"),
    ("dtheta1", "rad/s", "Angular velocity of link 1"),
    (
        "dtheta2",
        "rad/s",
        "Angular velocity of link 2 relative to link 1",
    ),
];

/// The values of [`PARAMETERS`] in `p`.
pub fn parameter_values(p: &AcrobotParams) -> [f64; 10] {
    [
        p.m1, p.m2, p.l1, p.l2, p.lc1, p.lc2, p.i1, p.i2, p.g, p.u_max,
    ]
}

/// The parameters stored from value reference `first` on.
pub fn read_parameters(values: &Values, first: u32) -> AcrobotParams {
    let [m1, m2, l1, l2, lc1, lc2, i1, i2, g, u_max] = values.reals::<10>(first);
    AcrobotParams {
        m1,
        m2,
        l1,
        l2,
        lc1,
        lc2,
        i1,
        i2,
        g,
        u_max,
    }
}

/// Adds the ten parameters with `defaults` as start values; `prefix`
/// describes whose parameters they are.
pub fn add_parameters(table: &mut Table, defaults: &AcrobotParams, prefix: &str) -> u32 {
    let first = table.variables().len() as u32;
    for ((name, unit, description), start) in PARAMETERS.iter().zip(parameter_values(defaults)) {
        table.parameter(*name, start, Some(*unit), format!("{prefix}{description}"));
    }
    first
}

/// Builds the acrobot, with the core's validation; the error names the
/// parameter and the reason.
pub fn build(params: AcrobotParams) -> Result<Acrobot<f64>, String> {
    Acrobot::<f64>::new(params).map_err(|e| format!("refused parameters: {e}"))
}

/// The simulated plant's integrator tolerances.
pub fn plant_tolerances() -> Tolerances {
    Tolerances {
        rtol: 1e-12,
        atol: 1e-12,
        ..Tolerances::default()
    }
}

/// The plant.
#[derive(Clone, Debug)]
pub struct AcrobotFmu {
    model: Acrobot<f64>,
}

impl Model for AcrobotFmu {
    fn info() -> ModelInfo {
        let mut t = Table::new();
        t.time();
        add_parameters(&mut t, &AcrobotParams::nominal(), "");
        t.input(
            "u",
            0.0,
            Some("N.m"),
            "Torque at joint 2 (saturated at +-u_max)",
        );
        for (name, unit, description) in STATES {
            t.output(
                name,
                Variability::Continuous,
                Value::Real(0.0),
                Some(unit),
                false,
                description,
            );
        }
        ModelInfo {
            identifier: "Acrobot",
            description: "The acrobot of DeJong and Spong (Sadegh and Driessen's case study): torque at joint 2, state from straight down at rest",
            table: t,
            can_get_and_set_state: true,
            can_serialize_state: true,
            experiment: DefaultExperiment {
                start: 0.0,
                stop: 10.0,
                step: 0.01,
            },
        }
    }

    fn initialize(values: &mut Values, _start_time: f64, log: &Log) -> Result<Self, String> {
        let params = read_parameters(values, vr::PARAMS);
        let model = build(params)?;
        values.set_reals(vr::STATE, &[0.0; 4]);
        log.event(&format!("acrobot plant initialized with {params:?}"));
        Ok(Self { model })
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        _t: f64,
        h: f64,
        _log: &Log,
    ) -> Result<Outcome, String> {
        let u = values.real(vr::U);
        if !u.is_finite() {
            return Err(format!("input u = {u} is not finite"));
        }
        let u_max = self.model.params().u_max;
        let u = Vector1::new(u.clamp(-u_max, u_max));
        let mut state = (
            SVector::<f64, 4>::from(values.reals::<4>(vr::STATE)),
            SMatrix::<f64, 4, 0>::zeros(),
        );
        let model = &self.model;
        let mut rhs =
            |_: f64, x: &SVector<f64, 4>, m: &SMatrix<f64, 4, 0>| Ok((model.dynamics(x, &u)?, *m));
        let mut integrator = Integrator::new(plant_tolerances(), Sensitivity::Variational)
            .map_err(|e| format!("integrator: {e}"))?;
        integrator
            .integrate(&mut rhs, &mut state, 0.0, h)
            .map_err(|e| format!("integrating the acrobot over {h} s: {e}"))?;
        values.set_reals(vr::STATE, state.0.as_slice());
        Ok(Outcome::Ok)
    }

    fn deserialize(values: &Values, _start_time: f64, bytes: &[u8]) -> Result<Self, String> {
        if !bytes.is_empty() {
            return Err("unexpected model bytes in the serialized state".into());
        }
        Ok(Self {
            model: build(read_parameters(values, vr::PARAMS))?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_matches_the_value_references() {
        let info = AcrobotFmu::info();
        info.table.check().unwrap();
        let t = &info.table;
        assert_eq!(t.get(vr::TIME).unwrap().name, "time");
        assert_eq!(t.get(vr::PARAMS).unwrap().name, "m1");
        assert_eq!(t.get(vr::PARAMS + 9).unwrap().name, "u_max");
        assert_eq!(t.get(vr::U).unwrap().name, "u");
        assert_eq!(t.get(vr::STATE + 3).unwrap().name, "dtheta2");
        assert_eq!(t.variables().len(), 16);
        let names: Vec<&str> = PARAMETERS.iter().map(|p| p.0).collect();
        assert_eq!(
            names,
            <AcrobotParams as mintime_core::model::Parameters>::NAMES
        );
    }
}
