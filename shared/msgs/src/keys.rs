//! Every key expression of the stack, built from validated ids, and parsed back.
//!
//! | key | from → to | message |
//! |---|---|---|
//! | `hrc/{cell}/human/{human}/hand` | perception → intent, observers | [`HandSample`](crate::msg::HandSample) |
//! | `hrc/{cell}/tracker/{human}/hand` | an external tracker → perception | JSON, [`TrackerJson`](crate::msg::TrackerJson) |
//! | `hrc/{cell}/scene/goals` | scene → all (late joiners get the last) | [`GoalSet`](crate::msg::GoalSet) |
//! | `hrc/{cell}/belief/{human}` | intent → planner, observers; also a queryable | [`BeliefMsg`](crate::msg::BeliefMsg) |
//! | `hrc/{cell}/robot/{arm}/state` | arm driver → planner, perception, observers | [`RobotState`](crate::msg::RobotState) |
//! | `hrc/{cell}/robot/{arm}/cmd` | planner → arm driver | [`ArmCommand`](crate::msg::ArmCommand) |
//! | `hrc/{cell}/robot/{arm}/estop` | any authorised client → arm driver: engage only | [`EStopMsg`](crate::msg::EStopMsg) |
//! | `hrc/{cell}/robot/{arm}/operator` | the operator alone → arm driver: reset, resume (and engage) | [`EStopMsg`](crate::msg::EStopMsg) |
//! | `hrc/{cell}/task/events` | planner, perception, intent → observers | [`TaskEventMsg`](crate::msg::TaskEventMsg) |
//! | `hrc/{cell}/task/input` | a console, pedal or button → intent | JSON, [`TaskInputJson`](crate::msg::TaskInputJson) |
//! | `hrc/{cell}/sim/truth` | a simulated source → recorders (ground truth for the metrics) | [`SimTruth`](crate::msg::SimTruth) |
//! | `hrc/{cell}/clock` | the clock source → all (accelerated simulation time) | [`ClockTick`](crate::msg::ClockTick) |
//! | `hrc/{cell}/alive/{service}/{instance}` | liveliness tokens | — |

use crate::ids::{ArmId, CellId, HumanId, InstanceId, Service};

/// The keys of one cell.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Keys {
    cell: CellId,
    prefix: String,
}

/// A parsed key of this cell.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Key {
    Hand(HumanId),
    Tracker(HumanId),
    Goals,
    Belief(HumanId),
    RobotState(ArmId),
    RobotCmd(ArmId),
    EStop(ArmId),
    Operator(ArmId),
    TaskEvents,
    TaskInput,
    Clock,
    SimTruth,
    Alive(Service, InstanceId),
}

/// Whether a recorded sample of a key may be put again into another cell (`hrc data replay`): an
/// allow-list over the kind of key, so a key nobody thought about is never sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Replay {
    /// What perception and inference said: hands, trackers' JSON, goals, beliefs, task events,
    /// the simulation's truth.
    Yes,
    /// The arm's own keys (its state and commands) and the clock: only when the replay stands in
    /// for the arm and the clock, with no arm driver in the target cell.
    WithArm,
    /// Never: an e-stop or the operator's reset, resume and clear (a recording is no authority
    /// over an arm), a console's task input (it would mark goals done), liveliness (presence is
    /// not a sample).
    Never,
}

impl Key {
    /// Whether a recorded sample of this key may be replayed.
    pub fn replay(&self) -> Replay {
        match self {
            Key::Hand(_)
            | Key::Tracker(_)
            | Key::Goals
            | Key::Belief(_)
            | Key::TaskEvents
            | Key::SimTruth => Replay::Yes,
            Key::RobotState(_) | Key::RobotCmd(_) | Key::Clock => Replay::WithArm,
            Key::EStop(_) | Key::Operator(_) | Key::TaskInput | Key::Alive(..) => Replay::Never,
        }
    }
}

impl Keys {
    pub fn new(cell: &CellId) -> Self {
        Self {
            cell: cell.clone(),
            prefix: format!("hrc/{cell}"),
        }
    }

    pub fn cell(&self) -> &CellId {
        &self.cell
    }

