//! # hrc-ros2
//!
//! The cell as ROS 2 sees it, through rmw_zenoh ([`hrc_rmw`]: the wire, which the arm driver's
//! ros2_control backend speaks too): [`bridge`], the bridge service's loop (`hrc-ros2`).
//!
//! **The belief** goes out as `sensor_msgs/msg/JointState`: `name` the open goals, `position` their
//! probabilities, `header.frame_id` the person. It is the one standard message that pairs names
//! with numbers under a stamped header, so `ros2 topic echo`, rqt_plot and PlotJuggler plot each
//! goal's probability by its name with nothing to install; `std_msgs/Float64MultiArray` loses the
//! names, and `diagnostic_msgs/KeyValue` carries numbers as strings.

pub mod bridge;

pub use hrc_rmw::{Ros2Config, config, msgs, rmw};
