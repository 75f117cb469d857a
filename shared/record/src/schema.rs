//! The JSON mirror of every message: its shape, the JSON schema (draft 2020-12) that shape gives,
//! and the message's serde JSON reshaped to it.
//!
//! The shapes are the subset of JSON schema that Foxglove's parser reads (the one Foxglove Studio
//! and Lichtblick share), so Foxglove shows and plots every field with no plugin:
//! - every property has a `type`, and the root is an `object`;
//! - a field that may be absent is optional (left out of `required`), never `anyOf` with `null`;
//! - an enum is a `string` with `enum`;
//! - a tagged enum is an object: `kind` names the variant, and the variant's fields are an
//!   optional member named as the variant (`{"kind": "watchdog", "watchdog": {"silent_for": 0.2}}`);
//! - a point is `{x, y, z}`, so a list of points is an array of objects, not of arrays.
//!
//! Each schema is strict as well: every field that is always there is required and no other is
//! allowed, so a message type that changes without its shape fails the recording tests (they
//! validate every mirrored message with PyPI `jsonschema`, and every schema with a port of
//! Foxglove's parser rules).

use hrc_msgs::keys::Key;
use serde_json::{Map, Value, json};
use std::fmt;

/// What a field holds.
#[derive(Clone, Copy, Debug)]
pub enum Shape {
    Number,
    /// A number in [0, 1].
    Unit,
    /// An integer ≥ 0.
    Count,
    String,
    Bool,
    /// A string, one of these.
    Enum(&'static [&'static str]),
    /// `[x, y, z]` in the message, `{x, y, z}` in the mirror.
    Point,
    /// Items of one shape; with a length, exactly that many.
    Array(&'static Shape, Option<usize>),
    Object(&'static [Field]),
    /// A serde externally tagged enum: unit variants, and variants with fields (or a point).
    Tagged(&'static [&'static str], &'static [(&'static str, Shape)]),
}

/// A field of an object: optional when the message may leave it out (a `None`).
#[derive(Clone, Copy, Debug)]
pub struct Field {
    pub name: &'static str,
    pub shape: Shape,
    pub optional: bool,
}

const fn f(name: &'static str, shape: Shape) -> Field {
    Field {
        name,
        shape,
        optional: false,
    }
}

const fn opt(name: &'static str, shape: Shape) -> Field {
    Field {
        name,
        shape,
        optional: true,
    }
}

/// A mirrored message's name, shape and what its schema says of it.
#[derive(Clone, Copy, Debug)]
pub struct Mirror {
    pub name: &'static str,
    pub body: Shape,
    /// Wrapped in the hrc envelope (`seq`, `stamp`, `body`), or the message as it came (JSON in).
    pub envelope: bool,
    pub description: Option<&'static str>,
}

/// The mirror of `key`'s messages; `None` for keys that carry no message (liveliness tokens).
pub fn for_key(key: &Key) -> Option<&'static Mirror> {
    Some(match key {
        Key::Hand(_) => &HAND,
        Key::Tracker(_) => &TRACKER,
        Key::TaskInput => &TASK_INPUT,
        Key::Goals => &GOALS,
        Key::Belief(_) => &BELIEF,
        Key::RobotState(_) => &ROBOT_STATE,
        Key::RobotCmd(_) => &ARM_COMMAND,
        Key::EStop(_) | Key::Operator(_) => &ESTOP,
        Key::TaskEvents => &TASK_EVENT,
        Key::Clock => &CLOCK,
        Key::SimTruth => &SIM_TRUTH,
        Key::Alive(..) => return None,
    })
}

