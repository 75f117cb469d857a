//! A view [`Frame`] drawn in Foxglove's well-known schemas. Pure: a frame and its time in, encoded
//! messages out, the same for a recording and for the live server.
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/hrc/scene` | `foxglove.SceneUpdate` | the boxes coloured by state, the arm's link capsules coloured by mode, each hand with its trail, the protective separation distance about every link |
//! | `/hrc/tf` | `foxglove.FrameTransforms` | `base_link` to the tool and to each hand |
//! | `/hrc/belief/<person>` | `hrc.BeliefPlot` (JSON) | each goal's probability as a number named by the goal (`.p.box1`), and the likeliest goal |
//! | `/hrc/events` | `foxglove.Log` | each task event, in words |
//!
//! Every update replaces the whole scene (it deletes every entity first), so a person or an arm
//! that is gone is gone from the picture too.

use foxglove::Encode;
use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms, LinePrimitive, Log,
    Point3, Pose, Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate, SpherePrimitive,
    TextPrimitive, Timestamp, Vector3, line_primitive, log, scene_entity_deletion,
};
use hrc_record::{Derived, DerivedSchema};
use hrc_view::model::{ArmView, Frame, GoalView, HandView};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::sync::Arc;

pub const SCENE_TOPIC: &str = "/hrc/scene";
pub const TF_TOPIC: &str = "/hrc/tf";
pub const EVENTS_TOPIC: &str = "/hrc/events";
/// The frame everything is drawn in: the robot's base, as the ROS 2 bridge names it.
pub const FRAME: &str = "base_link";
/// The side of a box as drawn, m.
const BOX: f64 = 0.1;
/// A hand's sphere, m.
const HAND: f64 = 0.08;

/// The topic of `human`'s belief.
pub fn belief_topic(human: &str) -> String {
    format!("/hrc/belief/{human}")
}

/// The schema a Foxglove type carries, once.
fn schema_of<T: Encode>() -> Arc<DerivedSchema> {
    let s = T::get_schema().expect("every Foxglove well-known type has a schema");
    Arc::new(DerivedSchema {
        name: s.name,
        encoding: s.encoding,
        data: s.data.into_owned(),
        message_encoding: T::get_message_encoding(),
    })
}

fn encode<T: Encode>(m: &T) -> Vec<u8> {
    let mut buf = Vec::with_capacity(m.encoded_len().unwrap_or(256));
    // Into a Vec, which grows: prost cannot run out of room.
    let _ = m.encode(&mut buf);
    buf
}

/// Draws frames; remembers which events and beliefs it has already sent.
pub struct Scene {
    scene: Arc<DerivedSchema>,
    tf: Arc<DerivedSchema>,
    log: Arc<DerivedSchema>,
    belief: Option<Arc<DerivedSchema>>,
    events_seen: u64,
    /// Per person, the stamp of the belief last sent.
    beliefs_sent: BTreeMap<String, f64>,
}

impl Default for Scene {
    fn default() -> Self {
        Self::new()
    }
}

impl Scene {
    pub fn new() -> Self {
        Self {
            scene: schema_of::<SceneUpdate>(),
            tf: schema_of::<FrameTransforms>(),
            log: schema_of::<Log>(),
            belief: None,
            events_seen: 0,
            beliefs_sent: BTreeMap::new(),
        }
    }

    /// `frame` at `log_time` (ns): the scene and the transforms, each belief that is new, each
    /// event not sent before.
    pub fn draw(&mut self, frame: &Frame, log_time: u64, out: &mut Vec<Derived>) {
        let stamp = timestamp(log_time);
        let msg = |topic: &str, schema: &Arc<DerivedSchema>, data: Vec<u8>| Derived {
            topic: topic.to_owned(),
            schema: schema.clone(),
            data,
            log_time,
        };
        out.push(msg(SCENE_TOPIC, &self.scene, encode(&scene(frame, stamp))));
        out.push(msg(TF_TOPIC, &self.tf, encode(&transforms(frame, stamp))));

        let ids: Vec<&str> = frame.goals.iter().map(|g| g.id.as_str()).collect();
        for b in &frame.beliefs {
            if self.beliefs_sent.get(&b.human) == Some(&b.stamp) {
                continue;
            }
            // Made with the first belief, when the goals are known: Foxglove offers each by name.
            let belief = self
                .belief
                .get_or_insert_with(|| Arc::new(belief_schema(&ids)))
                .clone();
            self.beliefs_sent.insert(b.human.clone(), b.stamp);
            let p: Map<String, Value> = ids
                .iter()
                .zip(&b.p)
                .map(|(id, p)| ((*id).to_owned(), json!(short(*p))))
                .collect();
            let mut m = json!({"human": b.human, "stamp": b.stamp, "open": b.open, "p": p});
            if let Some((goal, p)) = b.top.first() {
                m["top"] = json!(goal);
                m["top_p"] = json!(p);
            }
            out.push(msg(
                &belief_topic(&b.human),
                &belief,
                m.to_string().into_bytes(),
            ));
        }

        // The events since the last draw (a frame holds the last 64).
        let new = frame.events_total.saturating_sub(self.events_seen);
        self.events_seen = frame.events_total;
        let skip = frame
            .events
            .len()
            .saturating_sub(usize::try_from(new).unwrap_or(usize::MAX));
        for e in &frame.events[skip..] {
            let m = Log {
                timestamp: Some(stamp),
                level: log::Level::Info as i32,
                message: e.text.clone(),
                name: format!("hrc.task.{}", e.kind),
                file: String::new(),
                line: 0,
            };
            out.push(msg(EVENTS_TOPIC, &self.log, encode(&m)));
        }
    }
}

/// An f32 as the f64 of its shortest decimal (0.3, not 0.30000001192092896).
fn short(p: f32) -> f64 {
    p.to_string().parse().unwrap_or(f64::from(p))
}

fn timestamp(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

/// The JSON schema of a belief, one number per goal the cell had when the channel began (a goal
/// added later is still a number, and still plots).
fn belief_schema(goals: &[&str]) -> DerivedSchema {
    let p: Map<String, Value> = goals
        .iter()
        .map(|g| {
            (
                (*g).to_owned(),
                json!({"type": "number", "minimum": 0, "maximum": 1}),
            )
        })
        .collect();
    let schema = json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "hrc.BeliefPlot",
        "description": "a person's belief: each goal's probability by name, to plot",
        "type": "object",
        "properties": {
            "human": {"type": "string"},
            "stamp": {"type": "number", "description": "cell time of the hand sample it includes, s"},
            "open": {"type": "integer", "minimum": 0},
            "top": {"type": "string"},
            "top_p": {"type": "number", "minimum": 0, "maximum": 1},
            "p": {
                "type": "object",
                "properties": p,
                "additionalProperties": {"type": "number", "minimum": 0, "maximum": 1},
            },
        },
        "required": ["human", "stamp", "open", "p"],
        "additionalProperties": false,
    });
    DerivedSchema {
        name: "hrc.BeliefPlot".into(),
        encoding: "jsonschema".into(),
        data: schema.to_string().into_bytes(),
        message_encoding: "json".into(),
    }
}

fn v3(p: [f64; 3]) -> Vector3 {
    Vector3 {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

fn identity() -> Quaternion {
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    }
}

fn at(p: [f64; 3]) -> Pose {
    Pose {
        position: Some(v3(p)),
        orientation: Some(identity()),
    }
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

fn entity(id: String, stamp: Timestamp) -> SceneEntity {
    SceneEntity {
        timestamp: Some(stamp),
        frame_id: FRAME.into(),
        id,
        ..SceneEntity::default()
    }
}

fn label(p: [f64; 3], text: String) -> TextPrimitive {
    TextPrimitive {
        pose: Some(at(p)),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: Some(rgba(1.0, 1.0, 1.0, 1.0)),
        text,
    }
}

fn sphere(p: [f64; 3], d: f64, color: Color) -> SpherePrimitive {
    SpherePrimitive {
        pose: Some(at(p)),
        size: Some(v3([d, d, d])),
        color: Some(color),
    }
}

/// The whole scene of `frame`.
pub fn scene(frame: &Frame, stamp: Timestamp) -> SceneUpdate {
    let mut entities: Vec<SceneEntity> = frame.goals.iter().map(|g| goal(g, stamp)).collect();
    for arm in &frame.arms {
        entities.extend(arm_entities(arm, stamp));
    }
    entities.extend(frame.hands.iter().map(|h| hand(h, stamp)));
    SceneUpdate {
        deletions: vec![SceneEntityDeletion {
            timestamp: Some(stamp),
            r#type: scene_entity_deletion::Type::All as i32,
            id: String::new(),
        }],
        entities,
    }
}

/// A box's colour by state: open grey, claimed by the robot amber, stamped blue, tied violet, both
/// green.
pub fn goal_color(state: &str) -> Color {
    match state {
        "claimed" => rgba(1.0, 0.65, 0.1, 0.9),
        "stamped" => rgba(0.2, 0.5, 1.0, 0.9),
        "tied" => rgba(0.65, 0.35, 0.9, 0.9),
        "done" => rgba(0.15, 0.7, 0.3, 0.9),
        _ => rgba(0.6, 0.6, 0.6, 0.9),
    }
}

fn goal(g: &GoalView, stamp: Timestamp) -> SceneEntity {
    let top = [g.position[0], g.position[1], g.position[2] + BOX];
    SceneEntity {
        cubes: vec![CubePrimitive {
            pose: Some(at(g.position)),
            size: Some(v3([BOX, BOX, BOX])),
            color: Some(goal_color(g.state)),
        }],
        texts: vec![label(top, format!("{} ({})", g.id, g.state))],
        metadata: vec![kv("state", g.state)],
        ..entity(format!("goal/{}", g.id), stamp)
    }
}

fn kv(key: &str, value: &str) -> foxglove::messages::KeyValuePair {
    foxglove::messages::KeyValuePair {
        key: key.into(),
        value: value.into(),
    }
}

/// The arm's colour by mode: moving blue, holding slate, stopping or in a protective stop amber,
/// e-stopped or faulted red, awaiting the operator's resume yellow.
pub fn arm_color(mode: &str) -> Color {
    match mode {
        "moving" => rgba(0.3, 0.55, 0.95, 1.0),
        "stopping" | "protective_stop" | "releasing" => rgba(1.0, 0.6, 0.0, 1.0),
        "estop" | "fault" => rgba(0.9, 0.1, 0.1, 1.0),
        "awaiting_resume" => rgba(0.95, 0.85, 0.2, 1.0),
        _ => rgba(0.55, 0.6, 0.7, 1.0),
    }
}

/// The rotation taking +z to `d` (a unit vector).
fn z_to(d: [f64; 3]) -> Quaternion {
    // Half-way between z and d, normalised: q = (z × d, 1 + z·d).
    let (x, y, w) = (-d[1], d[0], 1.0 + d[2]);
    let n = (x * x + y * y + w * w).sqrt();
    if n < 1e-9 {
        // d = −z: half a turn about x.
        return Quaternion {
            x: 1.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
    }
    Quaternion {
        x: x / n,
        y: y / n,
        z: 0.0,
        w: w / n,
    }
}

/// The arm's four link capsules, each `grow` m fatter than the link (0: the link itself).
fn capsules(
    arm: &ArmView,
    grow: f64,
    color: Color,
) -> (Vec<CylinderPrimitive>, Vec<SpherePrimitive>) {
    let mut cylinders = vec![];
    let mut spheres = vec![];
    for l in &arm.links {
        let (a, b, r) = ([l[0], l[1], l[2]], [l[3], l[4], l[5]], l[6] + grow);
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        spheres.push(sphere(a, 2.0 * r, color));
        spheres.push(sphere(b, 2.0 * r, color));
        if len > 1e-6 {
            cylinders.push(CylinderPrimitive {
                pose: Some(Pose {
                    position: Some(v3([
                        (a[0] + b[0]) / 2.0,
                        (a[1] + b[1]) / 2.0,
                        (a[2] + b[2]) / 2.0,
                    ])),
                    orientation: Some(z_to([d[0] / len, d[1] / len, d[2] / len])),
                }),
                size: Some(v3([2.0 * r, 2.0 * r, len])),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(color),
            });
        }
    }
    (cylinders, spheres)
}

fn arm_entities(arm: &ArmView, stamp: Timestamp) -> Vec<SceneEntity> {
    let (cylinders, spheres) = capsules(arm, 0.0, arm_color(arm.mode));
    let above = [arm.tool[0], arm.tool[1], arm.tool[2] + 0.15];
    let mut out = vec![SceneEntity {
        cylinders,
        spheres,
        texts: vec![label(above, format!("{}: {}", arm.arm, arm.why))],
        metadata: vec![kv("mode", arm.mode)],
        ..entity(format!("arm/{}", arm.arm), stamp)
    }];
    if let Some(psd) = arm.protective_distance {
        // The protective separation distance S_p at the tool's speed, about every link: a hand
        // inside it stops the arm (ISO/TS 15066 speed and separation monitoring). Red while the
        // nearest hand is inside.
        let near = arm.separation.is_some_and(|s| s < psd);
        let shade = if near {
            rgba(1.0, 0.3, 0.1, 0.22)
        } else {
            rgba(0.3, 0.8, 1.0, 0.1)
        };
        let (cylinders, spheres) = capsules(arm, psd, shade);
        let text = match arm.separation {
            Some(s) => format!("S_p {psd:.2} m, nearest hand {s:.2} m"),
            None => format!("S_p {psd:.2} m"),
        };
        let low = [arm.tool[0], arm.tool[1], arm.tool[2] - 0.1];
        out.push(SceneEntity {
            cylinders,
            spheres,
            texts: vec![label(low, text)],
            ..entity(format!("arm/{}/separation", arm.arm), stamp)
        });
    }
    out
}

fn hand(h: &HandView, stamp: Timestamp) -> SceneEntity {
    let points: Vec<Point3> = h
        .trail
        .iter()
        .map(|p| Point3 {
            x: p[0],
            y: p[1],
            z: p[2],
        })
        .collect();
    let above = [h.position[0], h.position[1], h.position[2] + 0.1];
    SceneEntity {
        spheres: vec![sphere(h.position, HAND, rgba(1.0, 0.8, 0.6, 1.0))],
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: Some(at([0.0; 3])),
            thickness: 3.0,
            scale_invariant: true,
            points,
            color: Some(rgba(1.0, 0.8, 0.6, 0.7)),
            colors: vec![],
            indices: vec![],
        }],
        texts: vec![label(above, h.human.clone())],
        ..entity(format!("hand/{}", h.human), stamp)
    }
}

/// `base_link` to the tool of each arm (`<arm>_tool`) and to each hand (`<person>_hand`).
pub fn transforms(frame: &Frame, stamp: Timestamp) -> FrameTransforms {
    let tf = |child: String, p: [f64; 3]| FrameTransform {
        timestamp: Some(stamp),
        parent_frame_id: FRAME.into(),
        child_frame_id: child,
        translation: Some(v3(p)),
        rotation: Some(identity()),
    };
    let mut transforms: Vec<FrameTransform> = frame
        .arms
        .iter()
        .map(|a| tf(format!("{}_tool", a.arm), a.tool))
        .collect();
    transforms.extend(
        frame
            .hands
            .iter()
            .map(|h| tf(format!("{}_hand", h.human), h.position)),
    );
    FrameTransforms { transforms }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn z_turns_onto_every_axis() {
        let rotate = |q: &Quaternion, v: [f64; 3]| {
            // v' = v + 2w(u × v) + 2u × (u × v), u = (x, y, z).
            let u = [q.x, q.y, q.z];
            let cross = |a: [f64; 3], b: [f64; 3]| {
                [
                    a[1] * b[2] - a[2] * b[1],
                    a[2] * b[0] - a[0] * b[2],
                    a[0] * b[1] - a[1] * b[0],
                ]
            };
            let t = cross(u, v);
            let t2 = cross(u, t);
            [0, 1, 2].map(|i| v[i] + 2.0 * q.w * t[i] + 2.0 * t2[i])
        };
        let s = 1.0 / 3f64.sqrt();
        for d in [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [s, -s, s],
        ] {
            let got = rotate(&z_to(d), [0.0, 0.0, 1.0]);
            for i in 0..3 {
                assert!((got[i] - d[i]).abs() < 1e-12, "{d:?}: {got:?}");
            }
        }
    }

    #[test]
    fn a_belief_schema_names_every_goal_and_parses_as_json() {
        let s = belief_schema(&["box1", "box2"]);
        let v: Value = serde_json::from_slice(&s.data).unwrap();
        assert_eq!(v["properties"]["p"]["properties"]["box2"]["type"], "number");
        assert_eq!(s.message_encoding, "json");
    }
}
