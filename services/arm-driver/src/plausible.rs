//! Whether a joint state of the ros2_control arm is one the arm could have sent ([`Plausible`]): pure,
//! no I/O, no clock but the states' own stamps.
//!
//! The arm driver follows the joint states it hears: it starts where they say the arm is, and its
//! Cartesian controller, speed and separation monitor and limits all work from them. A state that
//! is not the arm's would steer all of them, so two things fault the backend instead of being
//! followed:
//!
//! - **another publisher**: rmw_zenoh's attachment carries each publisher's GID. The first valid
//!   state's GID is taken as the arm's; a valid state with another GID means a second node publishes
//!   on the arm's topic (a stray `ros2 topic pub`, a second broadcaster, or the arm's node restarted
//!   with a new GID). We cannot tell which stream is the arm's, so the fault latches;
//! - **out of order**: a state from the arm's GID whose sequence number is not above the last one
//!   followed. Either the arm went back, or someone forged its GID with a higher number (so that the
//!   arm's own states would be dropped as late, and the forger's followed): we cannot tell which;
//! - **a jump**: a joint that moved farther since the arm's last state than its velocity limit
//!   (`hrc_arm::wam::VELOCITY_LIMITS`) allows in the time between the two states' header stamps,
//!   with a margin ([`SPEED_MARGIN`], [`POSITION_MARGIN`]). The stamps are the arm's clock, so the
//!   check holds whatever the delays of the network, and under `use_sim_time` as on a real arm.
//!
//! Both latch: the measurements cannot be trusted any more, and only a person who has looked at the
//! ROS 2 side can say which are. Restarting the driver re-arms it: it waits for a first state again
//! and starts from there. There is no re-arm over the bus on purpose; one would be one more key
//! that moves the arm.

use hrc_arm::wam::{DOF, Joints};

/// How much faster than its limit a joint may seem to move between two states: the arm's own
/// tracking overshoots a little, and two stamps taken a little off their samples' moments stretch
/// or shrink the interval.
pub const SPEED_MARGIN: f64 = 1.25;

/// How far a joint may move between two states at any speed, rad: encoder noise and rounding.
pub const POSITION_MARGIN: f64 = 0.01;

/// The longest interval between two stamps that widens the allowed jump, s: an arm whose stamps say
/// an hour went by may not be anywhere at all. Held arms do not move while states are stale.
pub const GAP_MAX: f64 = 1.0;

/// Why a joint state was not followed (and the backend faulted).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Implausible {
    #[error(
        "a second publisher on the arm's joint states (GID {got}, the arm's is {arm}): \
         restart the driver once the ROS 2 side is checked"
    )]
    SecondPublisher { got: String, arm: String },
    #[error(
        "a joint state from the arm's GID numbered {seq}, not after {last}: a forged GID, or the \
         arm went back; restart the driver once the ROS 2 side is checked"
    )]
    OutOfOrder { seq: i64, last: i64 },
    #[error(
        "joint {joint} jumped {by:.3} rad in {dt:.3} s (at most {allowed:.3} at its velocity \
         limit): restart the driver once the ROS 2 side is checked"
    )]
    Jump {
        joint: usize,
        by: f64,
        dt: f64,
        allowed: f64,
    },
}

/// The arm's publisher and its last state followed.
#[derive(Clone, Debug)]
pub struct Plausible {
    limits: Joints,
    arm: Option<[u8; 16]>,
    last: Option<(Joints, f64)>,
    /// The arm's last sequence number seen, plausible or not.
    seq: Option<i64>,
}

impl Plausible {
    /// Against joint velocity limits `limits`, rad/s.
    pub fn new(limits: Joints) -> Self {
        Self {
            limits,
            arm: None,
            last: None,
            seq: None,
        }
    }

    /// Check the positions `q` stamped `stamp` (s) from publisher `gid`, its sample numbered `seq`;
    /// remember them if plausible.
    pub fn check(
        &mut self,
        gid: [u8; 16],
        seq: i64,
        stamp: f64,
        q: &Joints,
    ) -> Result<(), Implausible> {
        let arm = *self.arm.get_or_insert(gid);
        if gid != arm {
            return Err(Implausible::SecondPublisher {
                got: hex(&gid),
                arm: hex(&arm),
            });
        }
        if let Some(last) = self.seq
            && seq <= last
        {
            return Err(Implausible::OutOfOrder { seq, last });
        }
        self.seq = Some(seq);
        if let Some((prev, at)) = self.last {
            let dt = (stamp - at).clamp(0.0, GAP_MAX);
            for joint in 0..DOF {
                let by = (q[joint] - prev[joint]).abs();
                let allowed = self.limits[joint] * SPEED_MARGIN * dt + POSITION_MARGIN;
                if by > allowed || !by.is_finite() {
                    return Err(Implausible::Jump {
                        joint: joint + 1,
                        by,
                        dt: stamp - at,
                        allowed,
                    });
                }
            }
        }
        self.last = Some((*q, stamp));
        Ok(())
    }
}

