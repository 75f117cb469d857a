//! The arm: kinematics, the whole-arm distance, and one tick of the driver (what the study and the
//! service both run, 500 times a second).
//!
//! `cargo bench -p hrc-arm`

use divan::{Bencher, black_box};
use hrc_arm::backend::SimWam;
use hrc_arm::control::{ArmConfig, distance_to_arm, rest_posture};
use hrc_arm::wam::{Joints, Wam};
use hrc_arm::{Driver, DriverConfig};
use hrc_core::Vec3;
use hrc_msgs::Envelope;
use hrc_msgs::msg::{ArmAction, ArmCommand, ArmMode};

fn main() {
    divan::main();
}

const HOME: Vec3 = Vec3::new(0.3, 0.0, 0.05);

/// Forward kinematics of a pose not asked for just before (two poses in turn), and of the pose
/// just asked for (what the driver's tick, state and tool ask several times a period).
#[divan::bench(args = ["computed", "remembered"])]
fn wam_forward_kinematics(bencher: Bencher, pose: &str) {
    let wam = Wam::new(0.12);
    let q = Joints::from([0.1, 0.6, -0.2, 1.9, 0.3, 0.4, -0.1]);
    let poses = match pose {
        "computed" => [q, q.add_scalar(1e-3)],
        _ => [q, q],
    };
    let mut i = 0;
    bencher.bench_local(|| {
        i ^= 1;
        black_box(wam.frames(black_box(&poses[i])).tool)
    });
}

#[divan::bench]
fn arm_whole_distance(bencher: Bencher) {
    let config = ArmConfig::default();
    let frames = Wam::new(config.tool_length).frames(&rest_posture(&config, HOME).unwrap());
    let hand = Vec3::new(0.62, 0.1, -0.3);
    bencher.bench_local(|| {
        black_box(distance_to_arm(
            &frames,
            config.link_radii,
            black_box(&hand),
        ))
    });
}

/// One 2 ms driver tick in each of its regimes, each sample from a copy of a driver its own ticks
/// brought there, so every sample is the same tick. The copy remembers whatever pose its last tick
/// left, as in the study: tracking, unmonitored and stopped compute their start pose; idle (whose
/// arm does not move) and the release's first tick find it remembered.
/// - idle: no command and nobody near, holding;
/// - tracking: a fresh command and a fresh hand about 45 cm from the tool, moving under the monitor;
/// - unmonitored: the same with speed and separation monitoring off (what the monitor costs);
/// - stopped: a hand against the tool and commands pushing into it, in a protective stop with no
///   release (`release_after` never comes);
/// - releasing: the same stop at `release_after`, the release's first tick: it tries the way back
///   along the tool's path, straight home and 26 directions of a cube, each through the controller
///   and up to three new poses (later ticks try only the direction kept, while it backs away).
///
/// The period is 2 ms; the issue asks the worst case within a fifth of it.
#[divan::bench(args = ["idle", "tracking", "unmonitored", "stopped", "releasing"])]
fn driver_tick(bencher: Bencher, regime: &str) {
    let (driver, t) = brought_to(regime);
    bencher
        .with_inputs(|| driver.clone())
        .bench_local_refs(|d| d.tick(t + 0.002, 0.002));
}

/// A driver brought to `regime` by 2 ms ticks, and the time of its last tick.
fn brought_to(regime: &str) -> (Driver<SimWam>, f64) {
    let arm = ArmConfig::default();
    let mut config = DriverConfig::default();
    match regime {
        "stopped" => config.ssm.release_after = f64::INFINITY,
        "unmonitored" => config.ssm.enabled = false,
        _ => {}
    }
    let mut driver = Driver::new(SimWam::at_home(&arm, HOME).unwrap(), arm, config);
    let h1 = "h1".parse().unwrap();
    let against = driver.tool() + Vec3::new(0.0, 0.0, -0.03);
    let (hand, goal, want) = match regime {
        "idle" => (None, None, ArmMode::Holding),
        "tracking" | "unmonitored" => (
            Some(Vec3::new(0.62, 0.1, -0.3)),
            Some(Vec3::new(0.5, 0.2, 0.0)),
            ArmMode::Moving,
        ),
        "stopped" => (Some(against), Some(against), ArmMode::ProtectiveStop),
        "releasing" => (Some(against), Some(against), ArmMode::Releasing),
        other => panic!("no regime {other}"),
    };
    let mut t = 0.0;
    for seq in 1..=5000u64 {
        if let Some(hand) = hand
            && seq % 15 == 1
        {
            driver.hand(&h1, hand, 1.0, t, t).expect("a finite sample");
        }
        if let Some(goal) = goal {
            let v = (goal - driver.tool()).normalize() * driver.config().max_speed;
            let _ = driver.command(t, command(seq, t, v));
        }
        // The release's first tick is the one that searches every direction: the copy is the
        // driver just before it.
        let before = (regime == "releasing").then(|| (driver.clone(), t));
        t += 0.002;
        driver.tick(t, 0.002);
        if seq > 100 && driver.mode() == want {
            return before.unwrap_or((driver, t));
        }
    }
    panic!(
        "the driver never came to {want:?} ({regime}): {:?}",
        driver.mode()
    );
}

fn command(seq: u64, t: f64, v: Vec3) -> Envelope<ArmCommand> {
    Envelope {
        seq,
        stamp: t,
        body: ArmCommand {
            action: ArmAction::Velocity(v.into()),
            expires: t + 0.1,
            hand_seq: None,
            belief_age: None,
            coalesced: 0,
            epoch: 0,
        },
    }
}
