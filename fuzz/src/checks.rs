//! What every decoder of outside input must do with any bytes at all: return an error or a value
//! that holds its invariants, and never panic. The fuzz targets call these; so does the regression
//! test (`tests/fuzz.rs`) on every input under `fuzz/regressions/`, on the stable toolchain.

use hrc_msgs::msg::{
    ArmCommand, BeliefMsg, ClockTick, EStopMsg, GoalSet, HandSample, Message, RobotState, SimTruth,
    TaskEventMsg, TrackerJson,
};
use hrc_msgs::{Keys, decode, encode};

/// A bus message: a decoded one is valid, encodes, and encodes back to the same bytes.
pub fn message<M: Message>(data: &[u8]) {
    let Ok(env) = decode::<M>(data) else { return };
    assert!(
        env.stamp.is_finite(),
        "{} with stamp {}",
        M::NAME,
        env.stamp
    );
    if let Err(e) = env.body.validate() {
        panic!("decode returned an invalid {}: {e}", M::NAME);
    }
    let bytes = encode(&env).expect("a decoded message encodes");
    let again = decode::<M>(&bytes).expect("an encoded message decodes");
    assert_eq!(
        encode(&again).expect("and encodes again"),
        bytes,
        "{} does not round-trip",
        M::NAME
    );
}

/// A message its subscriber on `key` takes has its recording mirror, in the shape the mirror's
/// schema (the one Foxglove parses) says.
fn mirrored(data: &[u8], key: impl FnOnce(&Keys) -> String) {
    let keys = Keys::new(&"cell1".parse().expect("a valid cell"));
    let key = keys.parse(&key(&keys)).expect("one of the cell's keys");
    if hrc_msgs::Sample::decode(key.clone(), data).is_ok()
        && let Err(e) = hrc_record::mirror::to_json(&key, data)
    {
        panic!("a valid message has no mirror: {e}");
    }
}

/// Any bus message, by its kind byte: the decoder each key's subscriber would use, and the
/// recording's mirror of what it takes.
pub fn any_message(data: &[u8]) {
    let (h1, wam) = (
        hrc_msgs::HumanId::numbered(1),
        "wam".parse().expect("a valid arm"),
    );
    match data.get(1) {
        Some(1) => mirrored(data, |k| k.hand(&h1)),
        Some(2) => mirrored(data, |k| k.goals()),
        Some(3) => mirrored(data, |k| k.belief(&h1)),
        Some(4) => mirrored(data, |k| k.robot_state(&wam)),
        Some(5) => mirrored(data, |k| k.robot_cmd(&wam)),
        Some(6) => mirrored(data, |k| k.task_events()),
        Some(7) => mirrored(data, |k| k.clock()),
        Some(8) => mirrored(data, |k| k.estop(&wam)),
        Some(9) => mirrored(data, |k| k.sim_truth()),
        _ => {}
    }
    match data.get(1) {
        Some(1) => message::<HandSample>(data),
        Some(2) => message::<GoalSet>(data),
        Some(3) => message::<BeliefMsg>(data),
        Some(4) => message::<RobotState>(data),
        Some(5) => message::<ArmCommand>(data),
        Some(6) => message::<TaskEventMsg>(data),
        Some(7) => message::<ClockTick>(data),
        Some(8) => message::<EStopMsg>(data),
        Some(9) => message::<SimTruth>(data),
        _ => {
            // Wrong kinds are refused by every decoder.
            assert!(decode::<HandSample>(data).is_err());
            assert!(decode::<ArmCommand>(data).is_err());
        }
    }
}

/// Tracker JSON: a parsed sample is finite with a confidence in [0, 1], and survives JSON again.
pub fn tracker_json(data: &[u8]) {
    let Ok(m) = TrackerJson::parse(data) else {
        return;
    };
    assert!([m.t, m.x, m.y, m.z].iter().all(|v| v.is_finite()), "{m:?}");
    assert!((0.0..=1.0).contains(&m.confidence), "{m:?}");
    let text = serde_json::to_vec(&m).expect("a sample is JSON");
    assert_eq!(TrackerJson::parse(&text).expect("its JSON parses"), m);
}

/// A key from the bus: one this cell's table knows renders back to itself.
pub fn key(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let keys = Keys::new(&"cell1".parse().expect("a valid cell"));
    let Some(k) = keys.parse(text) else { return };
    let rendered = keys.render(&k);
    assert_eq!(rendered, text, "{k:?}");
}

/// A hand-track file, CSV or JSON Lines: every sample is finite, and names a line of the file.
pub fn track(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let lines = text.lines().count();
    for parsed in [
        hrc_world::track::parse_csv(text, "fuzz"),
        hrc_world::track::parse_jsonl(text, "fuzz"),
    ] {
        let Ok(samples) = parsed else { continue };
        assert!(!samples.is_empty(), "a track without samples is an error");
        for s in samples {
            let p = s.sample.position;
            assert!(
                s.sample.t.is_finite() && p.iter().all(|v| v.is_finite()),
                "{s:?}"
            );
            assert!((1..=lines).contains(&s.line), "line {} of {lines}", s.line);
        }
    }
}

/// A scene file: a scene that loads has finite goals, and everything built from it is built or
/// refused, never a panic.
pub fn scene(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(scene) = hrc_scene::Scene::from_toml(text, "fuzz") else {
        return;
    };
    let goals = scene.goal_positions();
    assert!(
        goals.iter().all(|g| g.iter().all(|v| v.is_finite())),
        "{goals:?}"
    );
    let _ = scene.restriction_set();
    let _ = scene.attractor();
    let _ = hrc_core::predict::GoalPredictor::new(scene.predictor.clone(), goals);
}

/// A recording, whole or cut anywhere: read without a panic, and a read one scores without one.
pub fn recording(data: &[u8]) {
    let Ok(rec) = hrc_record::Recording::from_bytes(data) else {
        return;
    };
    let scene = hrc_scene::Scene::default();
    let cell = "cell1".parse().expect("a valid cell");
    let score = hrc_record::analyze::score(&rec, &cell, &scene, Default::default());
    for v in score.metrics.into_array().into_iter().flatten() {
        assert!(!v.is_nan(), "{score:?}");
    }
}
