//! The learner FMU binary, one for every registry model
//! (`binaries/<platform>/<Model>Learner.so` once packed, and
//! `BangBangLearner.so` for the acrobot): every FMI 2.0 co-simulation
//! function for [`LearnerFmu`]; the GUID an instance is created with
//! selects the model.
#![allow(non_snake_case)]

use mintime_fmu::learner::LearnerFmu;

mintime_fmu::export_fmu!(LearnerFmu);
