//! What the bridge and the ROS 2 arm backend call things on the ROS 2 side: a TOML file, every field
//! optional (`deploy/ros2/ros2.toml` lists them with their defaults; so does the README).

use serde::{Deserialize, Serialize};
use std::path::Path;
use thiserror::Error;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Config {
    /// `ROS_DOMAIN_ID`: the first chunk of every key.
    pub domain_id: u32,
    /// The bridge node's namespace; relative topic names resolve in it.
    pub namespace: String,
    /// The bridge node's name.
    pub node: String,
    /// The `frame_id` of what the bridge publishes (points are in the robot's base frame), and the
    /// only frame it takes hands in (`""` takes any).
    pub frame_id: String,
    /// The people whose `hands_in` topics the bridge subscribes to by name from the start, so the
    /// graph lists a subscriber before any hand is sent (a tracker that publishes only to
    /// subscribers starts at once). Anyone else's hands are taken too, once they arrive.
    pub people: Vec<String>,
    pub topics: Topics,
    pub arm: ArmTopics,
}

/// The bridge's topics. `{arm}` and `{human}` stand for the arm's and the person's id.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    /// `sensor_msgs/msg/JointState` of each arm, from its robot state.
    pub joint_states: String,
    /// `geometry_msgs/msg/PointStamped` of each tracked hand.
    pub hand: String,
    /// `sensor_msgs/msg/JointState` of each person's belief: a name per open goal, its probability as
    /// the position (see the crate docs for why).
    pub belief: String,
    /// `std_msgs/msg/String`: each task event as JSON.
    pub events: String,
    /// Hands in from a ROS 2 tracker, one topic per person: `geometry_msgs/msg/PointStamped` or
    /// `PoseStamped` (both are taken), in `frame_id`, the robot's base frame.
    pub hands_in: String,
}

/// The ROS 2 arm (`hrc-arm-driver --backend ros2`): a ros2_control arm with a
/// `joint_state_broadcaster` and a `forward_command_controller` of joint positions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmTopics {
    /// The node the arm backend appears as.
    pub node: String,
    /// `sensor_msgs/msg/JointState` from the arm.
    pub joint_states: String,
    /// `std_msgs/msg/Float64MultiArray` of joint positions, in the order of `joints`.
    pub command: String,
    /// The arm's seven joints, in the WAM's order, as its joint states name them.
    pub joints: Vec<String>,
    /// Joint states older than this fault the driver, s.
    pub stale_after: f64,
    /// How long the driver waits for the arm's first joint state at start-up, s.
    pub first_state_within: f64,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            domain_id: 0,
            namespace: "/hrc".into(),
            node: "hrc_bridge".into(),
            frame_id: "base_link".into(),
            people: vec!["h1".into()],
            topics: Topics::default(),
            arm: ArmTopics::default(),
        }
    }
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            joint_states: "{arm}/joint_states".into(),
            hand: "{human}/hand".into(),
            belief: "{human}/belief".into(),
            events: "task_events".into(),
            hands_in: "tracker/{human}/hand".into(),
        }
    }
}

impl Default for ArmTopics {
    fn default() -> Self {
        Self {
            node: "hrc_arm_driver".into(),
            joint_states: "/joint_states".into(),
            command: "/forward_position_controller/commands".into(),
            joints: (1..=7).map(|j| format!("wam_j{j}")).collect(),
            stale_after: 0.1,
            first_state_within: 10.0,
        }
    }
}

#[derive(Debug, Error)]
pub enum ConfigError {
    #[error("cannot read {path}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Parse {
        path: String,
        #[source]
        source: toml::de::Error,
    },
    #[error("{field} = {value:?}: {why}")]
    Invalid {
        field: &'static str,
        value: String,
        why: &'static str,
    },
}

