//! Control of a WAM, whatever the backend: a Cartesian velocity command for the tool point goes
//! through damped least squares with a null-space pull toward a rest posture, then is scaled to the
//! joint velocity and acceleration limits and stopped at the joint position limits. Link geometry as
//! capsules gives the whole-arm distance to a hand.

use crate::wam::{DOF, Frames, JOINT_LIMITS, Joints, VELOCITY_LIMITS, Wam};
use hrc_core::Vec3;
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// Marker tip beyond the tool plate, m.
    pub tool_length: f64,
    /// Damping of the least-squares inverse, m.
    pub damping: f64,
    /// Gain of the null-space pull toward the rest posture, 1/s.
    pub posture_gain: f64,
    /// Joint acceleration limit, rad/s².
    pub max_joint_accel: f64,
    /// Capsule radii: upper arm, elbow, forearm, wrist and hand, m.
    pub link_radii: [f64; 4],
}

impl Default for ArmConfig {
    fn default() -> Self {
        Self {
            tool_length: 0.12,
            damping: 0.02,
            posture_gain: 1.0,
            max_joint_accel: 6.0,
            link_radii: [0.06, 0.05, 0.045, 0.04],
        }
    }
}

/// A posture with the forearm reaching forward and down over the table.
const SEED_POSTURE: [f64; DOF] = [0.0, 0.5, 0.0, 2.2, 0.0, 1.0, 0.0];

/// The rest posture of an arm whose tool is at `home`: solved by damped least squares from a forward
/// posture, within the joint limits.
pub fn rest_posture(config: &ArmConfig, home: Vec3) -> Result<Joints, ArmError> {
    let wam = Wam::new(config.tool_length);
    let controller = CartesianController {
        wam: &wam,
        damping: config.damping,
        posture_gain: 0.0,
        rest: Joints::from(SEED_POSTURE),
    };
    let mut q = Joints::from(SEED_POSTURE);
    let mut frames = wam.frames(&q);
    for _ in 0..2000 {
        let err = home - frames.tool;
        if err.norm() < 1e-6 {
            break;
        }
        let dq = controller.dls(&frames, &(err * 0.5), &Joints::zeros());
        q = clamp_to_limits(q + dq);
        frames = wam.frames(&q);
    }
    let error = (home - frames.tool).norm();
    if error > 1e-4 {
        return Err(ArmError::Unreachable { home, error });
    }
    Ok(q)
}

/// Tool velocity to joint velocity for a WAM: damped least squares with a null-space pull toward a
/// rest posture. The driver's, whatever the backend.
#[derive(Clone, Copy, Debug)]
pub struct CartesianController<'a> {
    pub wam: &'a Wam,
    pub damping: f64,
    pub posture_gain: f64,
    pub rest: Joints,
}

impl CartesianController<'_> {
    /// The joint velocity that tracks tool velocity `v` from configuration `q` (with its `frames`).
    pub fn joint_velocity(&self, frames: &Frames, q: &Joints, v: &Vec3) -> Joints {
        let posture = (self.rest - q) * self.posture_gain;
        self.dls(frames, v, &posture)
    }

    /// Damped least squares, `J⁺v` with `J⁺ = Jᵀ(JJᵀ + μ²I)⁻¹`, plus the joint motion `posture`
    /// projected into the (approximate) null space, `(I − J⁺J)·posture`, so it does not disturb the tool.
    pub fn dls(&self, frames: &Frames, v: &Vec3, posture: &Joints) -> Joints {
        let j = self.wam.position_jacobian(frames);
        let mu2 = self.damping * self.damping;
        let m = j * j.transpose() + Matrix3::identity() * mu2;
        // JJᵀ + μ²I is symmetric positive definite for μ > 0; the zero fallback (hold) is for μ = 0 at a singularity.
        let m_inv = m.try_inverse().unwrap_or_else(Matrix3::zeros);
        let pinv = j.transpose() * m_inv;
        pinv * (v - j * posture) + posture
    }
}

/// The WAM's joint limits, applied to every joint velocity command whatever produced it.
#[derive(Clone, Copy, Debug)]
pub struct JointLimiter {
    /// rad/s².
    pub max_accel: f64,
}

impl JointLimiter {
    /// From configuration `q`, moving at `prev`, asked for `qd` for `dt` seconds: the velocity is
    /// scaled into the velocity limits (keeping its direction), then its change into the acceleration
    /// limit, and a joint that reaches a position limit stops there. Returns the next configuration and
    /// the velocity applied.
    pub fn apply(&self, q: &Joints, prev: &Joints, mut qd: Joints, dt: f64) -> (Joints, Joints) {
        if !qd.iter().all(|x| x.is_finite()) {
            qd = Joints::zeros();
        }
        let over = (0..DOF)
            .map(|i| qd[i].abs() / VELOCITY_LIMITS[i])
            .fold(1.0, f64::max);
        qd /= over;
        let dqd = qd - prev;
        let max_step = self.max_accel * dt;
        let over = dqd.amax() / max_step;
        if over > 1.0 {
            qd = prev + dqd / over;
        }
        let mut next = q + qd * dt;
        for i in 0..DOF {
            let (lo, hi) = JOINT_LIMITS[i];
            if next[i] <= lo || next[i] >= hi {
                next[i] = next[i].clamp(lo, hi);
                qd[i] = 0.0;
            }
        }
        (next, qd)
    }
}

/// The arm's links as capsules (from, to, radius): upper arm (shoulder to elbow), elbow, forearm,
/// wrist and tool; what the separation is measured to, and what a view draws.
pub fn link_capsules(frames: &Frames, radii: [f64; 4]) -> [(Vec3, Vec3, f64); 4] {
    let o = &frames.origins;
    [
        (o[0], o[3], radii[0]),
        (o[3], o[4], radii[1]),
        (o[4], o[5], radii[2]),
        (o[5], frames.tool, radii[3]),
    ]
}

