//! The driver's state and logic, with no I/O: commands in, ticks of the control loop, state out.
//!
//! Every tick: the latest command is applied if it is fresh (not past its `expires`, and no older than
//! the watchdog time); otherwise the arm makes a controlled stop (tool speed ramped down at
//! `stop_decel`, IEC 60204-1 stop category 2) and holds. Commands that are not newer than the last
//! one, or already expired on arrival, are refused.
//!
//! An e-stop ([`Driver::engage`]) is latched (ISO 13850): from the next tick every joint is at rest
//! (stop category 0 on the simulated arm: no ramp), every command is refused, and only the
//! operator's reset ([`Driver::reset`]) releases the latch. A reset does not restart the arm: it
//! holds, refusing every command, until the operator resumes ([`Driver::resume`]), and then until a
//! command newer than the resume arrives. The latch is a [`Latch`], which the service keeps on disk
//! so that it survives a restart, and a service starts [`Latch::AwaitingResume`] at the least.
//!
//! Commands carry their planner's epoch: a new epoch is obeyed at once (a restarted planner), the
//! epochs the driver has left are refused for good (a stale planner), and sequence numbers are
//! compared only within one epoch, so no sequence number can lock the driver out.

use crate::backend::ArmBackend;
use crate::control::{
    ArmConfig, CartesianController, JointLimiter, distance_to_arm, link_capsules,
    signed_distance_to_arm,
};
use crate::ssm::{HandReject, Hands, Limit, SsmConfig};
use crate::wam::{Frames, JOINT_LIMITS, Joints, Wam};
use hrc_core::Vec3;
use hrc_core::cost::clamp_speed;
use hrc_msgs::msg::{
    ArmAction, ArmCommand, ArmMode, EStopAction, Fault, LOST_LISTED_MAX, LostHand, RobotState,
    bounded_reason,
};
use hrc_msgs::{Envelope, HumanId};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The driver's loop, its watchdog and ramps, and its monitor: a scene's `[robot.driver]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriverConfig {
    /// Control loop rate, Hz.
    pub rate_hz: f64,
    /// Robot state publication rate, Hz.
    pub state_rate_hz: f64,
    /// No fresh command for this long stops the arm, s.
    pub watchdog: f64,
    /// Deceleration of the tool in a controlled stop, m/s².
    pub stop_decel: f64,
    /// Acceleration of the tool toward a commanded velocity, m/s².
    pub accel: f64,
    /// Commanded tool speeds are clamped to this, m/s.
    pub max_speed: f64,
    /// Speed and separation monitoring (`ssm.enabled = false` only where a safety-rated monitor
    /// outside this software does the job).
    pub ssm: SsmConfig,
}

impl Default for DriverConfig {
    fn default() -> Self {
        Self {
            rate_hz: 500.0,
            state_rate_hz: 100.0,
            watchdog: 0.05,
            stop_decel: 2.0,
            accel: 2.0,
            max_speed: 0.5,
            ssm: SsmConfig::default(),
        }
    }
}

/// How far ahead a retreat inside the protective distance is judged: long enough that the change in
/// separation is well above rounding, short against a hand's motion, s.
const RETREAT_LOOKAHEAD: f64 = 0.05;
/// The tool's path is kept as a point this often, s, for [`TRAIL_LENGTH`], s.
const TRAIL_STEP: f64 = 0.05;
const TRAIL_LENGTH: f64 = 1.0;
/// A release direction must gain at least this share of the tool's motion on the closest hand:
/// backing sideways off a hand below the tool gains little at first, and more as it goes.
const RELEASE_GAIN: f64 = 0.05;
/// A release ends this far beyond the protective distance at rest, so that it does not restart at
/// once, m.
const RELEASE_CLEARANCE: f64 = 0.02;
/// The farthest one release takes the tool from where it began, m: enough to clear a hand held
/// against the arm, short of anywhere a review has not looked. Once spent, the arm holds until the
/// hand has gone.
pub const RELEASE_TRAVEL: f64 = 0.15;

/// A driver setting that cannot work.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    #[error("robot.driver.{field} = {value}: must be a positive number")]
    NotPositive { field: &'static str, value: f64 },
    #[error(transparent)]
    Ssm(#[from] crate::ssm::SsmConfigError),
}

impl DriverConfig {
    /// Every rate, time, speed and acceleration positive and finite, and the monitor's settings valid.
    pub fn check(&self) -> Result<(), ConfigError> {
        for (field, value) in [
            ("rate_hz", self.rate_hz),
            ("state_rate_hz", self.state_rate_hz),
            ("watchdog", self.watchdog),
            ("stop_decel", self.stop_decel),
            ("accel", self.accel),
            ("max_speed", self.max_speed),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConfigError::NotPositive { field, value });
            }
        }
        Ok(self.ssm.check()?)
    }
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum CommandReject {
    #[error("command {seq} is not newer than command {last}")]
    NotNewer { seq: u64, last: u64 },
    #[error("command {seq} of planner epoch {epoch:#x}, which a newer planner replaced")]
    RetiredEpoch { seq: u64, epoch: u64 },
    #[error("command {seq} expired at {expires:.3} s, before it arrived at {now:.3} s")]
    Expired { seq: u64, expires: f64, now: f64 },
    #[error("command {seq} refused: the e-stop is engaged ({reason:?})")]
    EStopped { seq: u64, reason: String },
    #[error("command {seq} refused: {why}; waiting for the operator's resume")]
    AwaitingResume { seq: u64, why: String },
}

/// The e-stop's latch, as the service keeps it on disk.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "latch", rename_all = "snake_case", deny_unknown_fields)]
pub enum Latch {
    /// Commands are followed.
    Released,
    /// The e-stop is engaged, for this reason: every joint at rest, every command refused.
    Engaged { reason: String },
    /// The arm holds, refusing every command, until the operator resumes (after a reset, or a
    /// start), for this reason.
    AwaitingResume { why: String },
}

/// What a restart adds to an engaged latch's reason (once, however many restarts).
const RESTARTED: &str = " (latched before a restart)";

impl Latch {
    /// How a driver starts from what it kept: latched if it was, otherwise waiting for the
    /// operator (a start never moves the arm by itself).
    pub fn on_start(kept: Latch) -> Latch {
        match kept {
            Latch::Engaged { reason } if reason.ends_with(RESTARTED) => Latch::Engaged { reason },
            Latch::Engaged { reason } => Latch::Engaged {
                reason: bounded_reason(&format!("{reason}{RESTARTED}")).to_owned(),
            },
            Latch::AwaitingResume { why } => Latch::AwaitingResume { why },
            Latch::Released => Latch::AwaitingResume {
                why: "the driver started".into(),
            },
        }
    }

    pub fn is_engaged(&self) -> bool {
        matches!(self, Latch::Engaged { .. })
    }
}

/// An e-stop message the driver does not act on.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EStopReject {
    #[error("{0:?} refused: only the operator may reset, resume or clear, on the operator's key")]
    NotOperator(EStopAction),
    #[error("clear refused: {0:?} is not a person's id")]
    NotAPerson(String),
    #[error("clear refused: the monitor does not track {0:?}")]
    NotTracked(String),
    #[error(transparent)]
    Latch(#[from] LatchReject),
}

/// An operator action that does not apply.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LatchReject {
    #[error("resume refused: the e-stop is engaged ({reason:?}); reset it first")]
    StillEngaged { reason: String },
    #[error("nothing to reset: the e-stop is not engaged")]
    NotEngaged,
}

/// How many planner epochs the driver remembers having left.
const RETIRED_EPOCHS: usize = 16;

/// The arm's driver over backend `B`. A copy (where `B` can be copied: the simulated arm, not a
/// real one) is a second driver of a second arm, for benches that tick the same state again.
#[derive(Clone)]
pub struct Driver<B> {
    backend: B,
    config: DriverConfig,
    arm: ArmConfig,
    wam: Wam,
    rest: Joints,
    /// The latest accepted command and the cell time it arrived.
    command: Option<(Envelope<ArmCommand>, f64)>,
    /// The tool velocity the driver is applying (ramped toward the command).
    velocity: Vec3,
    mode: ArmMode,
    reason: Option<Fault>,
    latch: Latch,
    /// Planner epochs replaced by a newer one, newest last: their commands are refused.
    retired: std::collections::VecDeque<u64>,
    hands: Hands,
    /// What speed and separation monitoring allowed at the last tick.
    limit: Option<Limit>,
    /// Since when a freshly seen hand has been inside the protective distance with the arm
    /// stopped for it (the release starts `release_after` later), and whether it is releasing.
    held_since: Option<f64>,
    releasing: bool,
    /// The direction the release is taking, kept while it still backs away from every hand (a
    /// change of direction would blend the two in the velocity ramp).
    release_direction: Option<Vec3>,
    /// Where the tool was when the release began: it goes at most [`RELEASE_TRAVEL`] from there.
    release_from: Option<Vec3>,
    /// The last release used up its travel: none begins until the hand has gone.
    release_spent: bool,
    /// The tool's recent path, oldest first, a point every [`TRAIL_STEP`]: backing along it is one
    /// way out of a protective stop.
    trail: std::collections::VecDeque<(f64, Vec3)>,
    /// Releases begun, and ticks a release found no way out and held.
    releases: u64,
    release_blocked: u64,
    /// The cell time of the last tick.
    now: f64,
    /// Why the latch is not kept on disk yet, while it is not.
    latch_unkept: Option<String>,
}

/// The 26 directions from a cube's centre to its corners, edges and faces (not normalised).
fn cube_directions() -> impl Iterator<Item = Vec3> {
    (0..27).filter(|&i| i != 13).map(|i| {
        Vec3::new(
            f64::from(i / 9 - 1),
            f64::from(i / 3 % 3 - 1),
            f64::from(i % 3 - 1),
        )
    })
}

impl<B: ArmBackend> Driver<B> {
    /// A driver for `backend`, whose present posture becomes the rest posture of the controller.
    pub fn new(backend: B, arm: ArmConfig, config: DriverConfig) -> Self {
        let (q, _) = backend.joints();
        let wam = Wam::new(arm.tool_length);
        Self {
            backend,
            wam,
            rest: q,
            config,
            arm,
            command: None,
            velocity: Vec3::zeros(),
            mode: ArmMode::Holding,
            reason: Some(Fault::NoCommandYet),
            latch: Latch::Released,
            retired: Default::default(),
            hands: Hands::default(),
            limit: None,
            held_since: None,
            releasing: false,
            release_direction: None,
            release_from: None,
            release_spent: false,
            trail: Default::default(),
            releases: 0,
            release_blocked: 0,
            now: f64::NEG_INFINITY,
            latch_unkept: None,
        }
    }

    /// Releases from a protective stop begun so far, and control periods one found no direction
    /// that backs away from every hand (it held then).
    pub fn releases(&self) -> (u64, u64) {
        (self.releases, self.release_blocked)
    }

    pub fn config(&self) -> &DriverConfig {
        &self.config
    }
    pub fn mode(&self) -> ArmMode {
        self.mode
    }
    pub fn tool(&self) -> Vec3 {
        self.wam.tool(&self.backend.joints().0)
    }
    /// The measured joint positions.
    pub fn joints(&self) -> Joints {
        self.backend.joints().0
    }

    /// Start from `latch` (what the service kept, through [`Latch::on_start`]).
    pub fn with_latch(mut self, latch: Latch) -> Self {
        self.latch = latch;
        self
    }

    /// Put the latch back as it was (a release the service could not keep on disk).
    pub fn set_latch(&mut self, latch: Latch) {
        self.latch = latch;
    }

    /// The e-stop's latch now.
    pub fn latch(&self) -> &Latch {
        &self.latch
    }

    /// Why the latch is not yet kept where a restart finds it (`None`: it is). The state's e-stop
    /// reason says so while it is not.
    pub fn set_latch_unkept(&mut self, why: Option<String>) {
        self.latch_unkept = why;
    }

    /// Engage the e-stop (latched), whatever the reason's length (it is cut to fit, at a
    /// character boundary). Engaging again keeps the first reason.
    pub fn engage(&mut self, reason: &str) {
        if !self.latch.is_engaged() {
            self.latch = Latch::Engaged {
                reason: bounded_reason(reason).to_owned(),
            };
        }
    }

    /// The operator's reset of an engaged e-stop: the arm then holds until [`Self::resume`].
    pub fn reset(&mut self) -> Result<(), LatchReject> {
        match &self.latch {
            Latch::Engaged { .. } => {
                let why = "e-stop reset".to_owned();
                // Said at once: every joint is at rest already, and stays so.
                self.mode = ArmMode::AwaitingResume;
                self.reason = Some(Fault::AwaitingResume { why: why.clone() });
                self.latch = Latch::AwaitingResume { why };
                Ok(())
            }
            Latch::AwaitingResume { .. } => Ok(()),
            Latch::Released => Err(LatchReject::NotEngaged),
        }
    }

    /// The operator's resume: from then on the arm follows the first command newer than it.
    pub fn resume(&mut self) -> Result<(), LatchReject> {
        match &self.latch {
            Latch::Engaged { reason } => Err(LatchReject::StillEngaged {
                reason: reason.clone(),
            }),
            Latch::AwaitingResume { .. } => {
                self.latch = Latch::Released;
                // Nothing from before the resume moves the arm: wait for a newer command.
                self.forget_command();
                self.mode = ArmMode::Holding;
                self.reason = Some(Fault::EStopReset);
                Ok(())
            }
            Latch::Released => Ok(()),
        }
    }

    /// An e-stop message: engage, reset or resume. `operator` says it came on the operator's key;
    /// a reset or resume from anywhere else is refused.
    pub fn estop(
        &mut self,
        action: EStopAction,
        reason: &str,
        operator: bool,
    ) -> Result<(), EStopReject> {
        match action {
            EStopAction::Engage => {
                self.engage(reason);
                Ok(())
            }
            _ if !operator => {
                // Whatever comes on the e-stop key stops the arm: a sender who reached for it
                // wanted the arm stopped, whatever they wrote.
                self.engage(&format!("{action:?} sent on the e-stop key: {reason}"));
                Err(EStopReject::NotOperator(action))
            }
            EStopAction::Reset => Ok(self.reset()?),
            EStopAction::Resume => Ok(self.resume()?),
            EStopAction::Clear => {
                let who = match reason.trim() {
                    "" => None,
                    id => Some(
                        id.parse::<HumanId>()
                            .map_err(|_| EStopReject::NotAPerson(id.to_owned()))?,
                    ),
                };
                match self.clear(who.as_ref(), self.now) {
                    0 if who.is_some() => Err(EStopReject::NotTracked(reason.trim().to_owned())),
                    _ => Ok(()),
                }
            }
        }
    }

    /// The operator's word that `human` (`None`: everyone the monitor has lost) is not at the
    /// cell: the monitor lets them go, and the hold of a refused newcomer ends. How many went.
    pub fn clear(&mut self, human: Option<&HumanId>, now: f64) -> usize {
        self.hands.clear(&self.config.ssm, human, now)
    }

    fn forget_command(&mut self) {
        if let Some((_, arrived)) = &mut self.command {
            *arrived = f64::NEG_INFINITY;
        }
    }

    /// A hand sample of `human` at `position` with the tracker's `confidence`, stamped `stamp`
    /// (the tracker's frame), arrived at cell time `now`.
    pub fn hand(
        &mut self,
        human: &HumanId,
        position: Vec3,
        confidence: f64,
        stamp: f64,
        now: f64,
    ) -> Result<(), HandReject> {
        self.hands
            .seen(&self.config.ssm, human, position, confidence, stamp, now)
    }

    /// The hands the monitor tracks.
    pub fn hands(&self) -> &Hands {
        &self.hands
    }

    /// What speed and separation monitoring allowed at the last tick.
    pub fn limit(&self) -> Option<&Limit> {
        self.limit.as_ref()
    }

    pub fn estopped(&self) -> bool {
        self.latch.is_engaged()
    }

    /// Take a command that arrived at cell time `now`.
    pub fn command(&mut self, now: f64, env: Envelope<ArmCommand>) -> Result<(), CommandReject> {
        match &self.latch {
            Latch::Released => {}
            Latch::Engaged { reason } => {
                return Err(CommandReject::EStopped {
                    seq: env.seq,
                    reason: reason.clone(),
                });
            }
            Latch::AwaitingResume { why } => {
                return Err(CommandReject::AwaitingResume {
                    seq: env.seq,
                    why: why.clone(),
                });
            }
        }
        let epoch = env.body.epoch;
        if self.retired.contains(&epoch) {
            return Err(CommandReject::RetiredEpoch {
                seq: env.seq,
                epoch,
            });
        }
        if let Some((last, _)) = &self.command
            && last.body.epoch == epoch
            && env.seq <= last.seq
        {
            return Err(CommandReject::NotNewer {
                seq: env.seq,
                last: last.seq,
            });
        }
        if env.body.expires < now {
            return Err(CommandReject::Expired {
                seq: env.seq,
                expires: env.body.expires,
                now,
            });
        }
        if let Some((last, _)) = &self.command
            && last.body.epoch != epoch
        {
            // A new planner: its predecessor's late commands are refused from now on.
            if self.retired.len() == RETIRED_EPOCHS {
                self.retired.pop_front();
            }
            self.retired.push_back(last.body.epoch);
        }
        self.command = Some((env, now));
        Ok(())
    }

    /// One control period of `dt` seconds ending at cell time `now`.
    pub fn tick(&mut self, now: f64, dt: f64) {
        self.now = now;
        self.hands.drop_gone(&self.config.ssm, now);
        if let Latch::Engaged { reason } = &self.latch {
            let (q, _) = self.backend.joints();
            self.backend.apply(&Joints::zeros(), &q, dt);
            self.velocity = Vec3::zeros();
            self.mode = ArmMode::EStop;
            let reason = match &self.latch_unkept {
                None => reason.clone(),
                // The disk's failure first, so that a long reason cannot cut it off.
                Some(why) => {
                    bounded_reason(&format!("[not kept on disk: {why}] {reason}")).to_owned()
                }
            };
            self.reason = Some(Fault::EStop { reason });
            return;
        }
        if let Some(why) = self.backend.fault() {
            // Nothing goes to an arm the driver cannot see; and nothing from before the fault moves
            // it after: it holds until a command newer than its recovery.
            self.velocity = Vec3::zeros();
            self.mode = ArmMode::Fault;
            if let Some((_, arrived)) = &mut self.command {
                *arrived = f64::NEG_INFINITY;
            }
            let reason = bounded_reason(&why).to_owned();
            self.reason = Some(Fault::Arm { reason });
            return;
        }
        if matches!(self.reason, Some(Fault::Arm { .. })) {
            self.reason = Some(Fault::NoCommandYet);
        }
        let awaiting = matches!(self.latch, Latch::AwaitingResume { .. });
        let fresh = match &self.command {
            Some((env, arrived))
                if !awaiting
                    && env.body.expires >= now
                    && now - arrived <= self.config.watchdog =>
            {
                Some(env.body.action)
            }
            _ => None,
        };
        let (q, qd_prev) = self.backend.joints();
        let frames = self.wam.frames(&q);
        let ssm = &self.config.ssm;
        let cap = if ssm.enabled {
            let radii = self.arm.link_radii;
            let limit = self.hands.limit(ssm, self.config.stop_decel, now, |p| {
                distance_to_arm(&frames, radii, p)
            });
            let cap = limit.speed.min(self.config.max_speed);
            self.limit = Some(limit);
            cap
        } else {
            self.config.max_speed
        };
        let release = self.release(now, &frames, &q);
        let (target, mode) = match (release, fresh) {
            (Some(v), _) if v.norm() > 0.0 => (v, ArmMode::Releasing),
            (Some(v), _) => (v, ArmMode::ProtectiveStop),
            (None, Some(ArmAction::Velocity(v))) => {
                let v = Vec3::from(v);
                let back = clamp_speed(v, self.retreat_cap());
                if cap < back.norm() && self.backs_away(now, &frames, &q, &back) {
                    (back, ArmMode::Moving)
                } else if cap == 0.0 && v.norm() > 0.0 {
                    (Vec3::zeros(), ArmMode::ProtectiveStop)
                } else {
                    (clamp_speed(v, cap), ArmMode::Moving)
                }
            }
            (None, Some(ArmAction::Hold)) => (Vec3::zeros(), ArmMode::Holding),
            (None, None) => (Vec3::zeros(), ArmMode::Stopping),
        };
        // Why the arm is not following commands: decided when it stops following, kept until a fresh one.
        if let Latch::AwaitingResume { why } = &self.latch {
            // Said once, not rebuilt every tick.
            if !matches!(&self.reason, Some(Fault::AwaitingResume { why: w }) if w == why) {
                self.reason = Some(Fault::AwaitingResume { why: why.clone() });
            }
        } else if self.config.ssm.enabled && self.limit.as_ref().is_some_and(|l| l.lost) {
            let people = self
                .hands
                .lost(&self.config.ssm, now)
                .into_iter()
                .take(LOST_LISTED_MAX)
                .map(|p| LostHand {
                    human: p.human,
                    position: p.position.into(),
                    unseen: p.unseen,
                })
                .collect();
            let overflow = self.hands.overflowed();
            self.reason = Some(Fault::PersonLost { people, overflow });
        } else if mode.is_protective() {
            let separation = self
                .limit
                .as_ref()
                .map(|l| l.separation)
                .filter(|d| d.is_finite());
            self.reason = Some(Fault::ProtectiveStop { separation });
        } else if fresh.is_some() {
            self.reason = None;
        } else if self.reason.is_none() {
            self.reason = Some(match &self.command {
                Some((env, _)) if env.body.expires < now => Fault::CommandExpired { seq: env.seq },
                Some((_, arrived)) if arrived.is_finite() => Fault::Watchdog {
                    silent_for: now - arrived,
                },
                // Before any command, and after an e-stop reset (which forgets the last one).
                Some(_) => Fault::EStopReset,
                None => Fault::NoCommandYet,
            });
        }
        // Ramp the tool velocity: stops (and a lower speed cap) at the stop deceleration, speed-ups at
        // the acceleration.
        let change = target - self.velocity;
        let limit = if target.norm() < self.velocity.norm() {
            self.config.stop_decel
        } else {
            self.config.accel
        } * dt;
        self.velocity += clamp_speed(change, limit);
        self.mode = if mode == ArmMode::Stopping && self.velocity.norm() == 0.0 {
            if awaiting {
                ArmMode::AwaitingResume
            } else {
                ArmMode::Holding
            }
        } else {
            mode
        };

        // Stopping and holding stop every joint, not only the tool: no posture motion then.
        let qd = if self.mode == ArmMode::Moving || self.velocity.norm() > 0.0 {
            let posture_gain = if self.mode == ArmMode::Moving {
                self.arm.posture_gain
            } else {
                0.0
            };
            let qd = self
                .controller(posture_gain)
                .joint_velocity(&frames, &q, &self.velocity);
            // The cap is on every part of the arm, not the tool alone: the posture pull may swing
            // the elbow or the wrist faster than the tool.
            let allowed = cap.max(target.norm()).max(self.velocity.norm());
            qd * self.whole_arm_scale(&frames, &q, &qd, allowed)
        } else {
            Joints::zeros()
        };
        let (q_next, qd) = JointLimiter {
            max_accel: self.arm.max_joint_accel,
        }
        .apply(&q, &qd_prev, qd, dt);
        self.backend.apply(&qd, &q_next, dt);
    }

    /// The release from a protective stop, whatever the command: once a freshly seen hand has been
    /// inside the protective distance at rest for `release_after` with the arm stopped for it, the
    /// tool backs away from every hand at the release speed, until that hand is
    /// [`RELEASE_CLEARANCE`] beyond the protective distance; then the arm holds, and commands are
    /// followed again under the monitor's cap. It goes at most [`RELEASE_TRAVEL`] from where it
    /// began; then the arm holds until the hand has gone. `None` when there is no release now.
    ///
    /// The direction is the candidate that gains the most separation over [`RETREAT_LOOKAHEAD`]:
    /// back along the tool's recent path, straight home, and the 26 directions of a cube; one
    /// that brings any place a person may be (tracked or lost, near or far) closer (a control
    /// period, 50 ms, and the ramp's turn ahead), takes a joint past its limit anywhere over the
    /// ramp and its turn, or gains less than [`RELEASE_GAIN`] of its motion is never taken. With
    /// none left the arm holds (a stop, counted in [`Driver::releases`]).
    fn release(&mut self, now: f64, frames: &Frames, q: &Joints) -> Option<Vec3> {
        let tool = frames.tool;
        if self
            .trail
            .back()
            .is_none_or(|&(at, _)| now - at >= TRAIL_STEP)
        {
            self.trail.push_back((now, tool));
            while self
                .trail
                .front()
                .is_some_and(|&(at, _)| now - at > TRAIL_LENGTH)
            {
                self.trail.pop_front();
            }
        }
        let ssm = &self.config.ssm;
        let limit = self.limit.as_ref()?;
        let speed = self.release_cap();
        let at_rest = ssm.protective_distance(0.0, self.config.stop_decel);
        // A freshly seen hand inside the protective distance, or a lost person whose reach has
        // come to the arm: a hand the arm itself occludes, tied under the held tool, is as
        // clamped as one the camera sees.
        let lost_near = ssm.release_lost && limit.lost && limit.separation < at_rest;
        let inside = limit.fresh_separation < at_rest || lost_near;
        // Gone: every place a hand may be, seen or not, clear of the arm, and nobody lost. A hand
        // unseen for a moment is not gone, or each blink would grant a new release's travel.
        let overflowed = self.hands.overflowed();
        let gone = !limit.lost && limit.separation >= at_rest + RELEASE_CLEARANCE;
        let awaiting = matches!(self.latch, Latch::AwaitingResume { .. });
        // Nor for a newcomer refused for room: nothing knows where they are.
        if !ssm.enabled || !ssm.release || speed == 0.0 || awaiting || overflowed {
            self.end_release();
            return None;
        }
        if gone {
            // The hand has gone: a release may begin again.
            self.release_spent = false;
        }
        if self.releasing {
            if gone {
                self.end_release();
                return None;
            }
            // Spent once what is left is what the ramp needs to stop in.
            let braking = self.velocity.norm_squared() / (2.0 * self.config.stop_decel);
            if self
                .release_from
                .is_some_and(|from| (tool - from).norm() + braking >= RELEASE_TRAVEL)
            {
                // Its travel spent: the arm holds where it is until the hand has gone.
                self.end_release();
                self.release_spent = true;
                return Some(Vec3::zeros());
            }
        } else if inside && limit.speed == 0.0 && !self.release_spent {
            let since = *self.held_since.get_or_insert(now);
            if now - since < ssm.release_after {
                return None;
            }
            self.releasing = true;
            self.release_from = Some(tool);
            self.releases += 1;
        } else {
            self.held_since = None;
            return None;
        }
        let threshold = RELEASE_GAIN * speed * RETREAT_LOOKAHEAD;
        if let Some(d) = self.release_direction
            && self
                .gain(now, frames, q, &(d * speed))
                .is_some_and(|gain| gain >= threshold)
        {
            return Some(d * speed);
        }
        let back = self.trail.front().map(|&(_, p)| p - tool);
        let home = self.wam.tool(&self.rest) - tool;
        let mut best: Option<(f64, Vec3)> = None;
        for d in back.into_iter().chain([home]).chain(cube_directions()) {
            let Some(d) = d.try_normalize(1e-9) else {
                continue;
            };
            let v = d * speed;
            if let Some(gain) = self.gain(now, frames, q, &v)
                && best.is_none_or(|(b, _)| gain > b)
            {
                best = Some((gain, v));
            }
        }
        match best {
            Some((gain, v)) if gain >= threshold => {
                self.release_direction = Some(v / speed);
                Some(v)
            }
            _ => {
                self.release_direction = None;
                self.release_blocked += 1;
                Some(Vec3::zeros())
            }
        }
    }

    fn end_release(&mut self) {
        (self.held_since, self.releasing, self.release_direction) = (None, false, None);
        self.release_from = None;
    }

    /// The factor that brings joint velocity `qd` from `q` down to where no point of the arm's
    /// capsule axes (nor the tool) moves faster than `allowed`, m/s (1 when none does). A point's
    /// speed is affine in where it sits on its axis, so an axis's fastest is an end; a surface point
    /// may move faster by the link's spin times its radius (4–6 cm), which this does not cap.
    fn whole_arm_scale(&self, frames: &Frames, q: &Joints, qd: &Joints, allowed: f64) -> f64 {
        const STEP: f64 = 1e-3;
        // When even the joints' speeds times their reach are within `allowed` (with room for the
        // difference quotient's rounding, 1e-12 m/s), so is every point: the factor is 1, and the
        // second pose is not needed.
        if self.wam.speed_bound(qd) * (1.0 + 1e-9) + 1e-9 <= allowed {
            return 1.0;
        }
        let next = self.wam.frames(&(q + qd * STEP));
        let radii = self.arm.link_radii;
        let fastest = link_capsules(frames, radii)
            .iter()
            .zip(link_capsules(&next, radii))
            .map(|(&(a, b, _), (a2, b2, _))| (a2 - a).norm().max((b2 - b).norm()))
            .chain([(next.tool - frames.tool).norm()])
            .fold(0.0, f64::max)
            / STEP;
        if fastest > allowed && fastest > 0.0 {
            allowed / fastest
        } else {
            1.0
        }
    }

    /// How much tool velocity `v` from `q` gains, over [`RETREAT_LOOKAHEAD`], on the closest place
    /// a hand may be at cell time `now`; `None` if it brings any place a person may be closer, or
    /// takes a joint past its limit over the ramp and its turn.
    fn gain(&self, now: f64, frames: &Frames, q: &Joints, v: &Vec3) -> Option<f64> {
        let qd = self.controller(0.0).joint_velocity(frames, q, v);
        // One control period ahead too: a link may dip toward a hand before it draws away. And as
        // far ahead as the ramp needs to turn the tool round: a direction is left only while it
        // still backs away, so the turn to the next does not go toward a hand.
        let soon = self.wam.frames(&(q + qd / self.config.rate_hz));
        let turn = self
            .wam
            .frames(&(q + qd * (2.0 * v.norm() / self.config.accel)));
        // Every joint within its limits over the whole ramp and its turn, not only the lookahead:
        // the motion is straight in joint space, so its far end is the one to check.
        let horizon = RETREAT_LOOKAHEAD.max(2.0 * v.norm() / self.config.accel);
        let far = q + qd * horizon;
        let within = far
            .iter()
            .zip(JOINT_LIMITS)
            .all(|(x, (lo, hi))| (lo..=hi).contains(x));
        if !within {
            return None;
        }
        let ahead = self.wam.frames(&(q + qd * RETREAT_LOOKAHEAD));
        let radii = self.arm.link_radii;
        // Never closer to any place a person may be, tracked or lost, near or far.
        let ssm = &self.config.ssm;
        let (mut closest_now, mut closest_then) = (f64::INFINITY, f64::INFINITY);
        for reach in self.hands.reaches(ssm, now) {
            let now = signed_distance_to_arm(frames, radii, &reach.position) - reach.radius;
            let then = signed_distance_to_arm(&ahead, radii, &reach.position) - reach.radius;
            let next = signed_distance_to_arm(&soon, radii, &reach.position) - reach.radius;
            let late = signed_distance_to_arm(&turn, radii, &reach.position) - reach.radius;
            if then < now || next < now || late < now {
                return None;
            }
            closest_now = closest_now.min(now);
            closest_then = closest_then.min(then);
        }
        Some(closest_then - closest_now)
    }

    /// How fast the arm releases itself: the release speed, and no more than the stale-tracking
    /// speed while some hand is stale.
    fn release_cap(&self) -> f64 {
        let ssm = &self.config.ssm;
        match &self.limit {
            Some(limit) if limit.stale => ssm.release_speed.min(ssm.stale_speed),
            Some(_) => ssm.release_speed,
            None => 0.0,
        }
    }

    /// How fast the arm may back away from the hands: the retreat speed, and no more than the
    /// stale-tracking speed while some hand is stale (0 with the monitor off: no retreat rule then).
    fn retreat_cap(&self) -> f64 {
        let ssm = &self.config.ssm;
        match &self.limit {
            Some(limit) if ssm.enabled && limit.stale => ssm.retreat_speed.min(ssm.stale_speed),
            Some(_) if ssm.enabled => ssm.retreat_speed,
            _ => 0.0,
        }
    }

    /// Whether tool velocity `v` from `q` backs the arm away: after `RETREAT_LOOKAHEAD` at `v`, no
    /// hand the protective distance at `v` covers (fresh or stale, at its last place) is closer to
    /// the arm, and the closest has gained at least half the tool's motion. Signed distances, so a
    /// hand inside a link counts by how deep.
    fn backs_away(&self, now: f64, frames: &Frames, q: &Joints, v: &Vec3) -> bool {
        let speed = v.norm();
        if speed == 0.0 {
            return false;
        }
        let ahead = q + self
            .controller(self.arm.posture_gain)
            .joint_velocity(frames, q, v)
            * RETREAT_LOOKAHEAD;
        let ahead = self.wam.frames(&ahead);
        let radii = self.arm.link_radii;
        let reach = self
            .config
            .ssm
            .protective_distance(speed, self.config.stop_decel);
        let mut closest: Option<(f64, f64)> = None;
        for hand in self.hands.reaches(&self.config.ssm, now) {
            let p = &hand.position;
            let now = signed_distance_to_arm(frames, radii, p) - hand.radius;
            if now > reach {
                continue;
            }
            let then = signed_distance_to_arm(&ahead, radii, p) - hand.radius;
            if then < now {
                return false;
            }
            if closest.is_none_or(|(c, _)| now < c) {
                closest = Some((now, then));
            }
        }
        closest.is_some_and(|(now, then)| then - now >= 0.5 * speed * RETREAT_LOOKAHEAD)
    }

    /// The Cartesian controller toward the rest posture, pulling there at `posture_gain`.
    fn controller(&self, posture_gain: f64) -> CartesianController<'_> {
        CartesianController {
            wam: &self.wam,
            damping: self.arm.damping,
            posture_gain,
            rest: self.rest,
        }
    }

    pub fn state(&self) -> RobotState {
        let (q, qd) = self.backend.joints();
        let frames = self.wam.frames(&q);
        let j = self.wam.position_jacobian(&frames);
        let tool_v = j * qd;
        RobotState {
            joints: q.into(),
            joint_velocities: qd.into(),
            tool: frames.tool.into(),
            tool_velocity: tool_v.into(),
            mode: self.mode,
            fault: self.reason.clone(),
            cmd_seq: self.command.as_ref().map_or(0, |(c, _)| c.seq),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::SimWam;
    use crate::wam::{JOINT_LIMITS, VELOCITY_LIMITS};

    fn sim_wam() -> SimWam {
        SimWam::at_home(&ArmConfig::default(), Vec3::new(0.3, 0.0, 0.05)).unwrap()
    }

    /// A driver without speed and separation monitoring: these tests are about commands.
    fn driver() -> Driver<SimWam> {
        let config = DriverConfig {
            ssm: SsmConfig {
                enabled: false,
                ..SsmConfig::default()
            },
            ..DriverConfig::default()
        };
        Driver::new(sim_wam(), ArmConfig::default(), config)
    }

    /// A planner that drives the tool straight at a hand, at the driver's top speed, every tick: the
    /// whole arm never comes closer to the hand than the protective distance at rest (less what one
    /// tick can add), and the arm ends in a protective stop. Then the hand moves away, the stop
    /// lifts; then tracking goes stale, and the arm slows to the stale speed.
    #[test]
    fn a_hostile_planner_cannot_bring_the_arm_inside_the_protective_distance() {
        let config = DriverConfig::default();
        let arm = ArmConfig::default();
        let ssm = config.ssm.clone();
        let floor = ssm.protective_distance(0.0, config.stop_decel);
        let radii = arm.link_radii;
        let mut d = Driver::new(sim_wam(), arm.clone(), config.clone());
        let wam = Wam::new(arm.tool_length);
        let h1: HumanId = "h1".parse().unwrap();
        let dt = 1.0 / 500.0;
        let mut t = 0.0;
        let mut seq = 0;
        let mut closest = f64::INFINITY;
        let mut approaches = vec![];
        // Hands at several places in front of the arm, each approached from the start.
        for hand in [
            Vec3::new(0.65, 0.0, 0.0),
            Vec3::new(0.55, -0.25, 0.05),
            Vec3::new(0.45, 0.2, -0.05),
        ] {
            for _ in 0..1500 {
                if (seq % 15) == 0 {
                    d.hand(&h1, hand, 1.0, t, t).unwrap(); // 33 Hz
                }
                seq += 1;
                let toward = (hand - d.tool()).normalize() * config.max_speed;
                let _ = d.command(t, cmd(seq, t, toward.into()));
                t += dt;
                d.tick(t, dt);
                let q = Joints::from(d.state().joints);
                closest = closest.min(distance_to_arm(&wam.frames(&q), radii, &hand));
            }
            approaches.push(closest);
            // It creeps toward the protective distance ever slower and never crosses it.
            let speed = Vec3::from(d.state().tool_velocity).norm();
            assert!(speed < 0.02, "{speed} m/s near the hand at {hand:?}");
            // The hand comes to the arm, inside the distance: a protective stop.
            let inside = d.tool() + Vec3::new(0.0, 0.0, 0.05);
            for _ in 0..100 {
                d.hand(&h1, inside, 1.0, t, t).unwrap();
                seq += 1;
                let toward = (inside - d.tool()).normalize() * config.max_speed;
                let _ = d.command(t, cmd(seq, t, toward.into()));
                t += dt;
                d.tick(t, dt);
            }
            assert_eq!(d.mode(), ArmMode::ProtectiveStop, "at {hand:?}");
            let why = d.state().fault;
            assert!(
                matches!(why, Some(Fault::ProtectiveStop { separation: Some(s) }) if s < 0.08),
                "the state says why: {why:?}"
            );
            assert!(Vec3::from(d.state().tool_velocity).norm() < 1e-9);
            // Back off: the hand leaves, the stop lifts.
            let away = Vec3::new(1.5, 0.0, 0.5);
            for _ in 0..500 {
                if (seq % 15) == 0 {
                    d.hand(&h1, away, 1.0, t, t).unwrap();
                }
                seq += 1;
                let _ = d.command(
                    t,
                    cmd(seq, t, (-0.1 * (hand - d.tool()).normalize()).into()),
                );
                t += dt;
                d.tick(t, dt);
            }
            assert_eq!(d.mode(), ArmMode::Moving);
        }
        assert!(
            closest >= floor - 0.002,
            "the arm came within {closest:.4} m of a hand; the protective distance at rest is {floor:.3} m"
        );
        // Tracking goes stale: the arm slows to the stale speed, not faster.
        for _ in 0..500 {
            seq += 1;
            let _ = d.command(t, cmd(seq, t, [0.0, 0.2, 0.0]));
            t += dt;
            d.tick(t, dt);
        }
        let speed = Vec3::from(d.state().tool_velocity).norm();
        assert!(d.limit().unwrap().stale);
        assert!(
            speed <= ssm.stale_speed + 1e-3,
            "{speed} m/s with stale tracking"
        );
        assert!(closest < floor + 0.02, "it does get near: {approaches:?}");
        eprintln!(
            "closest whole-arm distance to a hand: {closest:.4} m (protective distance at rest {floor:.3} m)"
        );
    }

    /// A hand put next to a stopped arm: commands toward it keep the protective stop, a command
    /// away from it moves the arm out at no more than the retreat speed, and the separation grows;
    /// with `retreat_speed = 0` the arm stays where it is, next to the hand.
    #[test]
    fn inside_the_protective_distance_the_arm_may_back_away_and_only_that() {
        let run = |retreat_speed: f64| {
            let mut config = DriverConfig::default();
            config.ssm.retreat_speed = retreat_speed;
            // The command's retreat alone: the release (tested below) would back away by itself.
            config.ssm.release_after = 1e9;
            let arm = ArmConfig::default();
            let mut d = Driver::new(sim_wam(), arm.clone(), config);
            let wam = Wam::new(arm.tool_length);
            let h1: HumanId = "h1".parse().unwrap();
            let hand = d.tool() + Vec3::new(0.0, 0.0, -0.05);
            let separation = |d: &Driver<SimWam>| {
                distance_to_arm(&wam.frames(&d.joints()), arm.link_radii, &hand)
            };
            let (dt, mut t, mut seq) = (1.0 / 500.0, 0.0, 0);
            let mut drive = |d: &mut Driver<SimWam>, v: [f64; 3], ticks: usize| {
                let mut fastest: f64 = 0.0;
                for _ in 0..ticks {
                    d.hand(&h1, hand, 1.0, t, t).unwrap();
                    seq += 1;
                    d.command(t, cmd(seq, t, v)).unwrap();
                    t += dt;
                    d.tick(t, dt);
                    fastest = fastest.max(Vec3::from(d.state().tool_velocity).norm());
                }
                fastest
            };
            let start = separation(&d);
            // Toward the hand, and across it (which would creep nearer): held.
            for v in [[0.0, 0.0, -0.2], [0.2, 0.0, 0.0], [0.0, 0.2, -0.01]] {
                drive(&mut d, v, 200);
                assert_eq!(d.mode(), ArmMode::ProtectiveStop, "{v:?}");
                assert!((separation(&d) - start).abs() < 1e-6, "{v:?}");
            }
            // Straight up, away from the hand below, for 0.5 s: still inside the protective
            // distance at rest (8 cm) at the retreat speed.
            let fastest = drive(&mut d, [0.0, 0.0, 0.3], 250);
            (start, separation(&d), fastest, d.mode())
        };
        let (start, end, fastest, mode) = run(0.1);
        // Less than 5 cm in 0.5 s: the cap holds for the elbow and the wrist too, not only the tool.
        assert!(
            end > start + 0.02,
            "backed away from {start:.3} m to {end:.3} m"
        );
        assert!(fastest <= 0.1 + 1e-3, "at {fastest} m/s");
        assert_eq!(mode, ArmMode::Moving);
        let (start, end, _, mode) = run(0.0);
        assert!(
            (end - start).abs() < 1e-6,
            "held next to the hand: {end:.3} m"
        );
        assert_eq!(mode, ArmMode::ProtectiveStop);
    }

    /// A planner that pushes the tool at `target` every tick, at the driver's top speed.
    fn push(d: &mut Driver<SimWam>, seq: u64, t: f64, target: Vec3) {
        let toward = (target - d.tool()).normalize() * d.config().max_speed;
        let _ = d.command(t, cmd(seq, t, toward.into()));
    }

    /// The whole arm's distance to `p`.
    fn arm_distance(d: &Driver<SimWam>, p: &Vec3) -> f64 {
        let arm = ArmConfig::default();
        distance_to_arm(
            &Wam::new(arm.tool_length).frames(&d.joints()),
            arm.link_radii,
            p,
        )
    }

    /// A hand seen 5 cm from the tool and then not again (occluded, as by the arm itself): whatever
    /// the planner asks, the arm never comes nearer to where the hand was. It does not creep into
    /// it once the hand goes stale; once the person is lost it backs away from them at most
    /// [`RELEASE_TRAVEL`], at the stale speed, and holds.
    #[test]
    fn a_hand_seen_next_to_the_tool_and_then_occluded_keeps_the_arm_stopped() {
        let mut d = Driver::new(sim_wam(), ArmConfig::default(), DriverConfig::default());
        let h1: HumanId = "h1".parse().unwrap();
        let hand = d.tool() + Vec3::new(0.05, 0.0, 0.0);
        let start = d.tool();
        let from = arm_distance(&d, &hand);
        let (dt, mut t) = (1.0 / 500.0, 0.0);
        d.hand(&h1, hand, 1.0, t, t).unwrap();
        let mut fastest = 0.0f64;
        for seq in 1..=5000 {
            // Toward the hand, then across it.
            let target = if seq < 1200 {
                hand
            } else {
                hand + Vec3::new(0.0, 0.3, 0.0)
            };
            push(&mut d, seq, t, target);
            t += dt;
            d.tick(t, dt);
            let moved = (d.tool() - start).norm();
            if t < 1.0 {
                assert!(moved < 1e-3, "the tool moved {moved:.4} m by {t:.2} s");
            }
            assert!(
                moved <= RELEASE_TRAVEL + 1e-3,
                "the tool moved {moved:.4} m by {t:.2} s"
            );
            let now = arm_distance(&d, &hand);
            assert!(
                now >= from - 1e-4,
                "nearer the hand: {now:.4} m from {from:.4} m at {t:.2} s"
            );
            fastest = fastest.max(Vec3::from(d.state().tool_velocity).norm());
        }
        let ssm = &d.config().ssm;
        assert!(fastest <= ssm.stale_speed + 1e-3, "{fastest} m/s");
        let limit = d.limit().unwrap();
        assert!(limit.lost && limit.speed == 0.0, "{limit:?}");
        assert_eq!(d.mode(), ArmMode::ProtectiveStop);
        assert!(
            arm_distance(&d, &hand) > from + 0.05,
            "backed away from the lost hand"
        );
        assert!(
            matches!(d.state().fault, Some(Fault::PersonLost { .. })),
            "{:?}",
            d.state().fault
        );
    }

    /// The same person seen near by one source and far by another, every tick (the far one last,
    /// or stamped older): the near one is never hidden, and the arm never comes nearer to it.
    #[test]
    fn a_far_sample_of_the_same_person_every_tick_does_not_release_a_near_one() {
        for far_stamp_lag in [0.0, 0.03] {
            let mut d = Driver::new(sim_wam(), ArmConfig::default(), DriverConfig::default());
            let h1: HumanId = "h1".parse().unwrap();
            let near = d.tool() + Vec3::new(0.06, 0.0, -0.02);
            let far = Vec3::new(1.5, 0.0, 0.5);
            let start = arm_distance(&d, &near);
            let (dt, mut t) = (1.0 / 500.0, 0.0);
            for seq in 1..=1500 {
                if seq % 15 == 1 {
                    d.hand(&h1, near, 1.0, t, t).unwrap();
                    d.hand(&h1, far, 1.0, t - far_stamp_lag, t).unwrap();
                }
                push(&mut d, seq, t, near);
                t += dt;
                d.tick(t, dt);
                let now = arm_distance(&d, &near);
                assert!(
                    now >= start - 1e-3,
                    "lag {far_stamp_lag}: the arm came from {start:.3} m to {now:.3} m of the near hand at {t:.2} s"
                );
            }
        }
    }

    /// A hand against the tool and a planner pushing into it: after `release_after` the driver
    /// backs the tool away by itself, at no more than the retreat speed, never toward a second hand
    /// above the tool (where backing away from the first would go), and then holds. Not while
    /// the driver awaits the operator's resume: then nothing moves.
    #[test]
    fn a_stop_with_a_hand_against_the_tool_ends_in_a_release_away_from_every_hand() {
        let config = DriverConfig::default();
        // Out of contact: the collision distance (8 cm) and 2 cm more. The protective distance at
        // rest (19 cm at ISO/TS 15066's 1.6 m/s) is farther than one release travels.
        let clear = 0.10;
        let mut d = Driver::new(sim_wam(), ArmConfig::default(), config.clone());
        let (h1, h2): (HumanId, HumanId) = ("h1".parse().unwrap(), "h2".parse().unwrap());
        let against = d.tool() + Vec3::new(0.0, 0.0, -0.03);
        let above = d.tool() + Vec3::new(0.0, 0.0, 0.15);
        let start = (arm_distance(&d, &against), arm_distance(&d, &above));
        let (dt, mut t) = (1.0 / 500.0, 0.0);
        let (mut fastest, mut closest_above, mut released_at) = (0.0f64, start.1, None);
        let (tool0, mut first_move, mut lowest_above) = (d.tool(), None, start.1);
        let (mut releasing, mut travelled) = (false, 0.0f64);
        for seq in 1..=2000 {
            if seq % 15 == 1 {
                d.hand(&h1, against, 1.0, t, t).unwrap();
                d.hand(&h2, above, 1.0, t, t).unwrap();
            }
            push(&mut d, seq, t, against);
            t += dt;
            d.tick(t, dt);
            fastest = fastest.max(Vec3::from(d.state().tool_velocity).norm());
            // The release (in the protective stop) never goes toward the second hand, but for
            // the ramp turning the tool from one direction to the next (micrometres); commands
            // under the monitor's cap may, as far as the protective distance allows.
            let above_now = arm_distance(&d, &above);
            releasing |= d.state().mode == ArmMode::Releasing;
            travelled = travelled.max((d.tool() - tool0).norm());
            if d.mode().is_protective() {
                assert!(
                    above_now >= closest_above - 2e-5,
                    "toward the second hand at {t:.3} s: {above_now:.6} m after {closest_above:.6} m"
                );
                lowest_above = lowest_above.min(above_now);
            }
            closest_above = above_now;
            if first_move.is_none() && (d.tool() - tool0).norm() > 1e-6 {
                first_move = Some(t);
            }
            if released_at.is_none() && arm_distance(&d, &against) >= clear {
                released_at = Some(t);
            }
        }
        let released_at = released_at.unwrap_or_else(|| {
            panic!(
                "the release never got the arm out: {:.4} m from the hand, releases {:?}, {:?}",
                arm_distance(&d, &against),
                d.releases(),
                d.mode()
            )
        });
        // 9 cm to go, partly sideways (straight up is toward the second hand), at 0.1 m/s.
        assert!(released_at < 2.5, "out at {released_at:.3} s");
        assert!(releasing, "the state said Releasing while it moved");
        assert!(
            travelled <= RELEASE_TRAVEL + 1e-3,
            "travelled {travelled:.3} m"
        );
        let first_move = first_move.expect("the arm moved");
        assert!(
            first_move >= config.ssm.release_after,
            "moved at {first_move:.3} s, before the release was due"
        );
        assert!(fastest <= config.ssm.release_speed + 1e-3, "{fastest} m/s");
        assert!(arm_distance(&d, &against) > start.0 + 0.03);
        assert!(
            lowest_above >= start.1 - 1e-4,
            "the release came to {lowest_above:.5} m of the second hand, from {:.5} m",
            start.1
        );
        let (releases, _) = d.releases();
        assert!(releases >= 1);

        // Awaiting the operator's resume, or e-stopped: the same hand holds the arm, and nothing
        // moves.
        let awaiting = Latch::AwaitingResume {
            why: "restarted".into(),
        };
        let engaged = Latch::Engaged {
            reason: "test".into(),
        };
        for latch in [awaiting, engaged] {
            let mut d =
                Driver::new(sim_wam(), ArmConfig::default(), config.clone()).with_latch(latch);
            let start = d.tool();
            for k in 0..1000 {
                if k % 15 == 0 {
                    d.hand(&h1, against, 1.0, t, t).unwrap();
                }
                t += dt;
                d.tick(t, dt);
            }
            assert!((d.tool() - start).norm() < 1e-9, "{:?}", d.latch());
            assert_eq!(d.releases().0, 0, "{:?}", d.latch());
        }
    }

    /// A hand that follows the tool wherever it releases to (a person leaning into it, or a sample
    /// anyone could put): the release goes at most [`RELEASE_TRAVEL`], keeps every joint within
    /// its limits, and then holds until the hand has gone. On main it followed without bound.
    #[test]
    fn a_release_travels_a_bounded_way_and_then_holds() {
        // Seen all along, and seen but for 0.4 s in every second (a blink granted a new release's
        // travel before the second reader caught it).
        for blinks in [false, true] {
            release_with_a_following_hand(blinks);
        }
    }

    fn release_with_a_following_hand(blinks: bool) {
        let config = DriverConfig::default();
        let mut d = Driver::new(sim_wam(), ArmConfig::default(), config.clone());
        let h1: HumanId = "h1".parse().unwrap();
        let tool0 = d.tool();
        let (dt, mut t) = (1.0 / 500.0, 0.0);
        let mut travelled = 0.0f64;
        let mut against = d.tool() + Vec3::new(0.0, 0.0, -0.03);
        for seq in 1..=5000 {
            let blinking = blinks && seq > 1000 && seq % 500 < 200;
            if seq % 15 == 1 && !blinking {
                against = d.tool() + Vec3::new(0.0, 0.0, -0.03);
                d.hand(&h1, against, 1.0, t, t).unwrap();
            }
            push(&mut d, seq, t, against);
            t += dt;
            d.tick(t, dt);
            travelled = travelled.max((d.tool() - tool0).norm());
            for (q, (lo, hi)) in d.joints().iter().zip(JOINT_LIMITS) {
                assert!((lo..=hi).contains(q), "joint at {q} outside [{lo}, {hi}]");
            }
        }
        assert!(d.releases().0 >= 1, "it released");
        assert!(
            travelled <= RELEASE_TRAVEL + 1e-3 && travelled > 0.5 * RELEASE_TRAVEL,
            "blinks {blinks}: travelled {travelled:.3} m"
        );
        assert!(d.mode().is_protective(), "held once spent");
        assert_eq!(
            d.releases().0,
            1,
            "blinks {blinks}: no second release while the hand stays"
        );
    }

    /// The monitor's cap holds for every capsule of the arm, not only the tool: a command that the
    /// posture pull turns into a fast elbow is slowed until no point of the arm is faster than the
    /// cap (the stale-tracking speed here).
    #[test]
    fn no_part_of_the_arm_moves_faster_than_the_cap() {
        let config = DriverConfig::default();
        let arm = ArmConfig::default();
        let wam = Wam::new(arm.tool_length);
        let mut d = Driver::new(sim_wam(), arm.clone(), config.clone());
        let (dt, mut t) = (1.0 / 500.0, 0.0);
        let points = |q: &Joints| {
            let f = wam.frames(q);
            let mut v: Vec<Vec3> = link_capsules(&f, arm.link_radii)
                .iter()
                .flat_map(|&(a, b, _)| [a, b])
                .collect();
            v.push(f.tool);
            v
        };
        let mut fastest = 0.0f64;
        for seq in 1..=1500 {
            // No hand tracked: the stale speed caps the arm.
            let v = if (seq / 250) % 2 == 0 {
                [0.0, 0.3, 0.0]
            } else {
                [0.0, -0.3, -0.1]
            };
            d.command(t, cmd(seq, t, v)).unwrap();
            let before = points(&d.joints());
            t += dt;
            d.tick(t, dt);
            let after = points(&d.joints());
            for (a, b) in before.iter().zip(&after) {
                fastest = fastest.max((b - a).norm() / dt);
            }
        }
        let cap = config.ssm.stale_speed;
        assert!(
            fastest <= cap * 1.02 + 1e-4,
            "a point of the arm at {fastest:.4} m/s, cap {cap}"
        );
        assert!(fastest > 0.5 * cap, "it moved: {fastest:.4} m/s");
    }

    fn cmd(seq: u64, stamp: f64, v: [f64; 3]) -> Envelope<ArmCommand> {
        Envelope {
            seq,
            stamp,
            body: ArmCommand {
                action: ArmAction::Velocity(v),
                expires: stamp + 0.05,
                hand_seq: None,
                belief_age: None,
                coalesced: 0,
                epoch: 0,
            },
        }
    }

    #[test]
    fn follows_fresh_commands_and_stops_within_the_watchdog_when_they_stop() {
        let mut d = driver();
        let dt = 1.0 / 500.0;
        let start = d.tool();
        // 1 s of commands at 100 Hz, ticks at 500 Hz.
        let mut t: f64 = 0.0;
        let mut seq = 0;
        while t < 1.0 {
            // A command every 5 ticks: 100 Hz.
            if seq == 0 || ((t * 500.0).round() as u64).is_multiple_of(5) {
                seq += 1;
                d.command(t, cmd(seq, t, [0.1, 0.0, 0.0])).unwrap();
            }
            t += dt;
            d.tick(t, dt);
        }
        assert_eq!(d.mode(), ArmMode::Moving);
        let moved = d.tool() - start;
        assert!(moved.x > 0.08 && moved.x < 0.11, "{moved:?}");
        // The planner goes silent: within watchdog + stopping time the arm is still.
        let silent_at = t;
        let mut stopped_at = None;
        while t < silent_at + 0.5 {
            t += dt;
            d.tick(t, dt);
            if stopped_at.is_none() && d.state().joint_velocities.iter().all(|&v| v == 0.0) {
                stopped_at = Some(t);
            }
        }
        let stopped = stopped_at.unwrap() - silent_at;
        // 50 ms watchdog + 0.1 m/s at 2 m/s² = 50 ms of deceleration, then the joints' own ramp to
        // zero at the joint acceleration limit (a few ticks).
        assert!(
            stopped <= 0.05 + 0.05 + 10.0 * dt,
            "stopped after {stopped} s"
        );
        assert!(
            stopped >= 0.05,
            "stopped before the watchdog expired: {stopped} s"
        );
        assert_eq!(d.mode(), ArmMode::Holding);
        // These commands expire when the watchdog fires (both 50 ms): either reason is right.
        let why = d.state().fault.unwrap();
        assert!(
            matches!(why, Fault::Watchdog { .. } | Fault::CommandExpired { .. }),
            "{why}"
        );
    }

    #[test]
    fn the_estop_stops_at_the_next_tick_stays_latched_and_a_reset_waits_for_the_resume() {
        let mut d = driver();
        let dt = 1.0 / 500.0;
        let mut t = 0.0;
        let mut seq = 0;
        let step = |d: &mut Driver<SimWam>, t: &mut f64, seq: &mut u64, command: bool| {
            if command {
                *seq += 1;
                let _ = d.command(*t, cmd(*seq, *t, [0.1, 0.0, 0.0]));
            }
            *t += dt;
            d.tick(*t, dt);
        };
        for _ in 0..250 {
            step(&mut d, &mut t, &mut seq, true);
        }
        assert_eq!(d.mode(), ArmMode::Moving);
        d.engage("operator");
        // One control period later every joint is at rest.
        step(&mut d, &mut t, &mut seq, false);
        let st = d.state();
        assert_eq!(st.mode, ArmMode::EStop);
        assert!(st.joint_velocities.iter().all(|&v| v == 0.0), "{st:?}");
        let operator = Fault::EStop {
            reason: "operator".into(),
        };
        assert_eq!(st.fault.as_ref(), Some(&operator));
        assert_eq!(operator.to_string(), "e-stop: operator");
        // A planner that keeps commanding is refused, and the arm does not move.
        let at = d.tool();
        for _ in 0..500 {
            seq += 1;
            assert!(matches!(
                d.command(t, cmd(seq, t, [0.1, 0.0, 0.0])),
                Err(CommandReject::EStopped { .. })
            ));
            t += dt;
            d.tick(t, dt);
        }
        assert_eq!((d.tool() - at).norm(), 0.0);
        // A second engage keeps the first reason.
        d.engage("again");
        assert_eq!(d.state().fault, Some(operator));
        // Only the operator's key resets, and a resume before the reset is refused.
        assert_eq!(
            d.estop(EStopAction::Reset, "", false),
            Err(EStopReject::NotOperator(EStopAction::Reset))
        );
        assert!(matches!(
            d.estop(EStopAction::Resume, "", true),
            Err(EStopReject::Latch(LatchReject::StillEngaged { .. }))
        ));
        assert!(d.estopped());
        // Reset: the arm holds and refuses every command, however long the planner commands.
        d.estop(EStopAction::Reset, "", true).unwrap();
        for _ in 0..500 {
            seq += 1;
            assert!(matches!(
                d.command(t, cmd(seq, t, [0.1, 0.0, 0.0])),
                Err(CommandReject::AwaitingResume { .. })
            ));
            t += dt;
            d.tick(t, dt);
        }
        assert_eq!(d.mode(), ArmMode::AwaitingResume);
        assert_eq!((d.tool() - at).norm(), 0.0);
        assert_eq!(
            d.state().fault.unwrap().to_string(),
            "e-stop reset; waiting for the operator's resume"
        );
        // A resume from anywhere but the operator's key is refused, and engages: whatever comes
        // on the e-stop key stops the arm.
        assert!(d.estop(EStopAction::Resume, "", false).is_err());
        assert!(d.latch().is_engaged(), "{:?}", d.latch());
        d.estop(EStopAction::Reset, "", true).unwrap();
        // Resume: the arm follows the next command, not one from before.
        d.estop(EStopAction::Resume, "", true).unwrap();
        step(&mut d, &mut t, &mut seq, false);
        assert_ne!(d.mode(), ArmMode::Moving);
        step(&mut d, &mut t, &mut seq, true);
        assert_eq!(d.mode(), ArmMode::Moving);
        assert_eq!(d.latch(), &Latch::Released);
    }

    /// What a driver starts from: latched if it was, else waiting for the operator, never moving.
    #[test]
    fn a_driver_starts_latched_if_it_was_and_otherwise_waits_for_the_resume() {
        let engaged = Latch::on_start(Latch::Engaged {
            reason: "op".into(),
        });
        assert!(engaged.is_engaged(), "{engaged:?}");
        // Restarted again: the reason says so once.
        assert_eq!(Latch::on_start(engaged.clone()), engaged);
        for kept in [
            Latch::Released,
            Latch::AwaitingResume {
                why: "e-stop reset".into(),
            },
        ] {
            let mut d = driver().with_latch(Latch::on_start(kept.clone()));
            let (dt, mut t) = (0.002, 0.0);
            for seq in 1..200 {
                assert!(d.command(t, cmd(seq, t, [0.1, 0.0, 0.0])).is_err());
                t += dt;
                d.tick(t, dt);
            }
            assert_eq!(d.mode(), ArmMode::AwaitingResume, "from {kept:?}");
        }
        let mut d = driver().with_latch(engaged);
        d.tick(0.002, 0.002);
        assert_eq!(d.mode(), ArmMode::EStop);
    }

    /// A restarted planner (a new epoch) is obeyed at once whatever its sequence numbers; the old
    /// epoch's late commands are refused; a huge sequence number locks nobody out.
    #[test]
    fn a_new_planner_epoch_is_obeyed_at_once_and_the_old_one_refused() {
        let mut d = driver();
        let with_epoch = |seq, t, epoch| {
            let mut c = cmd(seq, t, [0.0; 3]);
            c.body.epoch = epoch;
            c
        };
        d.command(1.0, with_epoch(u64::MAX, 1.0, 1)).unwrap();
        assert!(matches!(
            d.command(1.0, with_epoch(5, 1.0, 1)),
            Err(CommandReject::NotNewer { .. })
        ));
        // The restarted planner counts from 1 again.
        d.command(1.0, with_epoch(1, 1.0, 2)).unwrap();
        d.command(1.0, with_epoch(2, 1.0, 2)).unwrap();
        assert_eq!(
            d.command(1.0, with_epoch(u64::MAX, 1.0, 1)),
            Err(CommandReject::RetiredEpoch {
                seq: u64::MAX,
                epoch: 1
            })
        );
        assert_eq!(d.state().cmd_seq, 2);
    }

    #[test]
    fn stale_and_out_of_order_commands_are_refused() {
        let mut d = driver();
        d.command(1.0, cmd(5, 1.0, [0.0; 3])).unwrap();
        assert_eq!(
            d.command(1.0, cmd(5, 1.0, [0.0; 3])),
            Err(CommandReject::NotNewer { seq: 5, last: 5 })
        );
        assert!(matches!(
            d.command(1.0, cmd(3, 1.0, [0.0; 3])),
            Err(CommandReject::NotNewer { .. })
        ));
        assert!(matches!(
            d.command(2.0, cmd(6, 1.0, [0.0; 3])),
            Err(CommandReject::Expired { .. })
        ));
        assert_eq!(d.state().cmd_seq, 5);
    }

    #[test]
    fn limits_hold_whatever_the_command() {
        let mut d = driver();
        let dt = 1.0 / 500.0;
        let mut t = 0.0;
        for seq in 1..=3000 {
            // A hostile planner: huge, changing velocities.
            let v = if seq % 200 < 100 {
                [50.0, -30.0, 80.0]
            } else {
                [-60.0, 40.0, -90.0]
            };
            d.command(t, cmd(seq, t, v)).unwrap();
            t += dt;
            d.tick(t, dt);
            let s = d.state();
            for i in 0..7 {
                assert!(s.joint_velocities[i].abs() <= VELOCITY_LIMITS[i] + 1e-9);
                assert!(s.joints[i] >= JOINT_LIMITS[i].0 && s.joints[i] <= JOINT_LIMITS[i].1);
            }
            assert!(
                Vec3::from(s.tool_velocity).norm() <= 0.5 + 0.05,
                "{:?}",
                s.tool_velocity
            );
        }
    }

    /// A backend that can go stale, as a ROS 2 arm whose joint states stop.
    struct Flaky {
        arm: SimWam,
        stale: bool,
        applied: usize,
    }

    impl ArmBackend for Flaky {
        fn joints(&self) -> (Joints, Joints) {
            self.arm.joints()
        }
        fn apply(&mut self, qd: &Joints, q_next: &Joints, dt: f64) {
            self.applied += 1;
            self.arm.apply(qd, q_next, dt);
        }
        fn name(&self) -> &'static str {
            "flaky"
        }
        fn fault(&self) -> Option<String> {
            self.stale.then(|| "joint states stale".to_owned())
        }
    }

    #[test]
    fn a_faulty_arm_gets_nothing_and_then_waits_for_a_newer_command() {
        let config = DriverConfig {
            ssm: SsmConfig {
                enabled: false,
                ..SsmConfig::default()
            },
            ..DriverConfig::default()
        };
        let backend = Flaky {
            arm: sim_wam(),
            stale: false,
            applied: 0,
        };
        let mut d = Driver::new(backend, ArmConfig::default(), config);
        let dt = 0.002;
        let cmd = |seq, now: f64| Envelope {
            seq,
            stamp: now,
            body: ArmCommand {
                action: ArmAction::Velocity([0.1, 0.0, 0.0]),
                expires: now + 1.0,
                hand_seq: None,
                belief_age: None,
                coalesced: 0,
                epoch: 0,
            },
        };
        d.command(0.0, cmd(1, 0.0)).unwrap();
        d.tick(0.002, dt);
        assert_eq!(d.mode(), ArmMode::Moving);
        d.backend.stale = true;
        let applied = d.backend.applied;
        for k in 2..10 {
            d.tick(k as f64 * dt, dt);
        }
        assert_eq!(d.backend.applied, applied, "nothing applied while faulty");
        assert_eq!(d.mode(), ArmMode::Fault);
        assert!(matches!(d.state().fault, Some(Fault::Arm { .. })));
        d.backend.stale = false;
        d.tick(0.03, dt);
        assert_ne!(
            d.mode(),
            ArmMode::Moving,
            "the old command does not move it"
        );
        assert_eq!(d.state().fault, Some(Fault::NoCommandYet));
        d.command(0.03, cmd(2, 0.03)).unwrap();
        d.tick(0.032, dt);
        assert_eq!(d.mode(), ArmMode::Moving);
    }
}
