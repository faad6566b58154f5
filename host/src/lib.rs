//! The std side of mintime.
