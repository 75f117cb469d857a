//! The `hrc` binary and the cell's programs as a user runs them, one test binary (link time is
//! most of a test binary's cost): the commands, calibration, precedence, recording, security, the
//! study's statistics against PyPI's, the view's server, and the fuzzers' seeds replayed.

#[path = "../support/mod.rs"]
mod support;

mod calibrate;
mod claims;
mod cli;
mod fuzz;
mod precedence;
mod record;
mod security;
mod stats;
mod survey;
mod view_server;
