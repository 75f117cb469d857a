//! What a recording replays as (`hrc data replay`): which recorded samples go onto the bus, in
//! their order, on which key of the target cell, and what is left out and why. Each key's own
//! allow-list decides ([`Key::replay`]): a key nobody thought about is never sent.

use crate::read::RawMessage;
use hrc_msgs::Keys;
use hrc_msgs::keys::{Key, Replay};
use std::collections::{BTreeMap, BTreeSet};

/// Why a recorded sample was not replayed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Left {
    /// An e-stop or its reset: never.
    EStop,
    /// A console's or pedal's task input: never (it would mark goals done in the target cell).
    TaskInput,
    /// A liveliness key recorded as a sample: never (presence is not a replayable sample).
    Alive,
    /// A key hrc replay does not know (an operator's action, another cell's key, a key of a
    /// newer hrc): never.
    Unknown,
    RobotState,
    RobotCmd,
    Clock,
}

impl Left {
    pub fn label(self) -> &'static str {
        match self {
            Left::EStop => "e-stop, reset or resume (never replayed)",
            Left::TaskInput => "task input (never replayed)",
            Left::Alive => "liveliness (never replayed)",
            Left::Unknown => "of keys hrc replay does not replay (never replayed)",
            Left::RobotState => "robot state (--arm replays it)",
            Left::RobotCmd => "arm command (--arm replays it)",
            Left::Clock => "clock (--arm replays it)",
        }
    }
}

/// Where a sample of the recorded key `key` goes in the target cell, or why it does not: the
/// key's own allow-list ([`Key::replay`]).
pub fn route(recorded: &Keys, target: &Keys, key: &str, arm: bool) -> Result<String, Left> {
    let Some(parsed) = recorded.parse(key) else {
        return Err(Left::Unknown);
    };
    match (parsed.replay(), arm) {
        (Replay::Yes, _) | (Replay::WithArm, true) => Ok(target.render(&parsed)),
        _ => Err(match parsed {
            Key::RobotState(_) => Left::RobotState,
            Key::RobotCmd(_) => Left::RobotCmd,
            Key::Clock => Left::Clock,
            Key::EStop(_) | Key::Operator(_) => Left::EStop,
            Key::TaskInput => Left::TaskInput,
            Key::Alive(..) => Left::Alive,
            // Replayed above; never reached.
            _ => Left::Unknown,
        }),
    }
}

/// One sample to put: the recorded one, and the key it goes on.
pub struct Outgoing<'a> {
    pub key: String,
    pub raw: &'a RawMessage,
}

/// What a replay sends, in order, and what it leaves out.
pub struct Plan<'a> {
    pub messages: Vec<Outgoing<'a>>,
    pub left: BTreeMap<Left, u64>,
    /// The keys left out as unknown, to name them.
    pub unknown: BTreeSet<&'a str>,
}

impl<'a> Plan<'a> {
    /// The plan for `messages` recorded in `recorded`'s cell, replayed into `target`'s, with the
    /// arm's keys if `arm`, of the keys `selected` selects (`None`: not a key expression, left
    /// out as unknown).
    pub fn new(
        messages: &'a [RawMessage],
        recorded: &Keys,
        target: &Keys,
        arm: bool,
        selected: impl Fn(&str) -> Option<bool>,
    ) -> Self {
        let mut plan = Plan {
            messages: vec![],
            left: BTreeMap::new(),
            unknown: BTreeSet::new(),
        };
        for m in messages {
            // A recorded key that is not a key expression is not one of ours either.
            match selected(&m.key) {
                None => {
                    plan.leave(Left::Unknown, m);
                    continue;
                }
                Some(false) => continue,
                Some(true) => {}
            }
            match route(recorded, target, &m.key, arm) {
                Ok(key) => plan.messages.push(Outgoing { key, raw: m }),
                Err(why) => plan.leave(why, m),
            }
        }
        plan
    }

    fn leave(&mut self, why: Left, m: &'a RawMessage) {
        *self.left.entry(why).or_default() += 1;
        if why == Left::Unknown {
            self.unknown.insert(&m.key);
        }
    }

