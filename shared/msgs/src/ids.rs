//! Validated ids. An id is 1 to 64 characters of `a-z`, `0-9`, `_` and `-`, starting with a letter
//! or digit: it can never smuggle a key separator (`/`), a wildcard (`*`, `$*`), a selector (`?`,
//! `#`) or zenoh's hermetic prefix (`@`) into a key. One type per kind, so a human id cannot be
//! passed where an arm id belongs.

use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[error("invalid {kind} id {value:?}: {reason}")]
pub struct IdError {
    pub kind: &'static str,
    pub value: String,
    pub reason: &'static str,
}

fn validate(kind: &'static str, value: &str) -> Result<(), IdError> {
    let err = |reason| {
        Err(IdError {
            kind,
            value: value.to_owned(),
            reason,
        })
    };
    if value.is_empty() {
        return err("it is empty");
    }
    if value.len() > 64 {
        return err("it is longer than 64 characters");
    }
    if !value.as_bytes()[0].is_ascii_alphanumeric() {
        return err("it must start with a letter or digit");
    }
    if !value
        .bytes()
        .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-')
    {
        return err("only a-z, 0-9, '_' and '-' are allowed");
    }
    Ok(())
}

macro_rules! id_type {
    ($(#[$doc:meta])* $name:ident, $kind:literal) => {
        $(#[$doc])*
        #[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
        #[serde(transparent)]
        pub struct $name(String);

        impl $name {
            pub fn new(value: impl Into<String>) -> Result<Self, IdError> {
                let value = value.into();
                validate($kind, &value)?;
                Ok(Self(value))
            }
            pub fn as_str(&self) -> &str {
                &self.0
            }
        }

        impl FromStr for $name {
            type Err = IdError;
            fn from_str(s: &str) -> Result<Self, IdError> {
                Self::new(s)
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.0)
            }
        }

        /// Deserialising validates, so a decoded message never carries a bad id.
        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = String::deserialize(d)?;
                Self::new(s).map_err(serde::de::Error::custom)
            }
        }
    };
}

id_type!(
    /// A work cell: one table, one router, one set of services.
    CellId,
    "cell"
);
id_type!(
    /// A person in the cell.
    HumanId,
    "human"
);
impl HumanId {
    /// The `n`-th person of a scene (1-based), `h1`, `h2`, …: how perception's simulated and
    /// synthetic sources and the study name the people, in scene order.
    pub fn numbered(n: usize) -> Self {
        // `h` and decimal digits: always a valid id.
        Self(format!("h{n}"))
    }
}

id_type!(
    /// A robot arm in the cell.
    ArmId,
    "arm"
);
id_type!(
    /// A goal (a box): its name in the scene.
    GoalId,
    "goal"
);
id_type!(
    /// One running instance of a service (a host name, a container name).
    InstanceId,
    "instance"
);

/// The services of the stack.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Service {
    Perception,
    Intent,
    Planner,
    ArmDriver,
    /// The ROS 2 bridge (`hrc-ros2`): optional, not one of the four a cell needs.
    Ros2,
}

impl Service {
    /// The four services every cell runs.
    pub const ALL: [Service; 4] = [
        Service::Perception,
        Service::Intent,
        Service::Planner,
        Service::ArmDriver,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Service::Perception => "perception",
            Service::Intent => "intent",
            Service::Planner => "planner",
            Service::ArmDriver => "arm-driver",
            Service::Ros2 => "ros2",
        }
    }
}

impl fmt::Display for Service {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Service {
    type Err = IdError;
    fn from_str(s: &str) -> Result<Self, IdError> {
        Self::ALL
            .into_iter()
            .chain([Service::Ros2])
            .find(|k| k.name() == s)
            .ok_or_else(|| IdError {
                kind: "service",
                value: s.to_owned(),
                reason: "expected perception, intent, planner, arm-driver or ros2",
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_goal_table_goes_both_ways_and_refuses_a_name_twice_or_a_bad_one() {
        let goals = GoalIds::new(["box1", "box2", "box3"]).unwrap();
        for (i, id) in goals.ids().iter().enumerate() {
            assert_eq!(goals.index(id), Some(i));
            assert_eq!(goals.id(i), id);
        }
        assert_eq!(goals.len(), 3);
        assert_eq!(goals.index(&"box4".parse().unwrap()), None);
        let twice = GoalIds::new(["box1", "box2", "box1"]).unwrap_err();
        assert_eq!(twice.reason, "is named twice");
        assert!(GoalIds::new(["Box 1"]).is_err());
    }

    #[test]
    fn ids_reject_anything_that_could_change_a_key() {
        for bad in [
            "",
            "a/b",
            "*",
            "**",
            "$*",
            "a?b",
            "a#b",
            "@ros",
            "Cell",
            "-x",
            "_x",
            "a b",
            "é",
            &"x".repeat(65),
        ] {
            assert!(CellId::new(bad).is_err(), "{bad:?} accepted");
        }
        for good in ["cell1", "lab-a", "herb_left", "0", &"x".repeat(64)] {
            assert_eq!(CellId::new(good).unwrap().as_str(), good);
        }
        assert_eq!(HumanId::numbered(12), HumanId::new("h12").unwrap());
        let err = HumanId::new("a/b").unwrap_err().to_string();
        assert!(err.contains("human") && err.contains("a/b"), "{err}");
    }

    #[test]
    fn deserialising_validates() {
        assert!(serde_json::from_str::<ArmId>("\"wam\"").is_ok());
        assert!(serde_json::from_str::<ArmId>("\"w/am\"").is_err());
        assert_eq!("arm-driver".parse::<Service>().unwrap(), Service::ArmDriver);
        assert!("driver".parse::<Service>().is_err());
    }
}

/// A cell's goals by bus id, in scene order: the one table from a goal's index (the task's, the
/// predictor's, the simulated people's) to its id on the wire, and back.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GoalIds {
    ids: Vec<GoalId>,
    index: std::collections::BTreeMap<GoalId, usize>,
}

impl GoalIds {
    /// The goals named `names`, in their order; a name that is not a bus id, or one given twice,
    /// is an error.
    pub fn new<'a>(names: impl IntoIterator<Item = &'a str>) -> Result<Self, IdError> {
        let ids: Vec<GoalId> = names
            .into_iter()
            .map(str::parse)
            .collect::<Result<_, _>>()?;
        let mut index = std::collections::BTreeMap::new();
        for (i, id) in ids.iter().enumerate() {
            if index.insert(id.clone(), i).is_some() {
                return Err(IdError {
                    kind: "goal",
                    value: id.to_string(),
                    reason: "is named twice",
                });
            }
        }
        Ok(Self { ids, index })
    }

    pub fn ids(&self) -> &[GoalId] {
        &self.ids
    }

    /// The id of goal `i`. Panics past the table, as a slice does: indices come from the same scene.
    pub fn id(&self, i: usize) -> &GoalId {
        &self.ids[i]
    }

    /// The index of `goal`, if the table has it.
    pub fn index(&self, goal: &GoalId) -> Option<usize> {
        self.index.get(goal).copied()
    }

    pub fn len(&self) -> usize {
        self.ids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }
}
