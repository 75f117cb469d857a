//! The cell's dataflow, in one table: which topics each role on the bus takes and puts.
//!
//! A role is a user of the cell's router (`deploy/zenoh/router.json5`): the four services, the
//! ROS 2 bridge, and the other clients a lab runs (a tracker, a console, the operator's tools, the
//! simulation clock, observers). [`FLOWS`] says, for each, what it subscribes to ([`Flow::takes`]),
//! what it publishes ([`Flow::puts`]) and what it answers queries on ([`Flow::answers`]); every
//! service also puts its own liveliness token, `hrc/{cell}/alive/{service}/{instance}`.
//!
//! The table is checked both ways: hrc-node refuses to declare a publisher, a queryable or a
//! subscriber a service's row does not name, and a test holds the router's access control to the
//! table (a put the ACL refuses, or one it allows that no row names, fails it).

use crate::ids::Service;
use crate::keys::Key;

/// A kind of key of the cell: a [`Key`] without its ids.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Topic {
    Hand,
    Tracker,
    Goals,
    Belief,
    RobotState,
    RobotCmd,
    EStop,
    Operator,
    TaskEvents,
    TaskInput,
    Clock,
    SimTruth,
}

impl Topic {
    pub const ALL: [Topic; 12] = [
        Topic::Hand,
        Topic::Tracker,
        Topic::Goals,
        Topic::Belief,
        Topic::RobotState,
        Topic::RobotCmd,
        Topic::EStop,
        Topic::Operator,
        Topic::TaskEvents,
        Topic::TaskInput,
        Topic::Clock,
        Topic::SimTruth,
    ];

    /// Every key of this topic in any cell, as a key expression (`*` for each id), as the router's
    /// access control writes it.
    pub fn pattern(self) -> &'static str {
        match self {
            Topic::Hand => "hrc/*/human/*/hand",
            Topic::Tracker => "hrc/*/tracker/*/hand",
            Topic::Goals => "hrc/*/scene/goals",
            Topic::Belief => "hrc/*/belief/*",
            Topic::RobotState => "hrc/*/robot/*/state",
            Topic::RobotCmd => "hrc/*/robot/*/cmd",
            Topic::EStop => "hrc/*/robot/*/estop",
            Topic::Operator => "hrc/*/robot/*/operator",
            Topic::TaskEvents => "hrc/*/task/events",
            Topic::TaskInput => "hrc/*/task/input",
            Topic::Clock => "hrc/*/clock",
            Topic::SimTruth => "hrc/*/sim/truth",
        }
    }

    /// The topic of a key expression of any cell whose ids may be `*` (a service subscribes to
    /// every person's hands at once); `None` for liveliness keys and anything not in the table.
    pub fn of_expr(expr: &str) -> Option<Topic> {
        let parts: Vec<&str> = expr.strip_prefix("hrc/")?.split('/').collect();
        let [_cell, rest @ ..] = parts.as_slice() else {
            return None;
        };
        Topic::ALL.into_iter().find(|t| {
            let want: Vec<&str> = t.pattern().split('/').skip(2).collect();
            want.len() == rest.len() && want.iter().zip(rest).all(|(w, r)| *w == "*" || w == r)
        })
    }

    /// The topic of a parsed key; `None` for a liveliness token.
    pub fn of(key: &Key) -> Option<Topic> {
        Some(match key {
            Key::Hand(_) => Topic::Hand,
            Key::Tracker(_) => Topic::Tracker,
            Key::Goals => Topic::Goals,
            Key::Belief(_) => Topic::Belief,
            Key::RobotState(_) => Topic::RobotState,
            Key::RobotCmd(_) => Topic::RobotCmd,
            Key::EStop(_) => Topic::EStop,
            Key::Operator(_) => Topic::Operator,
            Key::TaskEvents => Topic::TaskEvents,
            Key::TaskInput => Topic::TaskInput,
            Key::Clock => Topic::Clock,
            Key::SimTruth => Topic::SimTruth,
            Key::Alive(..) => return None,
        })
    }
}

/// A user of the cell's router: a service, or another client a lab runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    Perception,
    Intent,
    Planner,
    ArmDriver,
    /// The ROS 2 bridge (`hrc-ros2`), and any ROS 2 node that logs in as `ros2`.
    Ros2,
    /// The simulation clock's source.
    Clock,
    /// A live tracker feeding perception.
    Tracker,
    /// A console, pedal or tablet that marks goals done.
    Console,
    /// People and tools at a console: `hrc estop`, `hrc cell clear`, the view's buttons.
    Operator,
    /// Dashboards, loggers, recorders, health checks: read only.
    Observer,
}