fn hex(gid: &[u8; 16]) -> String {
    gid.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use hrc_arm::wam::VELOCITY_LIMITS;

    const ARM: [u8; 16] = [1; 16];

    fn check() -> Plausible {
        Plausible::new(Joints::from(VELOCITY_LIMITS))
    }

    /// Sequence numbers in order, as a well-behaved publisher sends them.
    fn next() -> i64 {
        use std::sync::atomic::{AtomicI64, Ordering};
        static SEQ: AtomicI64 = AtomicI64::new(1);
        SEQ.fetch_add(1, Ordering::Relaxed)
    }

    /// A state with the arm's GID and a higher number (a forger's) is followed once at most: the
    /// arm's own next state is then out of order, which latches the fault where main dropped the
    /// arm's states as late and followed the forger's.
    #[test]
    fn a_forged_or_out_of_order_state_from_the_arms_gid_is_refused() {
        let mut p = check();
        let q = Joints::from([0.2; DOF]);
        p.check(ARM, 10, 1.0, &q).unwrap();
        p.check(ARM, 11, 1.002, &q).unwrap();
        p.check(ARM, 1_000_000, 1.003, &q).unwrap();
        let err = p.check(ARM, 12, 1.004, &q).unwrap_err();
        assert_eq!(
            err,
            Implausible::OutOfOrder {
                seq: 12,
                last: 1_000_000
            }
        );
        // And a repeat is out of order too.
        let mut p = check();
        p.check(ARM, 5, 1.0, &q).unwrap();
        assert!(matches!(
            p.check(ARM, 5, 1.002, &q),
            Err(Implausible::OutOfOrder { .. })
        ));
    }

    /// The good outcome the faults below are measured against: an arm that moves every joint at its
    /// limit, sampled at 500 Hz for 2 s, is followed all along, even with jittered stamps.
    #[test]
    fn a_stream_at_the_velocity_limits_is_followed() {
        let mut p = check();
        let mut q = Joints::zeros();
        let mut t = 100.0;
        for i in 0..1000 {
            // Stamps 1.6 to 2.4 ms apart, positions moved for exactly 2 ms at the limit.
            let dt = 0.002 + if i % 2 == 0 { 0.0004 } else { -0.0004 };
            q += Joints::from(VELOCITY_LIMITS) * 0.002;
            t += dt;
            assert_eq!(p.check(ARM, next(), t, &q), Ok(()), "state {i}");
        }
    }

    #[test]
    fn another_publisher_is_refused_even_with_the_same_positions() {
        let mut p = check();
        let q = Joints::from([0.1; DOF]);
        p.check(ARM, next(), 1.0, &q).unwrap();
        let err = p.check([2; 16], next(), 1.002, &q).unwrap_err();
        assert!(
            matches!(&err, Implausible::SecondPublisher { got, arm }
                if got == &"02".repeat(16) && arm == &"01".repeat(16)),
            "{err}"
        );
        // The arm's own next state still passes the check (the backend latches the fault).
        assert_eq!(p.check(ARM, next(), 1.004, &q), Ok(()));
    }

    #[test]
    fn a_jump_beyond_the_velocity_limit_is_refused() {
        let mut p = check();
        let q = Joints::from([0.5; DOF]);
        p.check(ARM, next(), 10.0, &q).unwrap();
        // Joint 3 (2 rad/s) moves 0.1 rad in 10 ms: 10 rad/s.
        let mut jumped = q;
        jumped[2] += 0.1;
        let err = p.check(ARM, next(), 10.01, &jumped).unwrap_err();
        assert!(
            matches!(err, Implausible::Jump { joint: 3, allowed, .. }
                if (allowed - (2.0 * SPEED_MARGIN * 0.01 + POSITION_MARGIN)).abs() < 1e-9),
            "{err}"
        );
        // Not remembered: the next is judged against the last plausible state.
        assert!(p.check(ARM, next(), 10.012, &jumped).is_err());
        // Stamps that stand still allow only the position margin; NaN is never plausible.
        assert!(p.check(ARM, next(), 10.0, &(q.add_scalar(0.02))).is_err());
        let mut nan = q;
        nan[0] = f64::NAN;
        assert!(p.check(ARM, next(), 10.1, &nan).is_err());
        // An hour between stamps allows no more than GAP_MAX at the limit.
        let mut far = q;
        far[0] += 0.75 * SPEED_MARGIN * GAP_MAX + 0.1;
        assert!(p.check(ARM, next(), 3610.0, &far).is_err());
        far[0] = q[0] + 0.75 * GAP_MAX;
        assert_eq!(p.check(ARM, next(), 3610.0, &far), Ok(()));
    }
}