impl Mirror {
    /// The JSON schema of the mirror.
    pub fn schema(&self) -> Value {
        let mut s = if self.envelope {
            let mut s = object_schema(&[
                f("seq", Shape::Count),
                f("stamp", Shape::Number),
                f("body", self.body),
            ]);
            s["description"] =
                json!("seq and stamp (s, the cell's clock) travel in every hrc envelope");
            s
        } else {
            schema_of(&self.body)
        };
        if let Some(d) = self.description {
            s["description"] = json!(d);
        }
        s["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
        s["title"] = json!(self.name);
        s
    }

    /// A message's serde JSON (the envelope's when [`Mirror::envelope`]) in the mirror's shape.
    pub fn reshape(&self, value: Value) -> Result<Value, ShapeError> {
        if !self.envelope {
            return reshape(&self.body, value, "");
        }
        let mut m = take_object(value, "")?;
        let body = m
            .remove("body")
            .ok_or_else(|| ShapeError::missing("", "body"))?;
        let mut out = Map::new();
        for k in ["seq", "stamp"] {
            out.insert(
                k.into(),
                m.remove(k).ok_or_else(|| ShapeError::missing("", k))?,
            );
        }
        if let Some(k) = m.keys().next() {
            return Err(ShapeError::new("", format!("unexpected field {k:?}")));
        }
        out.insert("body".into(), reshape(&self.body, body, "body")?);
        Ok(Value::Object(out))
    }
}

/// The schema of the liveliness channel: one message per token appearing or going away.
pub fn liveliness() -> (&'static str, Value) {
    (LIVELINESS.name, LIVELINESS.schema())
}

/// The liveliness channel's message.
pub const LIVELINESS: Mirror = Mirror {
    name: "hrc.Liveliness",
    body: Shape::Object(&[
        f("key", Shape::String),
        f("service", Shape::String),
        f("instance", Shape::String),
        f("alive", Shape::Bool),
    ]),
    envelope: false,
    description: None,
};

/// A message that does not have its mirror's shape: where, and what.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeError {
    pub path: String,
    pub why: String,
}

impl ShapeError {
    pub(crate) fn new(path: &str, why: String) -> Self {
        Self {
            path: if path.is_empty() {
                "(root)".into()
            } else {
                path.into()
            },
            why,
        }
    }
    fn missing(path: &str, field: &str) -> Self {
        Self::new(path, format!("missing field {field:?}"))
    }
}

impl fmt::Display for ShapeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path, self.why)
    }
}

impl std::error::Error for ShapeError {}

fn schema_of(shape: &Shape) -> Value {
    match shape {
        Shape::Number => json!({"type": "number"}),
        Shape::Unit => json!({"type": "number", "minimum": 0, "maximum": 1}),
        Shape::Count => json!({"type": "integer", "minimum": 0}),
        Shape::String => json!({"type": "string"}),
        Shape::Bool => json!({"type": "boolean"}),
        Shape::Enum(values) => json!({"type": "string", "enum": values}),
        Shape::Point => object_schema(&[
            f("x", Shape::Number),
            f("y", Shape::Number),
            f("z", Shape::Number),
        ]),
        Shape::Array(items, len) => {
            let mut s = json!({"type": "array", "items": schema_of(items)});
            if let Some(n) = len {
                s["minItems"] = json!(n);
                s["maxItems"] = json!(n);
            }
            s
        }
        Shape::Object(fields) => object_schema(fields),
        Shape::Tagged(units, variants) => {
            let kinds: Vec<&str> = units
                .iter()
                .copied()
                .chain(variants.iter().map(|(k, _)| *k))
                .collect();
            let mut properties = Map::new();
            properties.insert("kind".into(), json!({"type": "string", "enum": kinds}));
            for (k, v) in *variants {
                properties.insert((*k).into(), schema_of(v));
            }
            json!({
                "type": "object",
                "properties": properties,
                "required": ["kind"],
                "additionalProperties": false,
            })
        }
    }
}

fn object_schema(fields: &[Field]) -> Value {
    let required: Vec<&str> = fields
        .iter()
        .filter(|f| !f.optional)
        .map(|f| f.name)
        .collect();
    let properties: Map<String, Value> = fields
        .iter()
        .map(|f| (f.name.to_owned(), schema_of(&f.shape)))
        .collect();
    json!({
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": false,
    })
}

