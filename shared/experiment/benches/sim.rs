//! The simulated cell: one step of the people, and whole trials (whose simulated length over their
//! wall time is the study's speed). The arm's own benches are `hrc-arm`'s.
//!
//! `cargo bench -p hrc-experiment`

use divan::{Bencher, black_box};
use hrc_core::Vec3;
use hrc_core::policy::PolicyKind;
use hrc_experiment::trial::run_trial;
use hrc_scene::Scene;
use hrc_world::cast::TrialSetup;
use hrc_world::cast::participant;
use hrc_world::people::{ArmSeen, Output, People};

fn main() {
    divan::main();
}

/// One 10 ms step of the cell loop: the person moves, the metrics tick, the tracker samples.
#[divan::bench]
fn people_step(bencher: Bencher) {
    let scene = Scene::default();
    let mut people = People::new(&scene, &participant(&scene, 1, 0), 0, 1);
    let mut out = Output::default();
    let (tool, mut k) = (Vec3::new(0.3, 0.0, 0.05), 0u32);
    bencher.bench_local(|| {
        k += 1;
        people.step(f64::from(k) * 0.01, ArmSeen::parked(tool), &mut out);
        black_box(out.samples.len())
    });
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
