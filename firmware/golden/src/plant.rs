//! The firmware's plant is the core's [`mintime_board::TickedPlant`]:
//! the tick-driven executor with RK4 inside each tick, the last tick cut at
//! the schedule's final time so the terminal sample is at `tf`.

pub use mintime_board::TickedPlant;
