//! The one codec. `encode` and `decode` are the only functions that name postcard.
//!
//! Layout, wire version 6: `[WIRE_VERSION, M::KIND]` then postcard of `{seq, stamp, body}`.
//! Version 2 made robot state's fault a typed [`Fault`](crate::msg::Fault), not a sentence; version 3
//! gave arm commands the age of the belief they used and the beliefs coalesced into them; version 4
//! gave them the planner's epoch, and the e-stop its operator's resume; version 5 gave the task
//! its abandoned approach or stamp, and the simulation's truth the arm's speed and protective stop;
//! version 6 gave the arm its releasing mode, robot state the people its monitor lost, and the
//! operator the clearing of a lost person.
//! Decoding checks the version and the kind, rejects trailing bytes, and validates the body.

use crate::msg::{Invalid, Message};
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub const WIRE_VERSION: u8 = 6;

/// A message with its sequence number and stamp (seconds on the cell's clock).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope<M> {
    pub seq: u64,
    pub stamp: f64,
    pub body: M,
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum DecodeError {
    #[error("empty or truncated header ({len} bytes)")]
    Short { len: usize },
    #[error("wire version {got}, expected {want}")]
    Version { got: u8, want: u8 },
    #[error("message kind {got}, expected {want} ({name})")]
    Kind {
        got: u8,
        want: u8,
        name: &'static str,
    },
    /// Postcard could not read a message of this type. Its custom errors carry no text; ours come
    /// only from id validation, hence the hint.
    #[error("malformed {name}: {source}{}", custom_hint(.source))]
    Malformed {
        name: &'static str,
        #[source]
        source: postcard::Error,
    },
    #[error("{extra} trailing bytes after the {name}")]
    Trailing { name: &'static str, extra: usize },
    #[error("invalid {name}: stamp is not finite ({stamp})")]
    Stamp { name: &'static str, stamp: f64 },
    #[error("invalid {name}: {reason}")]
    Invalid {
        name: &'static str,
        #[source]
        reason: Invalid,
    },
}

fn custom_hint(e: &postcard::Error) -> &'static str {
    match e {
        postcard::Error::SerdeDeCustom => {
            " (an id with characters outside a-z, 0-9, '_' and '-', or empty or too long)"
        }
        _ => "",
    }
}

#[derive(Debug, Error)]
#[error("cannot encode {name}")]
pub struct EncodeError {
    pub name: &'static str,
    #[source]
    pub source: postcard::Error,
}

/// Encode one message. Postcard cannot fail on these types; the error is there so that a future type
/// that could is handled, not unwrapped.
pub fn encode<M: Message>(env: &Envelope<M>) -> Result<Vec<u8>, EncodeError> {
    // One allocation: the header, then postcard straight behind it.
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&[WIRE_VERSION, M::KIND]);
    postcard::to_extend(env, out).map_err(|source| EncodeError {
        name: M::NAME,
        source,
    })
}

pub fn decode<M: Message>(bytes: &[u8]) -> Result<Envelope<M>, DecodeError> {
    let [version, kind, rest @ ..] = bytes else {
        return Err(DecodeError::Short { len: bytes.len() });
    };
    if *version != WIRE_VERSION {
        return Err(DecodeError::Version {
            got: *version,
            want: WIRE_VERSION,
        });
    }
    if *kind != M::KIND {
        return Err(DecodeError::Kind {
            got: *kind,
            want: M::KIND,
            name: M::NAME,
        });
    }
    let (env, left): (Envelope<M>, &[u8]) =
        postcard::take_from_bytes(rest).map_err(|source| DecodeError::Malformed {
            name: M::NAME,
            source,
        })?;
    if !left.is_empty() {
        return Err(DecodeError::Trailing {
            name: M::NAME,
            extra: left.len(),
        });
    }
    if !env.stamp.is_finite() {
        return Err(DecodeError::Stamp {
            name: M::NAME,
            stamp: env.stamp,
        });
    }
    env.body.validate().map_err(|reason| DecodeError::Invalid {
        name: M::NAME,
        reason,
    })?;
    Ok(env)
}

