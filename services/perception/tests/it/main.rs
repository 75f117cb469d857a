//! Perception's tests on a real zenoh bus, one binary: in process and across a router, and with a
//! Python tracker.

mod bus;
mod python;
