//! Cross-crate integration tests for mintime live in `tests/`; this crate
//! has no code of its own.