    /// `hrc/{cell}`: every key of this cell starts with it and a `/`.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    pub fn hand(&self, human: &HumanId) -> String {
        format!("{}/human/{human}/hand", self.prefix)
    }
    /// Every person's hand.
    pub fn hands(&self) -> String {
        format!("{}/human/*/hand", self.prefix)
    }
    pub fn tracker(&self, human: &HumanId) -> String {
        format!("{}/tracker/{human}/hand", self.prefix)
    }
    pub fn trackers(&self) -> String {
        format!("{}/tracker/*/hand", self.prefix)
    }
    pub fn goals(&self) -> String {
        format!("{}/scene/goals", self.prefix)
    }
    pub fn belief(&self, human: &HumanId) -> String {
        format!("{}/belief/{human}", self.prefix)
    }
    pub fn beliefs(&self) -> String {
        format!("{}/belief/*", self.prefix)
    }
    pub fn robot_state(&self, arm: &ArmId) -> String {
        format!("{}/robot/{arm}/state", self.prefix)
    }
    pub fn robot_states(&self) -> String {
        format!("{}/robot/*/state", self.prefix)
    }
    pub fn robot_cmd(&self, arm: &ArmId) -> String {
        format!("{}/robot/{arm}/cmd", self.prefix)
    }
    pub fn estop(&self, arm: &ArmId) -> String {
        format!("{}/robot/{arm}/estop", self.prefix)
    }
    /// The operator's key of an arm: e-stop resets and resumes (the router lets only the operator
    /// put here).
    pub fn operator(&self, arm: &ArmId) -> String {
        format!("{}/robot/{arm}/operator", self.prefix)
    }
    pub fn task_events(&self) -> String {
        format!("{}/task/events", self.prefix)
    }
    pub fn task_input(&self) -> String {
        format!("{}/task/input", self.prefix)
    }
    pub fn sim_truth(&self) -> String {
        format!("{}/sim/truth", self.prefix)
    }
    /// Everything of this cell (a recorder's subscription).
    pub fn all(&self) -> String {
        format!("{}/**", self.prefix)
    }
    pub fn clock(&self) -> String {
        format!("{}/clock", self.prefix)
    }
    pub fn alive(&self, service: Service, instance: &InstanceId) -> String {
        format!("{}/alive/{service}/{instance}", self.prefix)
    }
    /// Every instance of one service.
    pub fn alive_service(&self, service: Service) -> String {
        format!("{}/alive/{service}/*", self.prefix)
    }
    pub fn alive_all(&self) -> String {
        format!("{}/alive/**", self.prefix)
    }

    /// The key a parsed [`Key`] came from: [`Self::parse`] backwards.
    pub fn render(&self, key: &Key) -> String {
        match key {
            Key::Hand(h) => self.hand(h),
            Key::Tracker(h) => self.tracker(h),
            Key::Goals => self.goals(),
            Key::Belief(h) => self.belief(h),
            Key::RobotState(a) => self.robot_state(a),
            Key::RobotCmd(a) => self.robot_cmd(a),
            Key::EStop(a) => self.estop(a),
            Key::Operator(a) => self.operator(a),
            Key::TaskEvents => self.task_events(),
            Key::TaskInput => self.task_input(),
            Key::Clock => self.clock(),
            Key::SimTruth => self.sim_truth(),
            Key::Alive(s, i) => self.alive(*s, i),
        }
    }

    /// What a concrete key of this cell is; `None` for another cell's keys, wildcards and anything
    /// not in the table.
    pub fn parse(&self, key: &str) -> Option<Key> {
        let rest = key.strip_prefix(self.prefix.as_str())?.strip_prefix('/')?;
        let parts: Vec<&str> = rest.split('/').collect();
        Some(match parts.as_slice() {
            ["human", h, "hand"] => Key::Hand(h.parse().ok()?),
            ["tracker", h, "hand"] => Key::Tracker(h.parse().ok()?),
            ["scene", "goals"] => Key::Goals,
            ["belief", h] => Key::Belief(h.parse().ok()?),
            ["robot", a, "state"] => Key::RobotState(a.parse().ok()?),
            ["robot", a, "cmd"] => Key::RobotCmd(a.parse().ok()?),
            ["robot", a, "estop"] => Key::EStop(a.parse().ok()?),
            ["robot", a, "operator"] => Key::Operator(a.parse().ok()?),
            ["task", "events"] => Key::TaskEvents,
            ["task", "input"] => Key::TaskInput,
            ["clock"] => Key::Clock,
            ["sim", "truth"] => Key::SimTruth,
            ["alive", s, i] => Key::Alive(s.parse().ok()?, i.parse().ok()?),
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_parses_back_and_other_cells_do_not() {
        let keys = Keys::new(&"lab-a".parse().unwrap());
        let h: HumanId = "h1".parse().unwrap();
        let a: ArmId = "wam".parse().unwrap();
        let i: InstanceId = "host-2".parse().unwrap();
        let cases = [
            (keys.hand(&h), Key::Hand(h.clone())),
            (keys.tracker(&h), Key::Tracker(h.clone())),
            (keys.goals(), Key::Goals),
            (keys.belief(&h), Key::Belief(h.clone())),
            (keys.robot_state(&a), Key::RobotState(a.clone())),
            (keys.robot_cmd(&a), Key::RobotCmd(a.clone())),
            (keys.task_events(), Key::TaskEvents),
            (keys.task_input(), Key::TaskInput),
            (keys.clock(), Key::Clock),
            (keys.sim_truth(), Key::SimTruth),
            (keys.estop(&a), Key::EStop(a.clone())),
            (keys.operator(&a), Key::Operator(a.clone())),
            (
                keys.alive(Service::ArmDriver, &i),
                Key::Alive(Service::ArmDriver, i.clone()),
            ),
        ];
        for (key, want) in cases {
            assert_eq!(keys.parse(&key), Some(want), "{key}");
        }
        assert_eq!(keys.hand(&h), "hrc/lab-a/human/h1/hand");
        assert_eq!(
            keys.alive(Service::ArmDriver, &i),
            "hrc/lab-a/alive/arm-driver/host-2"
        );
        let other = Keys::new(&"lab-b".parse().unwrap());
        assert_eq!(other.parse(&keys.hand(&h)), None);
        assert_eq!(keys.parse("hrc/lab-a2/clock"), None);
        assert_eq!(
            keys.parse(&keys.hands()),
            None,
            "wildcards are not concrete keys"
        );
        assert_eq!(keys.parse("hrc/lab-a/human/H!/hand"), None);
        assert_eq!(keys.parse("hrc/lab-a/robot/wam/state/extra"), None);
    }
}
