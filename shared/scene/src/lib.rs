//! # hrc-scene: the cell, from a strict TOML file
//!
//! The boxes and everything about the cell. The services read it (intent its predictor, the planner
//! its task and policies, the arm driver its arm, driver and monitor) and so does the simulator,
//! which adds nothing to it: one file describes the cell the study runs and the cell the stack runs.
//!
//! A file with only `[[goals]]` (each a `name` and a `position = [x, y, z]` in metres, robot base
//! frame) is a valid scene; every other section has defaults that reproduce the paper's cell.
//! Unknown keys are errors that name the file, line and column.
//!
//! ```toml
//! [[goals]]
//! name = "box1"
//! position = [0.60, -0.30, -0.30]
//!
//! restrictions = [["box1", "box1"]]    # (human goal, robot goal) pairs; default: each box with itself
//! precedence = [["human:*", "robot:*"], ["human:box1", "human:box2"]]   # tie before stamp; box1 first
//!
//! [predictor]                         # hrc_core::predict::PredictorConfig
//! model = "paper"                     # or "heading": the hand's heading is evidence too
//! beta = 25.0
//!
//! [robot.task]                        # hrc_core::task::TaskConfig
//! max_speed = 0.12
//!
//! [robot.driver.ssm]                  # hrc_arm::ssm::SsmConfig
//! enabled = true
//!
//! [[human.populations]]               # people::Population
//! name = "careless"
//! avoid_prob = [0.0, 0.0]
//!
//! [sim.tracker]                       # TrackerConfig
//! noise = [0.01, 0.03]
//!
//! [completion]                        # hrc_core::completion::CompletionConfig
//! enabled = true                      # intent infers ties from the hand track
//! ```

pub mod people;

pub use hrc_arm::{ArmConfig, DriverConfig};
pub use people::{HumanConfig, Population};

use hrc_core::Vec3;
use hrc_core::cost::{Attractor, Huber};
use hrc_core::policy::{Control, Hindsight, HindsightConfig, Policy, PolicyKind, PredictThenAct};
use hrc_core::precedence::{Agent, Cycle, Precedence, Task};
use hrc_core::predict::PredictorConfig;
use hrc_core::restrict::RestrictionSet;
use hrc_core::task::TaskConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;
use thiserror::Error;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    pub name: String,
    pub position: [f64; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PredictThenActConfig {
    /// Commit once a goal's probability reaches this.
    pub threshold: f64,
}

impl Default for PredictThenActConfig {
    fn default() -> Self {
        Self { threshold: 0.5 }
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    pub task: TaskConfig,
    pub cost: Huber,
    pub hindsight: HindsightConfig,
    pub predict_then_act: PredictThenActConfig,
    pub arm: ArmConfig,
    /// The arm driver: its loop, watchdog, ramps and speed and separation monitoring.
    pub driver: DriverConfig,
    /// The planner's timing: its rate, and when it holds for want of beliefs.
    pub planner: PlannerTiming,
}

/// The planner's timing (`[robot.planner]`): the planner service reads it, with flags as
/// overrides, as the arm driver reads `[robot.driver]`. The study ticks the planner every control
/// period (`sim.dt`), so it refuses a scene whose planner rate is another.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerTiming {
    /// Control rate, Hz; absent, once a control period (`1 / sim.dt`, [`Scene::planner_rate`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    /// With no belief newer than this (cell time) for a person, hold, s: the person's track is lost.
    pub belief_timeout: f64,
    /// A belief that is older than this when it arrives (cell time since its hand sample was
    /// measured) is late: counted, logged, and the arm holds until a timely one comes, s. The
    /// default is the time a hand reaching at 0.5 m/s takes to cross the occupied radius (0.1 m):
    /// an older belief may not yet know that a hand has reached a box.
    pub max_belief_age: f64,
    /// How long a command stays valid after it is sent, s.
    pub command_ttl: f64,
    /// A person with no belief for this long has left the cell: forgotten, so the arm no longer
    /// holds for them (until then it does, from `belief_timeout` on), s.
    pub forget_after: f64,
}

impl Default for PlannerTiming {
    fn default() -> Self {
        Self {
            rate_hz: None,
            belief_timeout: 0.5,
            max_belief_age: 0.2,
            command_ttl: 0.1,
            forget_after: 10.0,
        }
    }
}

impl PlannerTiming {
    /// The rate, if given, and every duration positive and finite.
    pub fn check(&self) -> Result<(), String> {
        let rate = self.rate_hz.map(|r| ("rate_hz", r));
        for (name, v) in rate.into_iter().chain([
            ("belief_timeout", self.belief_timeout),
            ("max_belief_age", self.max_belief_age),
            ("command_ttl", self.command_ttl),
            ("forget_after", self.forget_after),
        ]) {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "robot.planner.{name} = {v}: must be a positive number"
                ));
            }
        }
        Ok(())
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Control period, s.
    pub dt: f64,
    pub tracker: TrackerConfig,
    /// Hand to end-effector distance that counts as a collision, m.
    pub collision_distance: f64,
    /// A trial that has not finished by then is cut off and reported incomplete, s.
    pub max_trial_time: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            dt: 0.01,
            tracker: TrackerConfig::default(),
            collision_distance: 0.08,
            max_trial_time: 300.0,
        }
    }
}