fn take_object(value: Value, path: &str) -> Result<Map<String, Value>, ShapeError> {
    match value {
        Value::Object(m) => Ok(m),
        other => Err(ShapeError::new(
            path,
            format!("an object expected, not {other}"),
        )),
    }
}

fn join(path: &str, field: &str) -> String {
    if path.is_empty() {
        field.into()
    } else {
        format!("{path}.{field}")
    }
}

/// `value` (serde's JSON of a message) in `shape`'s mirror form. Scalars pass as they are (the
/// codec has validated them); structure that is not the shape's is an error.
fn reshape(shape: &Shape, value: Value, path: &str) -> Result<Value, ShapeError> {
    match shape {
        Shape::Number
        | Shape::Unit
        | Shape::Count
        | Shape::String
        | Shape::Bool
        | Shape::Enum(_) => Ok(value),
        Shape::Point => match value {
            Value::Array(v) if v.len() == 3 => {
                let mut it = v.into_iter();
                let mut m = Map::new();
                for axis in ["x", "y", "z"] {
                    m.insert(axis.into(), it.next().expect("three"));
                }
                Ok(Value::Object(m))
            }
            other => Err(ShapeError::new(
                path,
                format!("a point [x, y, z] expected, not {other}"),
            )),
        },
        Shape::Array(items, _) => match value {
            Value::Array(v) => v
                .into_iter()
                .enumerate()
                .map(|(i, x)| reshape(items, x, &format!("{path}[{i}]")))
                .collect::<Result<_, _>>()
                .map(Value::Array),
            other => Err(ShapeError::new(
                path,
                format!("an array expected, not {other}"),
            )),
        },
        Shape::Object(fields) => {
            let mut m = take_object(value, path)?;
            let mut out = Map::new();
            for field in *fields {
                match m.remove(field.name) {
                    None | Some(Value::Null) if field.optional => {}
                    None => return Err(ShapeError::missing(path, field.name)),
                    Some(v) => {
                        let v = reshape(&field.shape, v, &join(path, field.name))?;
                        out.insert(field.name.into(), v);
                    }
                }
            }
            if let Some(k) = m.keys().next() {
                return Err(ShapeError::new(path, format!("unexpected field {k:?}")));
            }
            Ok(Value::Object(out))
        }
        Shape::Tagged(units, variants) => match value {
            Value::String(s) if units.contains(&s.as_str()) => Ok(json!({"kind": s})),
            Value::Object(m) if m.len() == 1 => {
                let (k, v) = m.into_iter().next().expect("one");
                let Some((name, inner)) = variants.iter().find(|(n, _)| *n == k) else {
                    return Err(ShapeError::new(path, format!("unknown variant {k:?}")));
                };
                let v = reshape(inner, v, &join(path, name))?;
                let mut out = Map::new();
                out.insert("kind".into(), json!(name));
                out.insert((*name).into(), v);
                Ok(Value::Object(out))
            }
            other => Err(ShapeError::new(
                path,
                format!("a variant expected, not {other}"),
            )),
        },
    }
}

const fn env(name: &'static str, body: Shape) -> Mirror {
    Mirror {
        name,
        body,
        envelope: true,
        description: None,
    }
}

const GOAL: Shape = Shape::Object(&[f("goal", Shape::String)]);

const HAND: Mirror = env(
    "hrc.HandSample",
    Shape::Object(&[f("position", Shape::Point), f("confidence", Shape::Unit)]),
);

const TRACKER: Mirror = Mirror {
    name: "hrc.TrackerJson",
    body: Shape::Object(&[
        f("t", Shape::Number),
        f("x", Shape::Number),
        f("y", Shape::Number),
        f("z", Shape::Number),
        f("confidence", Shape::Unit),
    ]),
    envelope: false,
    description: Some("an external tracker's sample, as perception parsed it"),
};

