//! A JSON schema (draft 2020-12) for the JSON mirror of every message, so Foxglove shows every field
//! with no plugin and a script can validate what it reads. Each schema is strict: every field is
//! required and no other is allowed, so a message type that changes without its schema fails the
//! recording tests (they validate every mirrored message with PyPI `jsonschema`).

use hrc_msgs::keys::Key;
use serde_json::{Value, json};

/// The schema name and schema of the JSON mirror of `key`'s messages; `None` for keys that carry
/// no message (liveliness tokens).
pub fn for_key(key: &Key) -> Option<(&'static str, Value)> {
    let (name, body) = match key {
        Key::Hand(_) => ("hrc.HandSample", hand()),
        Key::Tracker(_) => return Some(("hrc.TrackerJson", tracker())),
        Key::TaskInput => return Some(("hrc.TaskInput", task_input())),
        Key::Goals => ("hrc.GoalSet", goals()),
        Key::Belief(_) => ("hrc.Belief", belief()),
        Key::RobotState(_) => ("hrc.RobotState", robot_state()),
        Key::RobotCmd(_) => ("hrc.ArmCommand", arm_command()),
        Key::EStop(_) | Key::Operator(_) => ("hrc.EStop", estop()),
        Key::TaskEvents => ("hrc.TaskEvent", task_event()),
        Key::Clock => ("hrc.ClockTick", clock()),
        Key::SimTruth => ("hrc.SimTruth", sim_truth()),
        Key::Alive(..) => return None,
    };
    Some((name, envelope(name, body)))
}

/// The schema of the liveliness channel: one message per token appearing or going away.
pub fn liveliness() -> (&'static str, Value) {
    let name = "hrc.Liveliness";
    let mut s = object([
        ("key", string()),
        ("service", string()),
        ("instance", string()),
        ("alive", boolean()),
    ]);
    s["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    s["title"] = json!(name);
    (name, s)
}

fn envelope(title: &str, body: Value) -> Value {
    let mut s = object([("seq", integer()), ("stamp", number()), ("body", body)]);
    s["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    s["title"] = json!(title);
    s["description"] = json!("seq and stamp (s, the cell's clock) travel in every hrc envelope");
    s
}

fn object<const N: usize>(fields: [(&str, Value); N]) -> Value {
    let required: Vec<&str> = fields.iter().map(|(k, _)| *k).collect();
    let properties: serde_json::Map<String, Value> =
        fields.into_iter().map(|(k, v)| (k.to_owned(), v)).collect();
    json!({
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": false,
    })
}

fn number() -> Value {
    json!({"type": "number"})
}
fn integer() -> Value {
    json!({"type": "integer", "minimum": 0})
}
fn string() -> Value {
    json!({"type": "string"})
}
fn boolean() -> Value {
    json!({"type": "boolean"})
}
fn nullable(v: Value) -> Value {
    json!({"anyOf": [v, {"type": "null"}]})
}
fn array(items: Value, len: Option<usize>) -> Value {
    match len {
        Some(n) => json!({"type": "array", "items": items, "minItems": n, "maxItems": n}),
        None => json!({"type": "array", "items": items}),
    }
}
fn vec3() -> Value {
    array(number(), Some(3))
}
/// A serde externally tagged enum: unit variants as strings, the others as one-key objects.
fn tagged<const N: usize>(units: &[&str], variants: [(&str, Value); N]) -> Value {
    let mut any: Vec<Value> = vec![];
    if !units.is_empty() {
        any.push(json!({"type": "string", "enum": units}));
    }
    any.extend(variants.into_iter().map(|(k, v)| object([(k, v)])));
    json!({"anyOf": any})
}

fn hand() -> Value {
    object([
        ("position", vec3()),
        (
            "confidence",
            json!({"type": "number", "minimum": 0, "maximum": 1}),
        ),
    ])
}

fn tracker() -> Value {
    let mut s = object([
        ("t", number()),
        ("x", number()),
        ("y", number()),
        ("z", number()),
        (
            "confidence",
            json!({"type": "number", "minimum": 0, "maximum": 1}),
        ),
    ]);
    s["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    s["title"] = json!("hrc.TrackerJson");
    s["description"] = json!("an external tracker's sample, as perception parsed it");
    s
}

fn task_input() -> Value {
    let mut s = object([
        ("goal", string()),
        ("done", json!({"enum": ["human", "robot"]})),
    ]);
    s["properties"]["human"] = string();
    s["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    s["title"] = json!("hrc.TaskInput");
    s["description"] = json!("a goal done, from a console, pedal or button");
    s
}

fn goals() -> Value {
    object([(
        "goals",
        array(
            object([
                ("id", string()),
                ("position", vec3()),
                ("human_done", boolean()),
                ("robot_done", boolean()),
            ]),
            None,
        ),
    )])
}

fn belief() -> Value {
    object([
        ("human", string()),
        (
            "goals",
            array(
                object([
                    ("goal", string()),
                    ("p", json!({"type": "number", "minimum": 0, "maximum": 1})),
                ]),
                None,
            ),
        ),
        ("hand_seq", integer()),
        ("hand", vec3()),
    ])
}

fn robot_state() -> Value {
    let fault = tagged(
        &["no_command_yet", "e_stop_reset"],
        [
            ("command_expired", object([("seq", integer())])),
            ("watchdog", object([("silent_for", number())])),
            (
                "protective_stop",
                object([("separation", nullable(number()))]),
            ),
            ("e_stop", object([("reason", string())])),
            ("arm", object([("reason", string())])),
            ("awaiting_resume", object([("why", string())])),
        ],
    );
    object([
        ("joints", array(number(), Some(7))),
        ("joint_velocities", array(number(), Some(7))),
        ("tool", vec3()),
        ("tool_velocity", vec3()),
        (
            "mode",
            json!({"type": "string", "enum": ["moving", "holding", "stopping", "e_stop", "fault", "protective_stop", "awaiting_resume"]}),
        ),
        ("fault", nullable(fault)),
        ("cmd_seq", integer()),
    ])
}

fn arm_command() -> Value {
    object([
        ("action", tagged(&["hold"], [("velocity", vec3())])),
        ("expires", number()),
        ("hand_seq", nullable(integer())),
        ("belief_age", nullable(number())),
        ("coalesced", integer()),
        ("epoch", integer()),
    ])
}

fn estop() -> Value {
    object([
        (
            "action",
            json!({"type": "string", "enum": ["engage", "reset", "resume"]}),
        ),
        ("reason", string()),
    ])
}

fn task_event() -> Value {
    let goal = || object([("goal", string())]);
    object([(
        "event",
        tagged(
            &["robot_done"],
            [
                ("trial_started", object([("algorithm", string())])),
                ("committed", goal()),
                ("stamp_started", goal()),
                ("stamped", goal()),
                ("tied", object([("human", string()), ("goal", string())])),
                ("trial_ended", object([("completed", boolean())])),
                ("abandoned", goal()),
            ],
        ),
    )])
}

fn clock() -> Value {
    object([("time", number()), ("rate", number())])
}

fn sim_truth() -> Value {
    object([
        ("trial_time", number()),
        ("dt", number()),
        ("hands", array(vec3(), None)),
        ("idle", array(boolean(), None)),
        ("tool", vec3()),
        ("arm_distance", nullable(number())),
        ("tool_speed", number()),
        ("protective_stop", boolean()),
        ("robot_working", boolean()),
        ("robot_done", nullable(number())),
        ("human_done", nullable(number())),
        ("boxes_completed", integer()),
    ])
}
