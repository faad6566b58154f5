//! `Acrobot.fmu`: the acrobot instance of the generic plant
//! ([`crate::plant::PlantFmu`]), the plant of the paper's case study (see
//! [`mintime_core::models::acrobot`]): `D(θ2) q̈ + h(q, q̇) + φ(q) = [0, u]ᵀ`,
//! state `x = [θ1, θ2, θ̇1, θ̇2]` from straight down at rest. Parameters:
//! the registry's ten (nominal by default); input: the torque `u` at
//! joint 2, saturated at `±u_max` like the actuator; outputs: the state
//! `theta1, theta2, dtheta1, dtheta2`.
//!
//! Nothing here is code of its own: the variables are the registry's
//! acrobot entry, and [`vr`] names where they land (checked by a test).

/// The plant FMU type; its default variant ([`crate::model::Model::info`])
/// is the acrobot's.
pub type AcrobotFmu = crate::plant::PlantFmu;

pub use crate::plant::plant_tolerances;

/// Value references of `Acrobot.fmu`.
pub mod vr {
    /// `time`.
    pub const TIME: u32 = 0;
    /// The ten parameters, in the registry table's order.
    pub const PARAMS: u32 = 1;
    /// Input torque `u`.
    pub const U: u32 = 11;
    /// Outputs `theta1, theta2, dtheta1, dtheta2`.
    pub const STATE: u32 = 12;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    #[test]
    fn table_matches_the_value_references() {
        let info = AcrobotFmu::info();
        info.table.check().unwrap();
        assert_eq!(info.identifier, "Acrobot");
        let t = &info.table;
        assert_eq!(t.get(vr::TIME).unwrap().name, "time");
        assert_eq!(t.get(vr::PARAMS).unwrap().name, "m1");
        assert_eq!(t.get(vr::PARAMS + 9).unwrap().name, "u_max");
        assert_eq!(t.get(vr::U).unwrap().name, "u");
        assert_eq!(t.get(vr::U).unwrap().unit, Some("N.m"));
        assert_eq!(t.get(vr::STATE).unwrap().name, "theta1");
        assert_eq!(t.get(vr::STATE + 3).unwrap().name, "dtheta2");
        assert_eq!(t.variables().len(), 16);
        let names: Vec<&str> = (0..10)
            .map(|i| t.get(vr::PARAMS + i).unwrap().name.as_str())
            .collect();
        assert_eq!(
            names,
            <mintime_core::models::acrobot::AcrobotParams as mintime_core::model::Parameters>::NAMES
        );
    }
}
