//! # hrc-session: the paper's study with people
//!
//! | module | what |
//! |---|---|
//! | [`analysis`] | H1 and H2 on the trials' metrics, H3 on the surveys, and who and what was left out and why |
//! | [`db`] | the study database (SQLite, WAL, versioned): study, participants and consent, schedule, trials and their recordings, answers |
//! | [`server`] | the experimenter's console and the participant's survey page, on the view's server |

pub mod analysis;
pub mod db;
pub mod server;