    /// What was left out, by kind, for people; `None` if nothing was.
    pub fn left_out(&self) -> Option<String> {
        if self.left.is_empty() {
            return None;
        }
        let total: u64 = self.left.values().sum();
        let kinds: Vec<String> = self
            .left
            .iter()
            .map(|(why, n)| {
                let mut s = format!("{n} {}", why.label());
                if *why == Left::Unknown {
                    let named: Vec<&str> = self.unknown.iter().take(5).copied().collect();
                    let more = self.unknown.len().saturating_sub(named.len());
                    s += &format!(": {}", named.join(", "));
                    if more > 0 {
                        s += &format!(" and {more} more");
                    }
                }
                s
            })
            .collect();
        Some(format!("left out {total} samples: {}", kinds.join("; ")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(key: &str) -> RawMessage {
        RawMessage {
            key: key.into(),
            encoding: "application/octet-stream".into(),
            log_time: 0,
            data: vec![1],
        }
    }

    #[test]
    fn only_the_allowed_keys_move_to_the_target_cell_and_the_rest_is_counted_by_kind() {
        let (recorded, target) = (
            Keys::new(&"cell1".parse().unwrap()),
            Keys::new(&"replay-cell1".parse().unwrap()),
        );
        let messages: Vec<RawMessage> = [
            "hrc/cell1/human/h1/hand",
            "hrc/cell1/tracker/h1/hand",
            "hrc/cell1/scene/goals",
            "hrc/cell1/belief/h1",
            "hrc/cell1/task/events",
            "hrc/cell1/sim/truth",
            "hrc/cell1/robot/wam/state",
            "hrc/cell1/robot/wam/cmd",
            "hrc/cell1/clock",
            "hrc/cell1/robot/wam/estop",
            "hrc/cell1/robot/wam/estop",
            "hrc/cell1/task/input",
            "hrc/cell1/robot/wam/operator",
            "hrc/cell1/alive/arm-driver/x",
            "hrc/cell2/human/h1/hand",
            "hrc/cell1/human/h1/hand/extra",
        ]
        .map(raw)
        .into();
        // Selection by key prefix, as --keys selects by key expression; "no/**" selects all.
        let sent = |arm: bool, filters: &[&str]| -> (Vec<String>, BTreeMap<Left, u64>) {
            let plan = Plan::new(&messages, &recorded, &target, arm, |key| {
                Some(filters.is_empty() || filters.iter().any(|f| key.starts_with(f)))
            });
            (
                plan.messages.into_iter().map(|m| m.key).collect(),
                plan.left,
            )
        };
        let (keys, left) = sent(false, &[]);
        assert_eq!(
            keys,
            [
                "hrc/replay-cell1/human/h1/hand",
                "hrc/replay-cell1/tracker/h1/hand",
                "hrc/replay-cell1/scene/goals",
                "hrc/replay-cell1/belief/h1",
                "hrc/replay-cell1/task/events",
                "hrc/replay-cell1/sim/truth",
            ]
        );
        let want_never = [
            (Left::EStop, 3),
            (Left::TaskInput, 1),
            (Left::Alive, 1),
            (Left::Unknown, 2),
        ];
        let mut want: BTreeMap<Left, u64> = want_never.into();
        want.extend([(Left::RobotState, 1), (Left::RobotCmd, 1), (Left::Clock, 1)]);
        assert_eq!(left, want);
        // With --arm and every key selected, the arm's keys go too, and the never-kinds stay out.
        let (keys, left) = sent(true, &["hrc/"]);
        assert_eq!(keys.len(), 9);
        assert!(keys.contains(&"hrc/replay-cell1/robot/wam/cmd".to_owned()));
        assert!(keys.iter().all(|k| k.starts_with("hrc/replay-cell1/")));
        assert_eq!(left, want_never.into());
        // --keys narrows before anything else: the unselected are not counted as left out.
        let (keys, left) = sent(true, &["hrc/cell1/human/"]);
        assert_eq!(keys, ["hrc/replay-cell1/human/h1/hand"]);
        assert_eq!(left, [(Left::Unknown, 1)].into());
    }
}
