//! # hrc-rmw
//!
//! ROS 2 on the wire through rmw_zenoh, ROS 2's Zenoh middleware: a zenoh session that speaks its
//! conventions is a ROS 2 node, with no ROS install. We follow rmw_zenoh's design document,
//! <https://github.com/ros2/rmw_zenoh/blob/rolling/docs/design.md>, and the byte layouts of its
//! Jazzy 0.2.4+ / Kilted / Rolling sources (the 33-byte attachment; Jazzy 0.2.0–0.2.3 sent 77
//! bytes with string keys). The bridge (`hrc-ros2`) and the arm driver's ros2_control backend both speak it.
//!
//! | module | what it holds |
//! |---|---|
//! | [`msgs`] | the ROS 2 messages we speak, CDR, RIHS01 type hashes |
//! | [`rmw`] | keys, liveliness tokens, GIDs, attachments, the order check; [`rmw::RosNode`] |
//! | [`config`] | names on the ROS 2 side: domain, namespace, node, frame, topics |

pub mod config;
pub mod msgs;
pub mod rmw;

pub use config::Ros2Config;
