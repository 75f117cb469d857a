//! One rule for a person's presence on the bus, with its bounds, for every node.
//!
//! **The arm's monitor never forgets a person who could be in reach** (hrc-arm's `Hands`): a lost
//! person stays where they were last seen, their reach growing at the human speed, and the arm
//! holds near them until they are seen again, seen leaving the workspace, or cleared by the
//! operator. Its table holds [`MAX_MONITORED`] people; a newcomer past it is refused and the arm
//! holds, so overflow never drops a tracked person.
//!
//! Every other node (intent, the planner, perception's outside tracker, the ROS 2 bridge, the view)
//! forgets a person unseen for [`FORGET_AFTER`], to bound its memory and its publishers, and
//! follows at most [`MAX_PEOPLE`] (the view [`MAX_MONITORED`], what the monitor can hold), refusing
//! and counting one more. Their forgetting never moves the arm into that person: the planner holds
//! for them from its belief timeout until it forgets them, and after that the monitor, which never
//! forgets, still holds the arm near where they were last seen, whatever the planner commands.

/// A person unseen this long (s) has left, for every node but the arm's monitor.
pub const FORGET_AFTER: f64 = 10.0;

/// The most people a node follows at once; a sample of one more is refused and counted, never
/// evicting someone followed.
pub const MAX_PEOPLE: usize = 1024;

/// The most people the arm's monitor (and so the view) follows at once.
pub const MAX_MONITORED: usize = 64;