/// The simulated hand tracker (`[sim.tracker]`). Ranges `[low, high]` are drawn once per trial;
/// write `[x, x]` for a fixed value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Frames per second (a Kinect: 30).
    pub rate: f64,
    /// Noise, standard deviation per axis, m.
    pub noise: [f64; 2],
    /// From the frame to its sample arriving, s. Samples carry the frame's time.
    pub latency: [f64; 2],
    /// How often a person's hand is lost, per minute of trial (0: never).
    pub dropouts_per_min: f64,
    /// How long a hand stays lost, s (drawn per dropout).
    pub dropout: [f64; 2],
}

impl Default for TrackerConfig {
    /// A good marker-based tracker: 4 mm noise, no latency, no dropouts.
    fn default() -> Self {
        Self {
            rate: 30.0,
            noise: [0.004, 0.004],
            latency: [0.0, 0.0],
            dropouts_per_min: 0.0,
            dropout: [0.1, 0.5],
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub goals: Vec<Goal>,
    /// (human goal, robot goal) pairs by name; absent: each goal restricted with itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restrictions: Option<Vec<[String; 2]>>,
    /// Task precedence: `[first, then]` pairs of `"agent:goal"` (`human:box1`, `robot:box1`; the
    /// goal `*` on both sides means every goal with itself). `then` starts only once `first` is done.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub precedence: Vec<[String; 2]>,
    #[serde(default)]
    pub predictor: PredictorConfig,
    #[serde(default)]
    pub robot: RobotConfig,
    #[serde(default)]
    pub human: HumanConfig,
    #[serde(default)]
    pub sim: SimConfig,
    /// Ties inferred from the hand track, for a cell with no simulator and no pedal to say them.
    #[serde(default)]
    pub completion: hrc_core::completion::CompletionConfig,
}

#[derive(Debug, Error)]
pub enum SceneError {
    #[error("cannot read scene {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("scene {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("scene {origin}: {message}")]
    Invalid { origin: String, message: String },
}

/// `[low, high]` finite, not negative, in order.
pub(crate) fn check_range(name: &str, [lo, hi]: [f64; 2]) -> Result<(), String> {
    if lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo <= hi {
        Ok(())
    } else {
        Err(format!(
            "{name} = [{lo}, {hi}] must be finite, not negative, low ≤ high"
        ))
    }
}

/// The paper's cell: four boxes in a row on the table between the person and the robot.
pub const DEFAULT_SCENE: &str = include_str!("../../../scenes/gift-wrapping.toml");

impl Default for Scene {
    fn default() -> Self {
        Scene::from_toml(DEFAULT_SCENE, "built-in gift-wrapping scene")
            .expect("the built-in scene is valid")
    }
}

impl Scene {
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
            path: origin.clone(),
            source,
        })?;
        Self::from_toml(&text, &origin)
    }

    /// The scene as TOML, every setting spelled out: what a recording attaches, so it says which
    /// scene ran even when flags changed the file's.
    pub fn to_toml(&self) -> String {
        // Every field is a number, a string, a bool or a table of them: TOML can hold them all.
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot write the scene as TOML: {e}\n"))
    }

    /// Parse and validate; `origin` names the source in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse {
            origin: origin.to_owned(),
            message: e.to_string(),
        })?;
        scene.validate().map_err(|message| SceneError::Invalid {
            origin: origin.to_owned(),
            message,
        })?;
        Ok(scene)
    }

    fn validate(&self) -> Result<(), String> {
        self.completion.check()?;
        self.robot.planner.check()?;
        self.precedence_order()?;
        if self.goals.is_empty() {
            return Err("a scene needs at least one [[goals]] entry".into());
        }
        for (i, g) in self.goals.iter().enumerate() {
            if g.name.is_empty() {
                return Err(format!("goal {} has an empty name", i + 1));
            }
            if self.goals[..i].iter().any(|o| o.name == g.name) {
                return Err(format!("goal name {:?} is used twice", g.name));
            }
            if !g.position.iter().all(|c| c.is_finite()) {
                return Err(format!("goal {:?} has a non-finite position", g.name));
            }
        }
        if let Some(pairs) = &self.restrictions {
            for [h, r] in pairs {
                for name in [h, r] {
                    if self.goal_index(name).is_none() {
                        return Err(format!("restriction names unknown goal {name:?}"));
                    }
                }
            }
        }
        let positive = [
            ("predictor.rest_radius", self.predictor.rest_radius),
            ("robot.task.max_speed", self.robot.task.max_speed),
            (
                "robot.task.arrive_tolerance",
                self.robot.task.arrive_tolerance,
            ),
            ("robot.task.decisiveness", self.robot.task.decisiveness),
            ("sim.dt", self.sim.dt),
            ("sim.tracker.rate", self.sim.tracker.rate),
            ("sim.collision_distance", self.sim.collision_distance),
            ("sim.max_trial_time", self.sim.max_trial_time),
        ];
        let non_negative = [
            ("predictor.beta", self.predictor.beta),
            ("predictor.rest_dwell", self.predictor.rest_dwell),
            ("robot.task.stamp_time", self.robot.task.stamp_time),
            ("robot.task.commit_radius", self.robot.task.commit_radius),
            (
                "robot.hindsight.occupied_radius",
                self.robot.hindsight.occupied_radius,
            ),
            (
                "robot.hindsight.contention_preference",
                self.robot.hindsight.contention_preference,
            ),
            ("predictor.dwell_cost", self.predictor.dwell_cost),
            ("predictor.heading_gain", self.predictor.heading_gain),
            ("predictor.heading_speed", self.predictor.heading_speed),
            ("predictor.heading_tau", self.predictor.heading_tau),
            (
                "sim.tracker.dropouts_per_min",
                self.sim.tracker.dropouts_per_min,
            ),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be a positive number, got {v}"));
            }
        }
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name} must be a non-negative number, got {v}"));
            }
        }
        for (name, range) in [
            ("sim.tracker.noise", self.sim.tracker.noise),
            ("sim.tracker.latency", self.sim.tracker.latency),
            ("sim.tracker.dropout", self.sim.tracker.dropout),
        ] {
            check_range(name, range)?;
        }
        if self.sim.dt >= self.robot.driver.watchdog {
            return Err(format!(
                "sim.dt ({} s) must be shorter than robot.driver.watchdog ({} s): the study commands \
                 the arm once a control tick, and the watchdog would stop it between commands",
                self.sim.dt, self.robot.driver.watchdog
            ));
        }
        if self.robot.task.commit_radius < self.robot.task.arrive_tolerance {
            return Err(format!(
                "robot.task.commit_radius ({}) must be at least robot.task.arrive_tolerance ({}): \
                 the robot could never commit to a box",
                self.robot.task.commit_radius, self.robot.task.arrive_tolerance
            ));
        }
        if !self.robot.task.home.iter().all(|c| c.is_finite()) {
            return Err("robot.task.home must be finite".into());
        }
        self.robot.driver.check().map_err(|e| e.to_string())?;
        self.human.check()?;
        for (name, v) in [
            (
                "robot.predict_then_act.threshold",
                self.robot.predict_then_act.threshold,
            ),
            (
                "robot.hindsight.commit_threshold",
                self.robot.hindsight.commit_threshold,
            ),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(format!("{name} must be a probability, got {v}"));
            }
        }
        Ok(())
    }

    /// The planner's rate, Hz: `robot.planner.rate_hz`, or once a control period (`1 / sim.dt`).
    pub fn planner_rate(&self) -> f64 {
        self.robot.planner.rate_hz.unwrap_or(1.0 / self.sim.dt)
    }

    pub fn goal_index(&self, name: &str) -> Option<usize> {
        self.goals.iter().position(|g| g.name == name)
    }

    pub fn goal_positions(&self) -> Vec<Vec3> {
        self.goals.iter().map(|g| Vec3::from(g.position)).collect()
    }

    pub fn restriction_set(&self) -> RestrictionSet {
        let n = self.goals.len();
        match &self.restrictions {
            None => RestrictionSet::same_goal(n),
            Some(pairs) => {
                let mut r = RestrictionSet::none(n, n);
                for [h, g] in pairs {
                    // Validated at load.
                    if let (Some(h), Some(g)) = (self.goal_index(h), self.goal_index(g)) {
                        r.restrict(h, g);
                    }
                }
                r
            }
        }
    }

    /// The task precedence the scene declares (none if it declares none).
    pub fn precedence(&self) -> Precedence {
        self.precedence_order()
            .unwrap_or_else(|_| Precedence::none(self.goals.len()))
    }

    fn precedence_order(&self) -> Result<Precedence, String> {
        let n = self.goals.len();
        let mut order = Precedence::none(n);
        let task = |s: &str| -> Result<(Agent, Option<usize>), String> {
            let (agent, goal) = s.split_once(':').ok_or_else(|| {
                format!("precedence task {s:?} must be \"agent:goal\" (human:box1, robot:*)")
            })?;
            let agent = match agent {
                "human" => Agent::Human,
                "robot" => Agent::Robot,
                _ => {
                    return Err(format!(
                        "precedence task {s:?}: the agent must be human or robot"
                    ));
                }
            };
            if goal == "*" {
                return Ok((agent, None));
            }
            let goal = self
                .goal_index(goal)
                .ok_or_else(|| format!("precedence task {s:?} names unknown goal {goal:?}"))?;
            Ok((agent, Some(goal)))
        };
        for [first, then] in &self.precedence {
            match (task(first)?, task(then)?) {
                ((a, Some(g)), (b, Some(h))) => {
                    order.add(Task { agent: a, goal: g }, Task { agent: b, goal: h })
                }
                ((a, None), (b, None)) => {
                    for g in 0..n {
                        order.add(Task { agent: a, goal: g }, Task { agent: b, goal: g });
                    }
                }
                _ => {
                    return Err(format!(
                        "precedence [{first:?}, {then:?}]: a goal `*` must be on both sides (every goal with itself)"
                    ));
                }
            }
        }
        order.check().map_err(|Cycle(t)| {
            format!(
                "precedence has a cycle through {}:{}: no order of work satisfies it",
                t.agent.name(),
                self.goals[t.goal].name
            )
        })?;
        Ok(order)
    }

    /// The first-order action of one goal, with the far-field speed from the task's decisiveness.
    pub fn attractor(&self) -> Attractor {
        Attractor::with_far_speed(
            self.robot.cost,
            self.robot.task.max_speed * self.robot.task.decisiveness,
        )
    }

    /// The policy for `kind`; `seed` fixes the control condition's order.
    pub fn policy(&self, kind: PolicyKind, seed: u64) -> Box<dyn Policy> {
        let attractor = self.attractor();
        match kind {
            PolicyKind::Hindsight => {
                Box::new(Hindsight::new(self.robot.hindsight.clone(), attractor))
            }
            PolicyKind::PredictThenAct => Box::new(PredictThenAct::new(
                self.robot.predict_then_act.threshold,
                attractor,
            )),
            PolicyKind::Control => Box::new(Control::seeded(self.goals.len(), seed, attractor)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scene_with_only_goals_is_valid_and_gets_defaults() {
        let s = Scene::from_toml(
            "[[goals]]\nname = \"a\"\nposition = [0.6, 0.0, -0.3]\n",
            "t",
        )
        .unwrap();
        assert_eq!(s.goals.len(), 1);
        assert_eq!(s.sim, SimConfig::default());
        assert!(s.restriction_set().is_restricted(0, 0));
    }

    #[test]
    fn unknown_keys_are_errors_with_line_numbers() {
        let text = "[[goals]]\nname = \"a\"\nposition = [0.6, 0.0, -0.3]\ncolour = \"red\"\n";
        let err = Scene::from_toml(text, "bad.toml").unwrap_err().to_string();
        assert!(
            err.contains("bad.toml") && err.contains("line 4") && err.contains("colour"),
            "{err}"
        );
        let text =
            "[[goals]]\nname = \"a\"\nposition = [0.6, 0.0, -0.3]\n[robot.task]\nmax_sped = 1.0\n";
        let err = Scene::from_toml(text, "bad.toml").unwrap_err().to_string();
        assert!(err.contains("line 5") && err.contains("max_sped"), "{err}");
    }

    #[test]
    fn semantic_errors_are_reported() {
        let dup = "[[goals]]\nname = \"a\"\nposition = [0, 0, 0]\n[[goals]]\nname = \"a\"\nposition = [1, 0, 0]\n";
        assert!(
            Scene::from_toml(dup, "t")
                .unwrap_err()
                .to_string()
                .contains("used twice")
        );
        let bad_r =
            "restrictions = [[\"a\", \"zz\"]]\n[[goals]]\nname = \"a\"\nposition = [0, 0, 0]\n";
        assert!(
            Scene::from_toml(bad_r, "t")
                .unwrap_err()
                .to_string()
                .contains("zz")
        );
        assert!(Scene::from_toml("goals = []\n", "t").is_err());
        let neg = "[[goals]]\nname = \"a\"\nposition = [0, 0, 0]\n[sim]\ndt = -1.0\n";
        assert!(
            Scene::from_toml(neg, "t")
                .unwrap_err()
                .to_string()
                .contains("sim.dt")
        );
    }

    #[test]
    fn bad_populations_and_trackers_are_reported() {
        let goals = "[[goals]]\nname = \"a\"\nposition = [0, 0, 0]\n";
        for (extra, says) in [
            (
                "[[human.populations]]\nname = \"x\"\nshare = 0.0\n",
                "share",
            ),
            (
                "[[human.populations]]\nname = \"x\"\navoid_prob = [0.5, 1.5]\n",
                "avoid_prob",
            ),
            (
                "[[human.populations]]\nname = \"x\"\n[[human.populations]]\nname = \"x\"\n",
                "twice",
            ),
            ("[human]\npopulations = []\n", "at least one population"),
            (
                "[sim.tracker]\nlatency = [0.06, 0.03]\n",
                "sim.tracker.latency",
            ),
            ("[robot.driver]\nwatchdog = 0.0\n", "robot.driver.watchdog"),
            (
                "[robot.driver.ssm]\nretreat_speed = -1.0\n",
                "retreat_speed",
            ),
            ("[robot.task]\ncommit_radius = 0.001\n", "commit_radius"),
        ] {
            let err = Scene::from_toml(&format!("{goals}{extra}"), "t")
                .unwrap_err()
                .to_string();
            assert!(err.contains(says), "{extra}: {err}");
        }
    }

    #[test]
    fn every_shipped_scene_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
                let again = Scene::from_toml(&scene.to_toml(), "to_toml")
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert_eq!(
                    again,
                    scene,
                    "{} round-trips through to_toml",
                    path.display()
                );
                n += 1;
            }
        }
        assert!(n >= 2, "found {n} scenes in {}", dir.display());
        assert_eq!(Scene::default().goals.len(), 4);
    }
}
