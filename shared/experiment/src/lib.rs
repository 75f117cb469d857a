//! # hrc-experiment: the paper's experiment, in simulation
//!
//! Trials of the cell as it ships on the simulated world ([`hrc_world`]), and the study built from
//! them. Pure and seeded: the same scene, seed and configuration give the same bytes.
//!
//! | module | what it holds |
//! |---|---|
//! | [`trial`] | one trial of one algorithm: the simulated source, the shipped intent and planner ([`hrc_cell`]) and the deployed arm driver |
//! | [`study`] | the within-subjects study of the paper, its statistics and outputs |
//! | [`compare`] | studies side by side: the ablation of every rule beyond the paper, other people, other trackers |
//! | [`power`] | power before a study: how often each hypothesis is significant over simulated studies |
//! | [`completion`] | the task-completion detector scored on the study's own trials |
//! | [`stats`] | [`hrc_stats`], re-exported: repeated-measures ANOVA, paired t-tests, the distributions they need |
//! | [`plot`] | SVG figures in the spirit of the paper's Figs. 5-7 |
//! | [`tap`] | what a trial would have put on the bus, handed to an [`hrc_msgs::tap::Tap`] |
//!
//! The arm (kinematics, controller, driver) is [`hrc_arm`]'s, the scene [`hrc_scene`]'s, intent and
//! the planner [`hrc_cell`]'s, the people [`hrc_world`]'s: the experiment adds trials and their
//! statistics, nothing else.

pub mod compare;
pub mod completion;
pub mod plot;
pub mod power;
pub use hrc_stats as stats;
pub mod study;
pub mod tap;
pub mod trial;
