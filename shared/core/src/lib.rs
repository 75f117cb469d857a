//! # hrc-core: the math of human-robot shared-workspace collaboration
//!
//! Pure logic, no I/O, no clocks: every function takes the time and the measurements it needs.
//! The services (and the simulated cell in `hrc-experiment`) only decode, call and publish.
//!
//! | module | what it holds | paper |
//! |---|---|---|
//! | [`predict`] | [`predict::GoalPredictor`]: MaxEnt IOC goal prediction, Laplace approximation, one per human | §III-A |
//! | [`calibrate`] | fitting β (and the heading model's γ) to labelled reaches; held-out scores | beyond |
//! | [`cost`] | the Huber-like per-goal value `V_g(x)` and its gradient (Javdani et al.) | §III-B |
//! | [`policy`] | the [`policy::Policy`] trait and `hindsight` (QMDP), `predict_then_act`, `control` | §III-B, §IV-C |
//! | [`precedence`] | task precedence: which agent's work on which goal must wait for which | future work |
//! | [`restrict`] | the goal restriction set R | §III |
//! | [`task`] | the stamping action (reach, stamp, retract) that every policy drives | §IV-A |
//! | [`metrics`] | the per-trial fluency and efficiency metrics | §IV-B |
//! | [`rng`] | a small seeded PRNG whose output never changes across releases | — |
//!
//! Positions are metres in the robot's base frame (x towards the human, y to the robot's left,
//! z up); times are seconds.

pub mod calibrate;
pub mod completion;
pub mod cost;
pub mod design;
pub mod metrics;
pub mod policy;
pub mod precedence;
pub mod predict;
pub mod restrict;
pub mod rng;
pub mod task;
pub mod vexp;

/// A position or velocity in the robot's base frame (metres, metres per second).
pub type Vec3 = nalgebra::Vector3<f64>;