impl Role {
    pub const ALL: [Role; 10] = [
        Role::Perception,
        Role::Intent,
        Role::Planner,
        Role::ArmDriver,
        Role::Ros2,
        Role::Clock,
        Role::Tracker,
        Role::Console,
        Role::Operator,
        Role::Observer,
    ];

    /// The user name it logs in with.
    pub fn user(self) -> &'static str {
        match self {
            Role::Perception => "perception",
            Role::Intent => "intent",
            Role::Planner => "planner",
            Role::ArmDriver => "arm-driver",
            Role::Ros2 => "ros2",
            Role::Clock => "clock",
            Role::Tracker => "tracker",
            Role::Console => "console",
            Role::Operator => "operator",
            Role::Observer => "observer",
        }
    }

    /// The service it is, if it is one (and so puts a liveliness token).
    pub fn service(self) -> Option<Service> {
        Some(match self {
            Role::Perception => Service::Perception,
            Role::Intent => Service::Intent,
            Role::Planner => Service::Planner,
            Role::ArmDriver => Service::ArmDriver,
            Role::Ros2 => Service::Ros2,
            _ => return None,
        })
    }

    /// Its row of [`FLOWS`].
    pub fn flow(self) -> &'static Flow {
        // FLOWS has one row per role, in Role::ALL's order (a test holds it).
        &FLOWS[self as usize]
    }
}

impl From<Service> for Role {
    fn from(s: Service) -> Self {
        match s {
            Service::Perception => Role::Perception,
            Service::Intent => Role::Intent,
            Service::Planner => Role::Planner,
            Service::ArmDriver => Role::ArmDriver,
            Service::Ros2 => Role::Ros2,
        }
    }
}

/// What a role does with a key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    Take,
    Put,
    Answer,
}

impl Access {
    pub fn verb(self) -> &'static str {
        match self {
            Access::Take => "take",
            Access::Put => "put",
            Access::Answer => "answer queries on",
        }
    }
}

/// What one role takes, puts and answers.
#[derive(Debug)]
pub struct Flow {
    pub role: Role,
    /// What it subscribes to. Everyone the router lets in may read everything (a dashboard, a
    /// recorder); this is what the role's own code acts on.
    pub takes: &'static [Topic],
    pub puts: &'static [Topic],
    /// What it answers queries on.
    pub answers: &'static [Topic],
}

impl Flow {
    pub fn takes(&self, t: Topic) -> bool {
        self.takes.contains(&t)
    }
    pub fn puts(&self, t: Topic) -> bool {
        self.puts.contains(&t)
    }
    pub fn answers(&self, t: Topic) -> bool {
        self.answers.contains(&t)
    }
    pub fn allows(&self, access: Access, t: Topic) -> bool {
        match access {
            Access::Take => self.takes(t),
            Access::Put => self.puts(t),
            Access::Answer => self.answers(t),
        }
    }
}

use Topic::*;

