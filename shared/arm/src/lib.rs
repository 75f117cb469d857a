//! # hrc-arm: the arm, whatever runs it
//!
//! Pure: no I/O, no tokio, no zenoh. The arm driver service is I/O around [`driver::Driver`], and
//! the simulated study steps the very same driver over the simulated backend, so the study's arm is
//! the one the stack ships.
//!
//! | module | what it holds |
//! |---|---|
//! | [`wam`] | Barrett WAM DH kinematics and position Jacobian, joint limits |
//! | [`control`] | the Cartesian controller (damped least squares), the joint limiter, link capsules, the rest posture |
//! | [`backend`] | [`backend::ArmBackend`], and the simulated WAM |
//! | [`ssm`] | speed and separation monitoring (ISO/TS 15066) |
//! | [`driver`] | [`driver::Driver`]: commands, the control tick, ramps, watchdog, e-stop, robot state |

pub mod backend;
pub mod control;
pub mod driver;
pub mod ssm;
pub mod wam;

pub use control::ArmConfig;
pub use driver::{Driver, DriverConfig};
