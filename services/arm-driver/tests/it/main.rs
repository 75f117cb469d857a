//! The arm driver's tests on a real zenoh bus, one binary: the service, and its ROS 2 backend.

mod bus;
mod ros2;