const TASK_INPUT: Mirror = Mirror {
    name: "hrc.TaskInput",
    body: Shape::Object(&[
        f("goal", Shape::String),
        f("done", Shape::Enum(&["human", "robot"])),
        opt("human", Shape::String),
    ]),
    envelope: false,
    description: Some("a goal done, from a console, pedal or button"),
};

const GOALS: Mirror = env(
    "hrc.GoalSet",
    Shape::Object(&[f(
        "goals",
        Shape::Array(
            &Shape::Object(&[
                f("id", Shape::String),
                f("position", Shape::Point),
                f("human_done", Shape::Bool),
                f("robot_done", Shape::Bool),
            ]),
            None,
        ),
    )]),
);

const BELIEF: Mirror = env(
    "hrc.Belief",
    Shape::Object(&[
        f("human", Shape::String),
        f(
            "goals",
            Shape::Array(
                &Shape::Object(&[f("goal", Shape::String), f("p", Shape::Unit)]),
                None,
            ),
        ),
        f("hand_seq", Shape::Count),
        f("hand", Shape::Point),
    ]),
);

const REASON: Shape = Shape::Object(&[f("reason", Shape::String)]);

const ROBOT_STATE: Mirror = env(
    "hrc.RobotState",
    Shape::Object(&[
        f("joints", Shape::Array(&Shape::Number, Some(7))),
        f("joint_velocities", Shape::Array(&Shape::Number, Some(7))),
        f("tool", Shape::Point),
        f("tool_velocity", Shape::Point),
        f(
            "mode",
            Shape::Enum(&[
                "moving",
                "holding",
                "stopping",
                "e_stop",
                "fault",
                "protective_stop",
                "awaiting_resume",
                "releasing",
            ]),
        ),
        opt(
            "fault",
            Shape::Tagged(
                &["no_command_yet", "e_stop_reset"],
                &[
                    ("command_expired", Shape::Object(&[f("seq", Shape::Count)])),
                    ("watchdog", Shape::Object(&[f("silent_for", Shape::Number)])),
                    (
                        "protective_stop",
                        Shape::Object(&[opt("separation", Shape::Number)]),
                    ),
                    ("e_stop", REASON),
                    ("arm", REASON),
                    ("awaiting_resume", Shape::Object(&[f("why", Shape::String)])),
                    (
                        "person_lost",
                        Shape::Object(&[
                            f(
                                "people",
                                Shape::Array(
                                    &Shape::Object(&[
                                        f("human", Shape::String),
                                        f("position", Shape::Point),
                                        f("unseen", Shape::Number),
                                    ]),
                                    None,
                                ),
                            ),
                            f("overflow", Shape::Bool),
                        ]),
                    ),
                ],
            ),
        ),
        f("cmd_seq", Shape::Count),
    ]),
);

const ARM_COMMAND: Mirror = env(
    "hrc.ArmCommand",
    Shape::Object(&[
        f(
            "action",
            Shape::Tagged(&["hold"], &[("velocity", Shape::Point)]),
        ),
        f("expires", Shape::Number),
        opt("hand_seq", Shape::Count),
        opt("belief_age", Shape::Number),
        f("coalesced", Shape::Count),
        f("epoch", Shape::Count),
    ]),
);

const ESTOP: Mirror = env(
    "hrc.EStop",
    Shape::Object(&[
        f(
            "action",
            Shape::Enum(&["engage", "reset", "resume", "clear"]),
        ),
        f("reason", Shape::String),
    ]),
);

