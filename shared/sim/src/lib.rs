//! # hrc-sim: the simulated gift-wrapping cell
//!
//! Pure and seeded: the same scene, seed and configuration give the same bytes.
//!
//! | module | what it holds |
//! |---|---|
//! | [`wam`] | Barrett WAM DH kinematics and position Jacobian, joint limits |
//! | [`arm`] | the simulated arm: damped-least-squares velocity control, limits, capsule geometry |
//! | [`human`] | the simulated participant: minimum-jerk reaches, tying, goal changes, waiting |
//! | [`scene`] | the strict TOML scene (boxes, robot, human, predictor, simulation settings) |
//! | [`trial`] | one trial of one algorithm with one participant, and its metrics |
//! | [`study`] | the within-subjects study of the paper, its statistics and outputs |
//! | [`stats`] | repeated-measures ANOVA, paired t-tests, the distributions they need |
//! | [`plot`] | SVG figures in the spirit of the paper's Figs. 5-7 |
//! | [`track`] | hand-track files (CSV `t,x,y,z`, JSON Lines) |

pub mod arm;
pub mod human;
pub mod plot;
pub mod scene;
pub mod stats;
pub mod study;
pub mod track;
pub mod trial;
pub mod wam;
