//! The limits every front end shares: the one place they live (host, ffi,
//! fmu, board and firmware read them here; the C header's literals are
//! checked against them at compile time in `ffi`).
//!
//! Every size that grows with an input is checked against one of these
//! before anything is allocated or looped over.

/// Interval capacity of every schedule a front end builds.
pub const CAPACITY: usize = 32;
/// Sample capacity of one trial's measurement (40 s at 100 Hz).
pub const SAMPLES: usize = 4096;
/// The most states of any registered model (and of a user plant).
pub const MAX_STATES: usize = 8;
/// The most inputs of any registered model (and of a user plant).
pub const MAX_INPUTS: usize = 2;
/// The most parameters of a model's table.
pub const MAX_PARAMETERS: usize = 16;

/// Instructions of a compiled model's tape ([`crate::tape::Tape`]).
pub const MAX_INSTRUCTIONS: usize = 4096;
/// Constants of a tape.
pub const MAX_CONSTANTS: usize = 256;
/// Registers of a tape (its inputs included).
pub const MAX_REGISTERS: usize = 256;
/// Outputs of a tape: a compiled model's values and derivatives (at the
/// largest dimensions, 8 states, 2 inputs, 16 identified parameters: 636
/// in the input-affine form, 736 in the mechanical one).
pub const MAX_OUTPUTS: usize = 768;
/// Sections of a tape.
pub const MAX_SECTIONS: usize = 5;
