//! # hrc-view: the cell, in a browser
//!
//! `hrc view` serves one page that draws the cell live from the bus, or a recording played back:
//! the table from above and from the side (boxes by state, hands with trails, the arm's link
//! capsules and its protective separation distance), each person's belief over time, the robot's
//! mode and why, the task events, and every service's liveliness and stream's rate and age.
//!
//! | module | what it holds |
//! |---|---|
//! | [`model`] | pure: bus samples in (decoded with the one codec, refused and counted if malformed), [`model::Frame`]s out |
//! | [`playback`] | pure: a recording's samples played into a model, at a speed, paused, seeked |
//! | [`source`] | the live and the recorded source, each with its loop at the display rate |
//! | [`server`] | axum on connections it drives itself: the embedded page and script, frames as Server-Sent Events, the e-stop and playback routes; every route `Host`-checked, connections, streams and slow requests bounded ([`server::Limits`]) |
//!
//! The page (`page.html`, `app.js`) is plain HTML, JavaScript and SVG, compiled into the binary; it
//! fetches nothing but its own server. The server sends at most the display rate, the newest frame
//! each time, so neither the bus nor the model ever waits for a page.

pub mod model;
pub mod playback;
pub mod server;
pub mod source;

pub use model::{Model, ViewConfig};
