//! # hrc-world: the simulated world of the gift-wrapping cell
//!
//! The people at the table, their tracker and perception's simulated source, apart from any
//! experiment run on them: perception and the recorder link this, and nothing of the study.
//! Pure and seeded: the same scene, seed and configuration give the same bytes.
//!
//! | module | what it holds |
//! |---|---|
//! | [`human`] | the simulated participant: minimum-jerk reaches, tying, goal changes, waiting |
//! | [`people`] | the cell loop: the people, their tracker, the task's bookkeeping and the metrics |
//! | [`cast`] | who takes part in which trial: each participant's traits, each trial's place and seed |
//! | [`source`] | perception's simulated source: the people on the bus's names (`h1`, the scene's goal ids) |
//! | [`track`] | hand-track files (CSV `t,x,y,z`, JSON Lines), optionally labelled with a `goal` |
//! | [`rational`] | a noisy-rational reacher with a known β: labelled tracks to check calibration on |
//!
//! The arm (kinematics, controller, driver) is [`hrc_arm`]'s, the scene [`hrc_scene`]'s.

pub mod cast;
pub mod human;
pub mod people;
pub mod rational;
pub mod source;
pub mod track;
