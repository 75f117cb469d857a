//! # hrc-ros2
//!
//! The cell as ROS 2 sees it, through rmw_zenoh, ROS 2's Zenoh middleware: a zenoh session that
//! speaks its conventions is a ROS 2 node, with no ROS install. We follow rmw_zenoh's design
//! document, <https://github.com/ros2/rmw_zenoh/blob/rolling/docs/design.md>, and the byte layouts
//! of its Jazzy 0.2.5+ / Kilted / Rolling sources (the 33-byte attachment; Jazzy 0.2.0–0.2.3 used
//! another).
//!
//! | module | what it holds |
//! |---|---|
//! | [`msgs`] | the ROS 2 messages we speak, CDR, RIHS01 type hashes |
//! | [`rmw`] | keys, liveliness tokens, GIDs, attachments, the order check; [`rmw::RosNode`] |
//! | [`config`] | names on the ROS 2 side: domain, namespace, node, frame, topics |
//! | [`bridge`] | the bridge service's loop (`hrc-ros2`) |
//! | [`arm`] | [`arm::Ros2Arm`], a ros2_control arm behind `hrc-arm-driver --backend ros2` |
//! | [`plausible`] | whether a joint state is one the arm could have sent (its publisher, its speed) |
//!
//! **The belief** goes out as `sensor_msgs/msg/JointState`: `name` the open goals, `position` their
//! probabilities, `header.frame_id` the person. It is the one standard message that pairs names
//! with numbers under a stamped header, so `ros2 topic echo`, rqt_plot and PlotJuggler plot each
//! goal's probability by its name with nothing to install; `std_msgs/Float64MultiArray` loses the
//! names, and `diagnostic_msgs/KeyValue` carries numbers as strings.

pub mod arm;
pub mod bridge;
pub mod config;
pub mod msgs;
pub mod plausible;
pub mod rmw;

pub use config::Ros2Config;
