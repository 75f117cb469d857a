//! Whole cells, one test at a time ([`support::alone`]): the docker-compose stack, ROS 2 through
//! rmw_zenoh, the services as processes, and the view in a real browser.

#[path = "../support/mod.rs"]
mod support;

mod compose;
mod foxglove;
mod ros2;
mod session;
mod stack;
mod view;
