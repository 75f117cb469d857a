//! # hrc-sim: the simulated gift-wrapping cell
//!
//! Pure and seeded: the same scene, seed and configuration give the same bytes.
//!
//! | module | what it holds |
//! |---|---|
//! | [`human`] | the simulated participant: minimum-jerk reaches, tying, goal changes, waiting |
//! | [`people`] | the cell loop: the people, their tracker, the task's bookkeeping and the metrics |
//! | [`source`] | perception's simulated source: the people on the bus's names (`h1`, the scene's goal ids) |
//! | [`trial`] | one trial of one algorithm: the simulated source, the shipped intent and planner ([`hrc_cell`]) and the deployed arm driver |
//! | [`study`] | the within-subjects study of the paper, its statistics and outputs |
//! | [`compare`] | studies side by side: the ablation of every rule beyond the paper, other people, other trackers |
//! | [`power`] | power before a study: how often each hypothesis is significant over simulated studies |
//! | [`stats`] | [`hrc_stats`], re-exported: repeated-measures ANOVA, paired t-tests, the distributions they need |
//! | [`plot`] | SVG figures in the spirit of the paper's Figs. 5-7 |
//! | [`track`] | hand-track files (CSV `t,x,y,z`, JSON Lines), optionally labelled with a `goal` |
//! | [`rational`] | a noisy-rational reacher with a known β: labelled tracks to check calibration on |
//!
//! The arm (kinematics, controller, driver) is [`hrc_arm`]'s, the scene [`hrc_scene`]'s, intent and
//! the planner [`hrc_cell`]'s: the simulator adds people to the cell the services run, nothing else.

pub mod compare;
pub mod completion;
pub mod human;
pub mod people;
pub mod plot;
pub mod power;
pub mod rational;
pub mod source;
pub use hrc_stats as stats;
pub mod study;
pub mod tap;
pub mod track;
pub mod trial;
