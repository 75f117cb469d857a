//! # hrc-foxglove: the cell in Foxglove
//!
//! Foxglove's 3D panel draws its own well-known schemas; this crate draws the cell in them, from
//! the view's model (one fold of the bus for the browser view, the recordings and Foxglove):
//!
//! | module | what it holds |
//! |---|---|
//! | [`scene`] | a view frame as `foxglove.SceneUpdate`, `FrameTransforms`, plottable beliefs and `foxglove.Log` events |
//! | [`record`] | [`record::RecordScene`]: those channels in every recording, beside the samples |
//! | [`client`] | a client that subscribes to everything and counts it (the soak's) |
//! | [`live`] | the live server: the Foxglove SDK's WebSocket server behind a gate that takes `foxglove.websocket.v1` clients too, and drops (and counts) a client that sends garbage or stops reading |

pub mod client;
pub mod live;
pub mod record;
pub mod scene;

pub use record::RecordScene;
pub use scene::Scene;
