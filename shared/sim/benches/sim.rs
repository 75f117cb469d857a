//! The simulated cell: kinematics, one arm step, and whole trials (whose simulated length over
//! their wall time is the study's speed).
//!
//! `cargo bench -p hrc-sim`

use divan::{Bencher, black_box};
use hrc_core::Vec3;
use hrc_core::policy::PolicyKind;
use hrc_sim::arm::{ArmConfig, SimArm};
use hrc_sim::scene::Scene;
use hrc_sim::study::participant;
use hrc_sim::trial::{TrialSetup, run_trial};
use hrc_sim::wam::{Joints, Wam};

fn main() {
    divan::main();
}

#[divan::bench]
fn wam_forward_kinematics(bencher: Bencher) {
    let wam = Wam::new(0.12);
    let q = Joints::from([0.1, 0.6, -0.2, 1.9, 0.3, 0.4, -0.1]);
    bencher.bench_local(|| black_box(wam.frames(black_box(&q)).tool));
}

/// One control tick of the arm: Jacobian, damped least squares, limits, integration, kinematics.
#[divan::bench]
fn arm_step(bencher: Bencher) {
    let mut arm = SimArm::at(ArmConfig::default(), Vec3::new(0.3, 0.0, 0.05)).unwrap();
    let mut k = 0u32;
    bencher.bench_local(|| {
        k += 1;
        let v = Vec3::new(0.1 * f64::from(k % 200 / 100) - 0.05, 0.02, -0.03);
        black_box(arm.step(v, 0.01));
    });
}

#[divan::bench]
fn arm_whole_distance(bencher: Bencher) {
    let arm = SimArm::at(ArmConfig::default(), Vec3::new(0.3, 0.0, 0.05)).unwrap();
    let hand = Vec3::new(0.62, 0.1, -0.3);
    bencher.bench_local(|| black_box(arm.distance_to(black_box(&hand))));
}

/// A whole trial of about a minute of simulated time at 100 Hz (participant 1, seed 1).
#[divan::bench(args = ["hindsight", "predict_then_act", "control"], sample_count = 20)]
fn trial(bencher: Bencher, algorithm: &str) {
    let scene = Scene::default();
    let algorithm: PolicyKind = algorithm.parse().unwrap();
    let setup = TrialSetup {
        algorithm,
        participants: participant(&scene, 1, 0),
        trial_index: 0,
        seed: 1,
    };
    bencher.bench_local(|| black_box(run_trial(&scene, &setup).unwrap().sim_time));
}