/// Every role that feeds or moves the arm may also stop it, as any station may (ISO 13850): the
/// e-stop key engages only, so it is no authority over the arm's motion. The operator alone holds
/// the operator's key (reset, resume, clear).
pub const FLOWS: [Flow; 10] = [
    Flow {
        role: Role::Perception,
        // Robot state and the robot's events reach the simulated people; the tracker's JSON, a
        // live source.
        takes: &[RobotState, TaskEvents, Tracker, Clock],
        // The simulated people tie boxes (task events) and their truth goes to recorders.
        puts: &[Hand, Goals, TaskEvents, SimTruth, EStop],
        answers: &[],
    },
    Flow {
        role: Role::Intent,
        takes: &[Hand, Goals, TaskEvents, TaskInput, Clock],
        // A console's "done" becomes a task event.
        puts: &[Belief, TaskEvents, EStop],
        answers: &[Belief],
    },
    Flow {
        role: Role::Planner,
        takes: &[Belief, RobotState, TaskEvents, Goals, Clock],
        puts: &[RobotCmd, TaskEvents, EStop],
        answers: &[],
    },
    Flow {
        role: Role::ArmDriver,
        takes: &[RobotCmd, EStop, Operator, Hand, Clock],
        puts: &[RobotState, EStop],
        answers: &[],
    },
    Flow {
        role: Role::Ros2,
        // Hands both ways: a ROS 2 tracker's into the cell, the cell's out to ROS 2.
        takes: &[RobotState, Hand, Belief, TaskEvents, Clock],
        puts: &[Hand, EStop],
        answers: &[],
    },
    Flow {
        role: Role::Clock,
        takes: &[],
        puts: &[Clock, EStop],
        answers: &[],
    },
    Flow {
        role: Role::Tracker,
        takes: &[],
        puts: &[Tracker, EStop],
        answers: &[],
    },
    Flow {
        role: Role::Console,
        takes: &[],
        puts: &[TaskInput, EStop],
        answers: &[],
    },
    Flow {
        role: Role::Operator,
        takes: &[RobotState, Belief],
        puts: &[TaskInput, EStop, Operator],
        answers: &[],
    },
    Flow {
        role: Role::Observer,
        takes: &Topic::ALL,
        puts: &[],
        answers: &[],
    },
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ArmId, HumanId, InstanceId, Keys};

    #[test]
    fn one_row_per_role_in_order() {
        for (i, role) in Role::ALL.into_iter().enumerate() {
            assert_eq!(FLOWS[i].role, role);
            assert_eq!(role.flow().role, role);
        }
    }

    /// The patterns are the keys [`Keys`] builds, with `*` for each id: a key and its pattern
    /// cannot drift apart.
    #[test]
    fn every_key_has_its_topic_and_its_pattern() {
        let keys = Keys::new(&"lab-a".parse().unwrap());
        let h: HumanId = "h1".parse().unwrap();
        let a: ArmId = "wam".parse().unwrap();
        let cases = [
            (Key::Hand(h.clone()), Hand),
            (Key::Tracker(h.clone()), Tracker),
            (Key::Goals, Goals),
            (Key::Belief(h.clone()), Belief),
            (Key::RobotState(a.clone()), RobotState),
            (Key::RobotCmd(a.clone()), RobotCmd),
            (Key::EStop(a.clone()), EStop),
            (Key::Operator(a.clone()), Operator),
            (Key::TaskEvents, TaskEvents),
            (Key::TaskInput, TaskInput),
            (Key::Clock, Clock),
            (Key::SimTruth, SimTruth),
        ];
        assert_eq!(cases.len(), Topic::ALL.len());
        for (key, topic) in cases {
            let rendered = keys.render(&key);
            assert_eq!(Topic::of(&key), Some(topic));
            assert_eq!(Topic::of_expr(&rendered), Some(topic), "{rendered}");
            let with_stars: String = rendered
                .split('/')
                .enumerate()
                .map(|(i, p)| {
                    if i == 1 || p == "h1" || p == "wam" {
                        "*"
                    } else {
                        p
                    }
                })
                .collect::<Vec<_>>()
                .join("/");
            assert_eq!(with_stars, topic.pattern());
        }
        // Wildcards in an id's place, as subscriptions use them.
        assert_eq!(Topic::of_expr(&keys.hands()), Some(Hand));
        assert_eq!(Topic::of_expr(&keys.beliefs()), Some(Belief));
        assert_eq!(Topic::of_expr(&keys.robot_states()), Some(RobotState));
        let i: InstanceId = "x".parse().unwrap();
        assert_eq!(Topic::of_expr(&keys.alive(Service::Intent, &i)), None);
        assert_eq!(Topic::of_expr(&keys.all()), None);
        assert_eq!(Topic::of_expr("hrc/lab-a/robot/wam/state/extra"), None);
        assert_eq!(Topic::of(&Key::Alive(Service::Intent, i)), None);
    }

    /// Each topic someone acts on has someone who puts it, and each topic put has a taker.
    #[test]
    fn every_topic_is_put_by_someone_and_taken_by_someone_else() {
        for t in Topic::ALL {
            let putters: Vec<Role> = FLOWS.iter().filter(|f| f.puts(t)).map(|f| f.role).collect();
            let takers: Vec<Role> = FLOWS
                .iter()
                .filter(|f| f.role != Role::Observer && f.takes(t))
                .map(|f| f.role)
                .collect();
            assert!(!putters.is_empty(), "nobody puts {t:?}");
            // Sim truth is for recorders (observers) alone.
            assert!(
                !takers.is_empty() || t == SimTruth,
                "nobody acts on {t:?} (put by {putters:?})"
            );
        }
    }

    /// One path to the arm: the planner alone commands it, the arm driver alone says its state,
    /// the operator alone holds the operator's key.
    #[test]
    fn one_path_to_the_arm() {
        let who = |t: Topic| -> Vec<Role> {
            FLOWS.iter().filter(|f| f.puts(t)).map(|f| f.role).collect()
        };
        assert_eq!(who(RobotCmd), [Role::Planner]);
        assert_eq!(who(RobotState), [Role::ArmDriver]);
        assert_eq!(who(Operator), [Role::Operator]);
        assert!(!Role::Observer.flow().puts(EStop));
    }
}
