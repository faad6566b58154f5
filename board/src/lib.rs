//! # mintime-board
//!
//! The board: a microcontroller (or a simulation of one) that executes the
//! bang-bang schedule on the plant and measures it, while the host computes
//! the updates of eq. (12). `no_std`, no heap: every buffer is fixed.
//!
//! - [`realtime`]: the real-time executor (a hardware timer fires at each
//!   switching instant, at the timer's resolution), the sampler, the
//!   actuator and sensor traits, and the simulated `f32` plant that stands
//!   in for hardware;
//! - [`plants`]: what a board's service runs trials on
//!   ([`plants::BoardPlant`]): the exact-switching simulation the host's
//!   mock link uses (the host's `SimulatedPlant` itself) and the firmware's
//!   real-time tasks in a zero-latency discrete-event loop
//!   ([`plants::VirtualPlant`], for tests and golden vectors);
//! - [`model`]: the `f32` model a real-time plant runs, the acrobot or a
//!   compiled model (a model file's tape, sent by the host);
//! - [`protocol`]: the messages and their checks;
//! - [`frame`]: the line framing with sequence numbers and CRC-32
//!   ([`crc`]);
//! - [`service`]: the board's state machine, from requests to responses,
//!   and the same behind a byte stream.
//!
//! # Wire format
//!
//! A byte stream (serial line, pipe, TCP) carrying printable-ASCII lines,
//! one message per line:
//!
//! ```text
//! <seq> <crc> <json>\n
//! 17 5a0c3f1e {"RequestSamples":{"run":3,"start":96,"count":8}}
//! ```
//!
//! `seq` is a decimal `u32` without leading zeros, `crc` eight lowercase
//! hex digits of the CRC-32 (IEEE) of `<seq> <json>`, and a line holds at
//! most [`frame::MAX_FRAME`] = 2048 bytes before its `\n`. A receiver
//! judges each line whole when its `\n` arrives and drops any line that
//! fails a check (length, ASCII, header, CRC, JSON, a non-finite number,
//! nesting deeper than [`protocol::MAX_DEPTH`]); the next line is decoded
//! afresh (resynchronisation at the newline). Empty lines are ignored.
//!
//! The JSON is serde's externally tagged form, written and read by
//! serde-json-core: numbers are shortest round-trip decimals, so every
//! `f64` arrives bit for bit, and every decoded `f64` is checked finite
//! (serde-json-core reads `null` as NaN).
//!
//! # Exchange
//!
//! The host sends requests, numbered by a sequence counter that only goes
//! up (across reconnections too); the board answers each request with one
//! response carrying the request's number. The host accepts only a
//! response with the number it is waiting for; it resends the same frame
//! (same number) after a timeout, at once after receiving a corrupted line
//! or `Nack Corrupt`, and gives up after a bounded number of tries. The
//! board answers a retransmission from its kept response without acting
//! again, and drops requests older than the last it handled (see
//! [`service`]).
//!
//! | request | response | |
//! | --- | --- | --- |
//! | `{"Hello":{"version":3,"session":N}}` | `{"Hello":{"version":3,"session":N,"capacities":{…}}}` | opens a session (`states`, `inputs`, `max_intervals`, `max_samples`, `max_frame`, `max_chunk`, `max_model_bytes`, `clock_hz`) |
//! | `{"ModelBegin":{"bytes":B,"crc":C}}` | `"Ack"` | starts a compiled model's transfer: `B` bytes (at most `max_model_bytes`), CRC-32 `C` |
//! | `{"ModelChunk":{"offset":O,"hex":"…"}}` | `"Ack"` | bytes `O ..` of it, in order, at most 768 per chunk, as hexadecimal |
//! | `"ModelEnd"` | `"Ack"` | checked whole (size, CRC, postcard decoding, the tape's checks, the board's dimensions): the board's compiled model from now on |
//! | `{"SetPlantParams":{"model":M,"params":[…],"x0":[…],"period":P,"noise":S,"seed":N}}` | `"Ack"` | sets a simulated plant up: `M` is `{"Builtin":"acrobot"}` or `{"Compiled":{"crc":C}}` (the model the board holds) |
//! | `{"LoadSchedule":{"id":I,"arcs":[[input,±1,duration],…]}}` | `"Ack"` | validated whole before it is kept |
//! | `{"Run":{"id":I,"trial":C}}` | `{"TrialDone":{"run":I,"trial":C,"samples":M,"tf":T,"terminal":[t,[x…]],"timing":{…}}}` | runs schedule `I`; answered when the trial has ended, `tf` later |
//! | `{"RequestSamples":{"run":I,"start":A,"count":B}}` | `{"TrajectorySamples":{"run":I,"start":A,"total":M,"samples":[[t,[x…]],…]}}` | at most `max_chunk` per answer |
//! | `"Abort"` | `"Ack"` | unloads: safe input |
//!
//! Any request may instead be answered by `{"Nack":{"reason":R,"detail":D}}`
//! (refused: `NoSession`, `Version`, `BadState`, `InvalidParams`,
//! `InvalidSchedule`, `Capacity`, `WrongId`, `Range`, `Malformed`,
//! `ModelChunk`, `ModelHash`, `InvalidModel`; `D` says what failed, in
//! printable ASCII, and is left out when empty) or, once accepted, by
//! `{"Error":{"code":E}}` (it failed on the board). A line that fails the
//! frame checks is answered by `Nack Corrupt` with sequence number 0.
//!
//! A trial, seen from the host: `Hello`, for a model file's plant
//! `ModelBegin`, `ModelChunk`… and `ModelEnd` (once per session), then
//! `SetPlantParams`, `LoadSchedule`
//! (id `I`), `Run` (id `I`), then `RequestSamples` chunk by chunk until all
//! `M` samples are in. The schedule id ties the samples to the schedule: a
//! board runs only the loaded id, and every sample answer names its run. A
//! chunk that does not arrive is asked for again; a trial whose samples
//! cannot all be had, or whose last sample is not the `TrialDone`'s
//! terminal state, is never used.

#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]

pub mod crc;
pub mod frame;
pub mod model;
pub mod plants;
pub mod protocol;
pub mod realtime;
pub mod service;

pub use frame::{Decoder, Frame, WireError, MAX_FRAME};
pub use plants::{BoardPlant, ExactPlant, TrialReport, VirtualPlant};
pub use protocol::{PlantSetup, Request, Response};
pub use service::{Board, BoardIo, Service};