impl Ros2Config {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let config: Self = toml::from_str(&text).map_err(|source| ConfigError::Parse {
            path: path.display().to_string(),
            source,
        })?;
        config.check()?;
        Ok(config)
    }

    /// Names that make keys, a joint per WAM joint, times that can work.
    pub fn check(&self) -> Result<(), ConfigError> {
        let bad = |field, value: &str, why| ConfigError::Invalid {
            field,
            value: value.to_owned(),
            why,
        };
        if !valid_name(&self.node, false) {
            return Err(bad(
                "node",
                &self.node,
                "a node name is letters, digits and _",
            ));
        }
        if !valid_name(&self.arm.node, false) {
            return Err(bad(
                "arm.node",
                &self.arm.node,
                "a node name is letters, digits and _",
            ));
        }
        if !(self.namespace.is_empty() || self.namespace.starts_with('/'))
            || !valid_name(self.namespace.trim_start_matches('/'), true)
        {
            return Err(bad(
                "namespace",
                &self.namespace,
                "an absolute name, /like/this, or empty",
            ));
        }
        let topics = [
            ("topics.joint_states", &self.topics.joint_states),
            ("topics.hand", &self.topics.hand),
            ("topics.belief", &self.topics.belief),
            ("topics.events", &self.topics.events),
            ("topics.hands_in", &self.topics.hands_in),
            ("arm.joint_states", &self.arm.joint_states),
            ("arm.command", &self.arm.command),
        ];
        for (field, topic) in topics {
            let plain = topic.replace("{arm}", "arm").replace("{human}", "human");
            if plain.trim_start_matches('/').is_empty()
                || !valid_name(plain.trim_start_matches('/'), true)
            {
                return Err(bad(
                    field,
                    topic,
                    "a topic name is letters, digits, _ and /, with {arm} or {human}",
                ));
            }
        }
        if self.topics.hands_in.matches("{human}").count() != 1 {
            return Err(bad(
                "topics.hands_in",
                &self.topics.hands_in,
                "must name the person once, as {human}",
            ));
        }
        for person in &self.people {
            // Both a person's id in hrc and a chunk of a ROS 2 topic name.
            let ok = person.starts_with(|c: char| c.is_ascii_lowercase())
                && person
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
            if !ok {
                return Err(bad(
                    "people",
                    person,
                    "a person's id is lowercase letters, digits and _, from a letter (h1, h2, ...)",
                ));
            }
        }
        if self.arm.joints.len() != 7 {
            return Err(bad(
                "arm.joints",
                &format!("{:?}", self.arm.joints),
                "the WAM has seven joints",
            ));
        }
        for (field, v) in [
            ("arm.stale_after", self.arm.stale_after),
            ("arm.first_state_within", self.arm.first_state_within),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(
                    field,
                    &v.to_string(),
                    "must be a positive number of seconds",
                ));
            }
        }
        Ok(())
    }

    /// The fully qualified name of `topic`: absolute names as they are, relative ones in the
    /// bridge's namespace; `{arm}` and `{human}` replaced.
    pub fn resolve(&self, topic: &str, arm: &str, human: &str) -> String {
        let topic = topic.replace("{arm}", arm).replace("{human}", human);
        if topic.starts_with('/') {
            topic
        } else {
            format!("{}/{topic}", self.namespace.trim_end_matches('/'))
        }
    }
}

/// ROS 2's rule for names: letters, digits and `_` (tokens), `/` between tokens where allowed, no
/// token starting with a digit.
fn valid_name(name: &str, slashes: bool) -> bool {
    if name.is_empty() {
        return slashes;
    }
    let mut tokens = 0;
    for token in name.split('/') {
        tokens += 1;
        let ok = token
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !ok {
            return false;
        }
    }
    slashes || tokens == 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_resolve_in_the_namespace() {
        let c = Ros2Config::default();
        c.check().unwrap();
        assert_eq!(
            c.resolve(&c.topics.joint_states, "wam", ""),
            "/hrc/wam/joint_states"
        );
        assert_eq!(c.resolve(&c.arm.joint_states, "wam", ""), "/joint_states");
        let root = Ros2Config {
            namespace: String::new(),
            ..Ros2Config::default()
        };
        root.check().unwrap();
        assert_eq!(root.resolve("task_events", "", ""), "/task_events");
    }

    #[test]
    fn bad_names_are_refused_with_the_field() {
        for toml in [
            "namespace = \"hrc\"",
            "node = \"my-node\"",
            "[topics]\nhand = \"9lives/{human}\"",
            "[topics]\nhands_in = \"tracker/hand\"",
            "people = [\"h-1\"]",
            "people = [\"H1\"]",
            "[arm]\njoints = [\"a\"]",
            "[arm]\nstale_after = 0",
        ] {
            let c: Ros2Config = toml::from_str(toml).unwrap();
            let err = c.check().unwrap_err().to_string();
            let field = toml
                .split('=')
                .next()
                .unwrap()
                .trim()
                .rsplit('\n')
                .next()
                .unwrap();
            assert!(err.contains(field), "{toml}: {err}");
        }
        assert!(toml::from_str::<Ros2Config>("domain = 1").is_err());
    }
}
