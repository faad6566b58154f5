//! The `Acrobot` FMU binary (`binaries/<platform>/Acrobot.so` once packed):
//! every FMI 2.0 co-simulation function for [`AcrobotFmu`].
#![allow(non_snake_case)]

use mintime_fmu::acrobot::AcrobotFmu;

mintime_fmu::export_fmu!(AcrobotFmu);
