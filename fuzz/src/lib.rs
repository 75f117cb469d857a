//! What each fuzz target checks (`checks.rs`, shared with the regression test `tests/fuzz.rs`).

#[path = "checks.rs"]
pub mod checks;
