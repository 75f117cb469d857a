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
use hrc_msgs::msg::{ArmAction, ArmCommand};

fn main() {
    divan::main();
}

const HOME: Vec3 = Vec3::new(0.3, 0.0, 0.05);

#[divan::bench]
fn wam_forward_kinematics(bencher: Bencher) {
    let wam = Wam::new(0.12);
    let q = Joints::from([0.1, 0.6, -0.2, 1.9, 0.3, 0.4, -0.1]);
    bencher.bench_local(|| black_box(wam.frames(black_box(&q)).tool));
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

/// One 2 ms driver tick with a fresh command and one hand: the monitor, the ramp, the Jacobian,
/// damped least squares, the limits.
#[divan::bench(args = [true, false])]
fn driver_tick(bencher: Bencher, ssm: bool) {
    let arm = ArmConfig::default();
    let mut config = DriverConfig::default();
    config.ssm.enabled = ssm;
    let mut driver = Driver::new(SimWam::at_home(&arm, HOME).unwrap(), arm, config);
    let h1 = "h1".parse().unwrap();
    let (mut t, mut seq) = (0.0, 0u64);
    bencher.bench_local(|| {
        seq += 1;
        t += 0.002;
        let v = [0.1 * ((seq / 200) % 2) as f64 - 0.05, 0.02, -0.03];
        driver
            .hand(&h1, Vec3::new(0.62, 0.1, -0.3), 1.0, t, t)
            .expect("a finite sample stamped now");
        let command = Envelope {
            seq,
            stamp: t,
            body: ArmCommand {
                action: ArmAction::Velocity(v),
                expires: t + 0.1,
                hand_seq: None,
                belief_age: None,
                coalesced: 0,
                epoch: 0,
            },
        };
        let _ = driver.command(t, command);
        driver.tick(t, 0.002);
        black_box(driver.tool())
    });
}
