//! The plant FMU binary, one for every registry model
//! (`binaries/<platform>/<Model>.so` once packed, e.g. `Acrobot.so`,
//! `CartPole.so`): every FMI 2.0 co-simulation function for [`PlantFmu`];
//! the GUID an instance is created with selects the model.
#![allow(non_snake_case)]

use mintime_fmu::plant::PlantFmu;

mintime_fmu::export_fmu!(PlantFmu);
