//! The codec per message: encode and decode (decode includes validation), beside a baseline of
//! copying the same number of bytes, in the same run.
//!
//! `cargo bench -p hrc-msgs`

use divan::{Bencher, black_box};
use hrc_msgs::msg::*;
use hrc_msgs::{Envelope, decode, encode};

fn main() {
    divan::main();
}

fn hand() -> Envelope<HandSample> {
    Envelope {
        seq: 300,
        stamp: 1.5,
        body: HandSample {
            position: [0.6, -0.1, -0.3],
            confidence: 0.75,
        },
    }
}

fn belief(goals: usize) -> Envelope<BeliefMsg> {
    let goals = (0..goals)
        .map(|i| GoalProb {
            goal: format!("box{i}").parse().unwrap(),
            p: 1.0 / goals as f64,
        })
        .collect();
    Envelope {
        seq: 7,
        stamp: 2.25,
        body: BeliefMsg {
            human: "h1".parse().unwrap(),
            goals,
            hand_seq: 300,
            hand: [1.0, 0.0, -0.25],
        },
    }
}

fn cmd() -> Envelope<ArmCommand> {
    Envelope {
        seq: 42,
        stamp: 3.0,
        body: ArmCommand {
            action: ArmAction::Velocity([0.1, 0.0, -0.05]),
            expires: 3.05,
            hand_seq: Some(300),
            belief_age: Some(0.0125),
            coalesced: 0,
            epoch: 0,
        },
    }
}

fn state() -> Envelope<RobotState> {
    Envelope {
        seq: 9,
        stamp: 3.0,
        body: RobotState {
            joints: [0.1; 7],
            joint_velocities: [0.0; 7],
            tool: [0.3, 0.0, 0.05],
            tool_velocity: [0.0; 3],
            mode: ArmMode::Moving,
            fault: None,
            cmd_seq: 42,
        },
    }
}

#[divan::bench]
fn encode_hand(b: Bencher) {
    let m = hand();
    b.bench_local(|| black_box(encode(black_box(&m)).unwrap()));
}

#[divan::bench]
fn decode_hand(b: Bencher) {
    let bytes = encode(&hand()).unwrap();
    b.bench_local(|| black_box(decode::<HandSample>(black_box(&bytes)).unwrap()));
}

#[divan::bench(args = [4, 64])]
fn encode_belief(b: Bencher, goals: usize) {
    let m = belief(goals);
    b.bench_local(|| black_box(encode(black_box(&m)).unwrap()));
}

#[divan::bench(args = [4, 64])]
fn decode_belief(b: Bencher, goals: usize) {
    let bytes = encode(&belief(goals)).unwrap();
    b.bench_local(|| black_box(decode::<BeliefMsg>(black_box(&bytes)).unwrap()));
}

#[divan::bench]
fn encode_command(b: Bencher) {
    let m = cmd();
    b.bench_local(|| black_box(encode(black_box(&m)).unwrap()));
}

#[divan::bench]
fn decode_command(b: Bencher) {
    let bytes = encode(&cmd()).unwrap();
    b.bench_local(|| black_box(decode::<ArmCommand>(black_box(&bytes)).unwrap()));
}

#[divan::bench]
fn encode_robot_state(b: Bencher) {
    let m = state();
    b.bench_local(|| black_box(encode(black_box(&m)).unwrap()));
}

#[divan::bench]
fn decode_robot_state(b: Bencher) {
    let bytes = encode(&state()).unwrap();
    b.bench_local(|| black_box(decode::<RobotState>(black_box(&bytes)).unwrap()));
}

/// Baseline: allocating and copying as many bytes as an encoded robot state (the largest above).
#[divan::bench]
fn baseline_copy_robot_state_bytes(b: Bencher) {
    let bytes = encode(&state()).unwrap();
    b.bench_local(|| black_box(black_box(&bytes).to_vec()));
}