const TASK_EVENT: Mirror = env(
    "hrc.TaskEvent",
    Shape::Object(&[f(
        "event",
        Shape::Tagged(
            &["robot_done"],
            &[
                (
                    "trial_started",
                    Shape::Object(&[f("algorithm", Shape::String)]),
                ),
                ("committed", GOAL),
                ("stamp_started", GOAL),
                ("stamped", GOAL),
                (
                    "tied",
                    Shape::Object(&[f("human", Shape::String), f("goal", Shape::String)]),
                ),
                ("trial_ended", Shape::Object(&[f("completed", Shape::Bool)])),
                ("abandoned", GOAL),
            ],
        ),
    )]),
);

const CLOCK: Mirror = env(
    "hrc.ClockTick",
    Shape::Object(&[f("time", Shape::Number), f("rate", Shape::Number)]),
);

const SIM_TRUTH: Mirror = env(
    "hrc.SimTruth",
    Shape::Object(&[
        f("trial_time", Shape::Number),
        f("dt", Shape::Number),
        f("hands", Shape::Array(&Shape::Point, None)),
        f("idle", Shape::Array(&Shape::Bool, None)),
        f("tool", Shape::Point),
        opt("arm_distance", Shape::Number),
        f("tool_speed", Shape::Number),
        f("protective_stop", Shape::Bool),
        f("robot_working", Shape::Bool),
        opt("robot_done", Shape::Number),
        opt("human_done", Shape::Number),
        f("boxes_completed", Shape::Count),
    ]),
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_points_and_tagged_enums_take_the_mirror_form() {
        let state = json!({"seq": 4, "stamp": 1.5, "body": {
            "joints": (vec![0.0; 7]), "joint_velocities": (vec![0.0; 7]),
            "tool": [0.5, 0.1, 0.2], "tool_velocity": [0.0, 0.0, 0.0],
            "mode": "protective_stop",
            "fault": {"protective_stop": {"separation": null}},
            "cmd_seq": 9,
        }});
        let m = ROBOT_STATE.reshape(state).unwrap();
        assert_eq!(m["body"]["tool"], json!({"x": 0.5, "y": 0.1, "z": 0.2}));
        assert_eq!(
            m["body"]["fault"],
            json!({"kind": "protective_stop", "protective_stop": {}})
        );
        let cmd = json!({"seq": 1, "stamp": 0.0, "body": {
            "action": "hold", "expires": 0.1, "hand_seq": null, "belief_age": 0.02,
            "coalesced": 0, "epoch": 1,
        }});
        let c = ARM_COMMAND.reshape(cmd).unwrap();
        assert_eq!(c["body"]["action"], json!({"kind": "hold"}));
        assert!(c["body"].get("hand_seq").is_none());
        let mut v = json!({"seq": 1, "stamp": 0.0, "body": {"action": {"velocity": [1.0, 2.0, 3.0]},
            "expires": 0.1, "coalesced": 0, "epoch": 1}});
        let r = ARM_COMMAND.reshape(v.clone()).unwrap();
        assert_eq!(r["body"]["action"]["velocity"]["z"], json!(3.0));
        // What is not the shape is named where it is.
        v["body"]["action"] = json!({"jump": 1});
        let e = ARM_COMMAND.reshape(v.clone()).unwrap_err();
        assert_eq!(e.path, "body.action");
        v["body"]["action"] = json!("hold");
        v["body"]["extra"] = json!(1);
        assert!(ARM_COMMAND.reshape(v).unwrap_err().why.contains("extra"));
    }

    #[test]
    fn a_tagged_enum_schema_names_every_kind_and_requires_only_the_kind() {
        let s = TASK_EVENT.schema();
        let event = &s["properties"]["body"]["properties"]["event"];
        assert_eq!(event["required"], json!(["kind"]));
        assert_eq!(event["properties"]["kind"]["enum"][0], "robot_done");
        assert_eq!(event["properties"]["tied"]["type"], "object");
        let truth = SIM_TRUTH.schema();
        let hands = &truth["properties"]["body"]["properties"]["hands"];
        assert_eq!(hands["items"]["type"], "object");
    }
}
