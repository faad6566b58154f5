//! The `BangBangLearner` FMU binary (`binaries/<platform>/BangBangLearner.so`
//! once packed): every FMI 2.0 co-simulation function for [`LearnerFmu`].
#![allow(non_snake_case)]

use mintime_fmu::learner::LearnerFmu;

mintime_fmu::export_fmu!(LearnerFmu);