/// JSON for query replies (`?format=json`): `{"seq": …, "stamp": …, "body": {…}}`.
pub fn to_json<M: Message>(env: &Envelope<M>) -> String {
    // Validated messages hold only finite numbers and strings: serde_json cannot fail on them.
    serde_json::to_string(env)
        .unwrap_or_else(|e| format!("{{\"error\":\"cannot encode {}: {e}\"}}", M::NAME))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::*;

    fn hex(b: &[u8]) -> String {
        b.iter().map(|x| format!("{x:02x}")).collect()
    }
    fn id<T: std::str::FromStr>(s: &str) -> T
    where
        T::Err: std::fmt::Debug,
    {
        s.parse().unwrap()
    }

    /// One of each message, with fixed values: the golden vectors' inputs.
    struct Samples {
        hand: Envelope<HandSample>,
        goals: Envelope<GoalSet>,
        belief: Envelope<BeliefMsg>,
        state: Envelope<RobotState>,
        cmd: Envelope<ArmCommand>,
        event: Envelope<TaskEventMsg>,
        clock: Envelope<ClockTick>,
        estop: Envelope<EStopMsg>,
        truth: Envelope<SimTruth>,
    }

    fn samples() -> Samples {
        Samples {
            hand: Envelope {
                seq: 300,
                stamp: 1.5,
                body: HandSample {
                    position: [0.6, -0.1, -0.3],
                    confidence: 0.75,
                },
            },
            goals: Envelope {
                seq: 1,
                stamp: 0.0,
                body: GoalSet {
                    goals: vec![GoalState {
                        id: id("box1"),
                        position: [0.6, -0.3, -0.3],
                        human_done: true,
                        robot_done: false,
                    }],
                },
            },
            belief: Envelope {
                seq: 7,
                stamp: 2.25,
                body: BeliefMsg {
                    human: id("h1"),
                    goals: vec![
                        GoalProb {
                            goal: id("box1"),
                            p: 0.25,
                        },
                        GoalProb {
                            goal: id("box2"),
                            p: 0.75,
                        },
                    ],
                    hand_seq: 300,
                    hand: [1.0, 0.0, -0.25],
                },
            },
            state: Envelope {
                seq: 9,
                stamp: 3.0,
                body: RobotState {
                    joints: [0.0, 0.5, 0.0, 2.0, 0.0, 1.0, 0.0],
                    joint_velocities: [0.0; 7],
                    tool: [0.3, 0.0, 0.05],
                    tool_velocity: [0.0; 3],
                    mode: ArmMode::Stopping,
                    fault: Some(Fault::Watchdog { silent_for: 0.05 }),
                    cmd_seq: 42,
                },
            },
            cmd: Envelope {
                seq: 42,
                stamp: 3.0,
                body: ArmCommand {
                    action: ArmAction::Velocity([0.1, 0.0, -0.05]),
                    expires: 3.05,
                    hand_seq: Some(300),
                    belief_age: Some(0.0125),
                    coalesced: 2,
                    epoch: 7,
                },
            },
            event: Envelope {
                seq: 3,
                stamp: 4.0,
                body: TaskEventMsg {
                    event: TaskEvent::Tied {
                        human: id("h1"),
                        goal: id("box2"),
                    },
                },
            },
            clock: Envelope {
                seq: 1000,
                stamp: 10.0,
                body: ClockTick {
                    time: 10.0,
                    rate: 20.0,
                },
            },
            estop: Envelope {
                seq: 2,
                stamp: 5.0,
                body: EStopMsg {
                    action: EStopAction::Engage,
                    reason: "op".into(),
                },
            },
            truth: Envelope {
                seq: 4,
                stamp: 6.0,
                body: SimTruth {
                    trial_time: 5.5,
                    dt: 0.01,
                    hands: vec![[0.5, 0.0, -0.25]],
                    idle: vec![true],
                    tool: [0.3, 0.0, 0.05],
                    arm_distance: Some(0.25),
                    tool_speed: 0.05,
                    protective_stop: false,
                    robot_working: true,
                    robot_done: None,
                    human_done: Some(5.0),
                    boxes_completed: 2,
                },
            },
        }
    }

    /// The wire format, pinned. A change here breaks every deployed peer: bump WIRE_VERSION instead.
    #[test]
    fn golden_bytes() {
        let Samples {
            hand,
            goals,
            belief,
            state,
            cmd,
            event,
            clock,
            estop,
            truth,
        } = samples();
        let cases = [
            (hex(&encode(&hand).unwrap()), GOLDEN_HAND),
            (hex(&encode(&goals).unwrap()), GOLDEN_GOALS),
            (hex(&encode(&belief).unwrap()), GOLDEN_BELIEF),
            (hex(&encode(&state).unwrap()), GOLDEN_STATE),
            (hex(&encode(&cmd).unwrap()), GOLDEN_CMD),
            (hex(&encode(&event).unwrap()), GOLDEN_EVENT),
            (hex(&encode(&clock).unwrap()), GOLDEN_CLOCK),
            (hex(&encode(&estop).unwrap()), GOLDEN_ESTOP),
            (hex(&encode(&truth).unwrap()), GOLDEN_TRUTH),
        ];
        for (got, want) in cases {
            assert_eq!(got, want);
        }
    }

    const GOLDEN_HAND: &str =
        "0601ac02000000000000f83f333333333333e33f9a9999999999b9bf333333333333d3bf0000403f";
    const GOLDEN_GOALS: &str =
        "06020100000000000000000104626f7831333333333333e33f333333333333d3bf333333333333d3bf0100";
    const GOLDEN_BELIEF: &str = "06030700000000000002400268310204626f7831000000000000d03f04626f7832000000000000e83fac02000000000000f03f0000000000000000000000000000d0bf";
    const GOLDEN_STATE: &str = "06040900000000000008400000000000000000000000000000e03f000000000000000000000000000000400000000000000000000000000000f03f00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000333333333333d33f00000000000000009a9999999999a93f0000000000000000000000000000000000000000000000000201029a9999999999a93f2a";
    const GOLDEN_CMD: &str = "06052a0000000000000840009a9999999999b93f00000000000000009a9999999999a9bf666666666666084001ac02019a9999999999893f0207";
    const GOLDEN_EVENT: &str = "06060300000000000010400502683104626f7832";
    const GOLDEN_CLOCK: &str = "0607e807000000000000244000000000000024400000000000003440";
    const GOLDEN_ESTOP: &str = "060802000000000000144000026f70";
    const GOLDEN_TRUTH: &str = "060904000000000000184000000000000016407b14ae47e17a843f01000000000000e03f0000000000000000000000000000d0bf0101333333333333d33f00000000000000009a9999999999a93f01000000000000d03f9a9999999999a93f00010001000000000000144002";

    #[test]
    fn every_sample_round_trips_and_has_its_encoding() {
        let Samples {
            hand,
            goals,
            belief,
            state,
            cmd,
            event,
            clock,
            estop,
            truth,
        } = samples();
        assert_eq!(decode::<EStopMsg>(&encode(&estop).unwrap()).unwrap(), estop);
        assert_eq!(decode::<SimTruth>(&encode(&truth).unwrap()).unwrap(), truth);
        assert_eq!(decode::<HandSample>(&encode(&hand).unwrap()).unwrap(), hand);
        assert_eq!(decode::<GoalSet>(&encode(&goals).unwrap()).unwrap(), goals);
        assert_eq!(
            decode::<BeliefMsg>(&encode(&belief).unwrap()).unwrap(),
            belief
        );
        assert_eq!(
            decode::<RobotState>(&encode(&state).unwrap()).unwrap(),
            state
        );
        assert_eq!(decode::<ArmCommand>(&encode(&cmd).unwrap()).unwrap(), cmd);
        assert_eq!(
            decode::<TaskEventMsg>(&encode(&event).unwrap()).unwrap(),
            event
        );
        assert_eq!(
            decode::<ClockTick>(&encode(&clock).unwrap()).unwrap(),
            clock
        );
        assert_eq!(BeliefMsg::ENCODING, "application/x-hrc-belief;v6");
        let kinds = [
            HandSample::KIND,
            GoalSet::KIND,
            BeliefMsg::KIND,
            RobotState::KIND,
            ArmCommand::KIND,
            TaskEventMsg::KIND,
            ClockTick::KIND,
            EStopMsg::KIND,
            SimTruth::KIND,
        ];
        let mut sorted = kinds.to_vec();
        sorted.dedup();
        assert_eq!(sorted.len(), kinds.len(), "kind bytes are unique");
        let json: serde_json::Value = serde_json::from_str(&to_json(&belief)).unwrap();
        assert_eq!(json["body"]["goals"][1]["p"], 0.75);
        assert_eq!(json["seq"], 7);
    }

    #[test]
    fn bad_bytes_are_rejected_with_the_reason() {
        let Samples { hand, belief, .. } = samples();
        let good = encode(&hand).unwrap();
        assert_eq!(
            decode::<HandSample>(&[]),
            Err(DecodeError::Short { len: 0 })
        );
        assert!(matches!(
            decode::<HandSample>(&[1, 1, 0]),
            Err(DecodeError::Version { got: 1, want: 6 })
        ));
        assert!(matches!(
            decode::<BeliefMsg>(&good),
            Err(DecodeError::Kind {
                got: 1,
                want: 3,
                ..
            })
        ));
        let mut long = good.clone();
        long.push(0);
        assert!(matches!(
            decode::<HandSample>(&long),
            Err(DecodeError::Trailing { extra: 1, .. })
        ));
        assert!(matches!(
            decode::<HandSample>(&good[..good.len() - 2]),
            Err(DecodeError::Malformed { .. })
        ));
        // NaN position, out-of-range confidence, probabilities that do not sum to 1, a NaN stamp.
        let nan = Envelope {
            body: HandSample {
                position: [f64::NAN, 0.0, 0.0],
                confidence: 1.0,
            },
            ..hand.clone()
        };
        assert!(matches!(
            decode::<HandSample>(&encode(&nan).unwrap()),
            Err(DecodeError::Invalid { .. })
        ));
        let conf = Envelope {
            body: HandSample {
                position: [0.0; 3],
                confidence: 2.0,
            },
            ..hand.clone()
        };
        assert!(matches!(
            decode::<HandSample>(&encode(&conf).unwrap()),
            Err(DecodeError::Invalid { .. })
        ));
        let mut b = belief.clone();
        b.body.goals[0].p = 0.5;
        let err = decode::<BeliefMsg>(&encode(&b).unwrap())
            .unwrap_err()
            .to_string();
        assert!(err.contains("sum to 1.25"), "{err}");
        let stamp = Envelope {
            stamp: f64::INFINITY,
            ..hand
        };
        assert!(matches!(
            decode::<HandSample>(&encode(&stamp).unwrap()),
            Err(DecodeError::Stamp { .. })
        ));
    }

    /// Robot state's fault is typed on the wire (version 2): a program matches it, a person reads
    /// its sentence, and a non-finite number inside it is refused like any other.
    #[test]
    fn the_fault_is_typed_and_validated() {
        let Samples { state, .. } = samples();
        let back = decode::<RobotState>(&encode(&state).unwrap()).unwrap();
        let fault = back.body.fault.unwrap();
        assert!(fault.is_watchdog());
        assert_eq!(fault.to_string(), "no command for 50 ms");
        let mut bad = state.clone();
        bad.body.fault = Some(Fault::ProtectiveStop {
            separation: Some(f64::NAN),
        });
        assert!(matches!(
            decode::<RobotState>(&encode(&bad).unwrap()),
            Err(DecodeError::Invalid {
                reason: Invalid::NotFinite { .. },
                ..
            })
        ));
    }

    #[test]
    fn a_bad_id_inside_a_message_is_rejected() {
        // Hand-build a belief whose human id holds a '/', bypassing HumanId::new.
        #[derive(Serialize)]
        struct Raw<'a> {
            seq: u64,
            stamp: f64,
            human: &'a str,
            goals: Vec<(&'a str, f64)>,
            hand_seq: u64,
            hand: [f64; 3],
        }
        let raw = Raw {
            seq: 1,
            stamp: 0.0,
            human: "h/1",
            goals: vec![("box1", 1.0)],
            hand_seq: 0,
            hand: [0.0; 3],
        };
        let mut bytes = vec![WIRE_VERSION, BeliefMsg::KIND];
        bytes.extend(postcard::to_allocvec(&raw).unwrap());
        let err = decode::<BeliefMsg>(&bytes).unwrap_err().to_string();
        assert!(
            err.contains("malformed belief") && err.contains("an id with characters outside"),
            "{err}"
        );
    }

    #[test]
    fn tracker_json() {
        let m =
            TrackerJson::parse(br#"{"t": 1.23, "x": 0.4, "y": 0.1, "z": -0.25, "skeleton": 3}"#)
                .unwrap();
        assert_eq!((m.t, m.x, m.confidence), (1.23, 0.4, 1.0));
        assert!(TrackerJson::parse(br#"{"t": 1, "x": 0.4, "y": 0.1}"#).is_err());
        assert!(TrackerJson::parse(br#"{"t": 1, "x": 0.4, "y": 0.1, "z": 1e999}"#).is_err());
        assert!(TrackerJson::parse(b"\xff\x00").is_err());
        assert!(
            TrackerJson::parse(br#"{"t": 1, "x": 0, "y": 0, "z": 0, "confidence": 3}"#).is_err()
        );
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        fn finite() -> impl Strategy<Value = f64> {
            -1e6..1e6f64
        }

        proptest! {
            #[test]
            fn hand_samples_round_trip(seq in any::<u64>(), stamp in finite(), x in finite(), y in finite(), z in finite(), c in 0.0..=1.0f32) {
                let env = Envelope { seq, stamp, body: HandSample { position: [x, y, z], confidence: c } };
                prop_assert_eq!(decode::<HandSample>(&encode(&env).unwrap()).unwrap(), env);
            }

            #[test]
            fn commands_round_trip(seq in any::<u64>(), stamp in finite(), v in prop::array::uniform3(finite()), hold in any::<bool>(), hand_seq in prop::option::of(any::<u64>()), age in prop::option::of(finite()), coalesced in any::<u32>(), epoch in any::<u64>()) {
                let action = if hold { ArmAction::Hold } else { ArmAction::Velocity(v) };
                let env = Envelope { seq, stamp, body: ArmCommand { action, expires: stamp + 0.05, hand_seq, belief_age: age, coalesced, epoch } };
                prop_assert_eq!(decode::<ArmCommand>(&encode(&env).unwrap()).unwrap(), env);
            }

            #[test]
            fn beliefs_round_trip(weights in prop::collection::vec(0.01..1.0f64, 0..20), hand_seq in any::<u64>()) {
                let total: f64 = weights.iter().sum();
                let goals = weights.iter().enumerate().map(|(i, w)| GoalProb { goal: format!("g{i}").parse().unwrap(), p: w / total }).collect();
                let env = Envelope { seq: 1, stamp: 0.5, body: BeliefMsg { human: "h".parse().unwrap(), goals, hand_seq, hand: [0.1, 0.2, 0.3] } };
                prop_assert_eq!(decode::<BeliefMsg>(&encode(&env).unwrap()).unwrap(), env);
            }

            #[test]
            fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
                let _ = decode::<HandSample>(&bytes);
                let _ = decode::<BeliefMsg>(&bytes);
                let _ = decode::<RobotState>(&bytes);
                let _ = decode::<ArmCommand>(&bytes);
                let _ = decode::<GoalSet>(&bytes);
                let _ = decode::<TaskEventMsg>(&bytes);
                let _ = decode::<ClockTick>(&bytes);
                let _ = decode::<EStopMsg>(&bytes);
                let _ = TrackerJson::parse(&bytes);
            }
        }
    }
}
