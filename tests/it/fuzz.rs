//! The fuzz targets' checks (`fuzz/src/checks.rs`) on the stable toolchain, on every seed
//! (`fuzz/seeds/<target>/`) and every input that once crashed a target (`fuzz/regressions/<target>/`).
//! `fuzz/run.sh` does the fuzzing itself (nightly, libFuzzer); this keeps what it found fixed.

#[path = "../../fuzz/src/checks.rs"]
mod checks;

use hrc_msgs::msg::{
    ArmCommand, BeliefMsg, ClockTick, EStopMsg, GoalSet, HandSample, RobotState, SimTruth,
    TaskEventMsg,
};
use std::path::Path;

/// A target's check: panics on a broken invariant.
type Check = fn(&[u8]);

/// Each target's name (its folder) and its check.
const TARGETS: [(&str, Check); 15] = [
    ("any_message", checks::any_message),
    ("decode_hand", checks::message::<HandSample>),
    ("decode_goals", checks::message::<GoalSet>),
    ("decode_belief", checks::message::<BeliefMsg>),
    ("decode_robot_state", checks::message::<RobotState>),
    ("decode_arm_cmd", checks::message::<ArmCommand>),
    ("decode_task_event", checks::message::<TaskEventMsg>),
    ("decode_clock", checks::message::<ClockTick>),
    ("decode_estop", checks::message::<EStopMsg>),
    ("decode_sim_truth", checks::message::<SimTruth>),
    ("recording", checks::recording),
    ("tracker_json", checks::tracker_json),
    ("key", checks::key),
    ("track", checks::track),
    ("scene", checks::scene),
];

fn inputs(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return vec![];
    };
    let mut out: Vec<(String, Vec<u8>)> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.display().to_string(), std::fs::read(&p).unwrap()))
        .collect();
    out.sort();
    out
}

#[test]
fn every_seed_and_regression_input_passes_its_targets_checks() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut checked = 0;
    for (target, check) in TARGETS {
        let seeds = inputs(&root.join("seeds").join(target));
        assert!(!seeds.is_empty(), "fuzz target {target} has no seeds");
        for (name, bytes) in seeds
            .iter()
            .chain(&inputs(&root.join("regressions").join(target)))
        {
            let outcome = std::panic::catch_unwind(|| check(bytes));
            assert!(outcome.is_ok(), "{target} fails on {name}");
            checked += 1;
        }
    }
    // Every target the fuzz crate declares is here, and nothing else.
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let declared = manifest.matches("[[bin]]").count();
    assert_eq!(
        declared,
        TARGETS.len(),
        "fuzz/Cargo.toml declares {declared} targets"
    );
    for (target, _) in TARGETS {
        assert!(
            root.join("fuzz_targets")
                .join(format!("{target}.rs"))
                .exists(),
            "fuzz/fuzz_targets/{target}.rs"
        );
    }
    eprintln!("{checked} inputs checked");
}

/// The checks pass good input and refuse garbage quietly (they panic only on a broken invariant).
#[test]
fn the_checks_pass_good_input_and_garbage_alike() {
    // A valid key renders back to itself; a key of another cell is simply not ours.
    checks::key(b"hrc/cell1/robot/wam/cmd");
    checks::key(b"hrc/other/robot/wam/cmd");
    // Garbage is refused without a panic.
    checks::any_message(b"\x01\x05garbage");
    // The message check asserts round trips: bytes with trailing data never decode.
    let golden = hex("010802000000000000144000026f70");
    checks::message::<EStopMsg>(&golden);
    let mut trailing = golden.clone();
    trailing.push(0);
    assert!(hrc_msgs::decode::<EStopMsg>(&trailing).is_err());
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}