/// Signed distance from `point` to the surface of an arm in the pose `frames`, its links capsules
/// of `radii` (upper arm, elbow, forearm, wrist and tool): negative inside a link, by how deep.
pub fn signed_distance_to_arm(frames: &Frames, radii: [f64; 4], point: &Vec3) -> f64 {
    link_capsules(frames, radii)
        .iter()
        .map(|&(a, b, radius)| segment_distance(&a, &b, point) - radius)
        .fold(f64::INFINITY, f64::min)
}

/// Distance from `point` to the surface of an arm in the pose `frames` (0 inside a link).
pub fn distance_to_arm(frames: &Frames, radii: [f64; 4], point: &Vec3) -> f64 {
    signed_distance_to_arm(frames, radii, point).max(0.0)
}

/// Distance from `p` to the segment from `a` to `b`.
fn segment_distance(a: &Vec3, b: &Vec3, p: &Vec3) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

fn clamp_to_limits(mut q: Joints) -> Joints {
    for i in 0..DOF {
        q[i] = q[i].clamp(JOINT_LIMITS[i].0, JOINT_LIMITS[i].1);
    }
    q
}

#[derive(Debug, thiserror::Error)]
pub enum ArmError {
    #[error("the arm cannot put its tool at home {home:?}: closest is {error:.3} m away")]
    Unreachable { home: Vec3, error: f64 },
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The controller and the limiter, integrated at 100 Hz: what a backend that goes where it is
    /// told does.
    struct Plain {
        wam: Wam,
        config: ArmConfig,
        rest: Joints,
        q: Joints,
        qd: Joints,
    }

    impl Plain {
        fn at(config: ArmConfig, home: Vec3) -> Self {
            let q = rest_posture(&config, home).unwrap();
            Self {
                wam: Wam::new(config.tool_length),
                config,
                rest: q,
                q,
                qd: Joints::zeros(),
            }
        }
        fn tool(&self) -> Vec3 {
            self.wam.tool(&self.q)
        }
        fn step(&mut self, v: Vec3, dt: f64) {
            let frames = self.wam.frames(&self.q);
            let qd = CartesianController {
                wam: &self.wam,
                damping: self.config.damping,
                posture_gain: self.config.posture_gain,
                rest: self.rest,
            }
            .joint_velocity(&frames, &self.q, &v);
            let limiter = JointLimiter {
                max_accel: self.config.max_joint_accel,
            };
            (self.q, self.qd) = limiter.apply(&self.q, &self.qd, qd, dt);
        }
    }

    #[test]
    fn tracks_a_cartesian_velocity_within_limits() {
        let home = Vec3::new(0.3, 0.0, 0.05);
        let mut arm = Plain::at(ArmConfig::default(), home);
        assert!((arm.tool() - home).norm() < 1e-4);
        let goal = Vec3::new(0.6, 0.3, -0.3);
        let mut max_qd: f64 = 0.0;
        for _ in 0..1000 {
            let err = goal - arm.tool();
            let v = if err.norm() > 0.12 * 0.01 {
                err.normalize() * 0.12
            } else {
                err / 0.01
            };
            arm.step(v, 0.01);
            for i in 0..DOF {
                max_qd = max_qd.max(arm.qd[i].abs() / VELOCITY_LIMITS[i]);
                assert!(arm.q[i] >= JOINT_LIMITS[i].0 && arm.q[i] <= JOINT_LIMITS[i].1);
            }
        }
        assert!(
            (arm.tool() - goal).norm() < 2e-3,
            "ended at {:?}",
            arm.tool()
        );
        assert!(max_qd <= 1.0 + 1e-12);
    }

    #[test]
    fn joint_velocity_limits_scale_a_too_fast_command() {
        let config = ArmConfig {
            max_joint_accel: 1e6,
            ..Default::default()
        };
        let mut arm = Plain::at(config, Vec3::new(0.3, 0.0, 0.05));
        arm.step(Vec3::new(0.0, 5.0, 0.0), 0.01);
        let worst = (0..DOF)
            .map(|i| arm.qd[i].abs() / VELOCITY_LIMITS[i])
            .fold(0.0, f64::max);
        assert!((worst - 1.0).abs() < 1e-9, "{worst}");
    }

    #[test]
    fn whole_arm_distance_sees_the_links_not_just_the_tool() {
        let config = ArmConfig::default();
        let wam = Wam::new(config.tool_length);
        let frames = wam.frames(&rest_posture(&config, Vec3::new(0.3, 0.0, 0.05)).unwrap());
        let elbow = frames.origins[3];
        // A point 10 cm from the elbow's axis is within 10 cm minus the radius of the arm.
        let p = elbow + Vec3::new(0.0, 0.10, 0.0);
        let d = distance_to_arm(&frames, config.link_radii, &p);
        assert!(d <= 0.10 - 0.045 + 1e-9, "{d}");
        assert!(d < (p - frames.tool).norm());
        // Inside a link the signed distance says how deep; the distance is 0.
        let inside = frames.tool;
        let depth = signed_distance_to_arm(&frames, config.link_radii, &inside);
        assert!((depth + config.link_radii[3]).abs() < 1e-9, "{depth}");
        assert_eq!(distance_to_arm(&frames, config.link_radii, &inside), 0.0);
    }

    #[test]
    fn an_unreachable_home_is_an_error() {
        let err = rest_posture(&ArmConfig::default(), Vec3::new(3.0, 0.0, 0.0)).unwrap_err();
        assert!(err.to_string().contains("cannot put its tool"), "{err}");
    }
}
