//! Barrett WAM 7-DOF kinematics: standard (Spong) DH forward kinematics, the geometric position
//! Jacobian, and the joint limits, from the WAM user's manual (D1001, tables 5 and 6) and HERB's
//! OWD velocity limits (`notes/docker-wam-safety.md` §3). Frame 0 is the shoulder (J1/J2 intersection).

use hrc_core::Vec3;
use nalgebra::{Matrix3x4, SMatrix, SVector};
use std::cell::Cell;

pub const DOF: usize = 7;
pub type Joints = SVector<f64, DOF>;
pub type PositionJacobian = SMatrix<f64, 3, DOF>;

/// One row of the DH table: `T = Rz(θ)·Tz(d)·Tx(a)·Rx(α)`.
#[derive(Clone, Copy, Debug)]
pub struct Dh {
    pub a: f64,
    pub alpha: f64,
    pub d: f64,
}

use std::f64::consts::FRAC_PI_2;

/// D1001 table 5, "7-DOF WAM frame parameters".
pub const WAM_DH: [Dh; DOF] = [
    Dh {
        a: 0.0,
        alpha: -FRAC_PI_2,
        d: 0.0,
    },
    Dh {
        a: 0.0,
        alpha: FRAC_PI_2,
        d: 0.0,
    },
    Dh {
        a: 0.045,
        alpha: -FRAC_PI_2,
        d: 0.55,
    },
    Dh {
        a: -0.045,
        alpha: FRAC_PI_2,
        d: 0.0,
    },
    Dh {
        a: 0.0,
        alpha: -FRAC_PI_2,
        d: 0.30,
    },
    Dh {
        a: 0.0,
        alpha: FRAC_PI_2,
        d: 0.0,
    },
    Dh {
        a: 0.0,
        alpha: 0.0,
        d: 0.06,
    },
];

/// Mechanical-stop joint limits, radians (D1001 table 6): (min, max).
pub const JOINT_LIMITS: [(f64, f64); DOF] = [
    (-2.6, 2.6),
    (-2.0, 2.0),
    (-2.8, 2.8),
    (-0.9, 3.1),
    (-4.76, 1.24),
    (-1.6, 1.6),
    (-3.0, 3.0),
];

/// Joint velocity limits, rad/s (HERB `wam_params.urdf.xacro`, OWD defaults).
pub const VELOCITY_LIMITS: [f64; DOF] = [0.75, 0.75, 2.0, 2.0, 2.5, 2.5, 2.5];

/// Frame origins 0..=7 and z axes 0..=7, plus the tool point, for one joint configuration.
#[derive(Clone, Copy, Debug)]
pub struct Frames {
    pub origins: [Vec3; DOF + 1],
    pub z_axes: [Vec3; DOF + 1],
    /// The tool point: frame 7's origin moved `tool_length` along its z axis.
    pub tool: Vec3,
}

/// The arm's kinematic model: the DH chain and a tool offset.
///
/// It remembers the last pose it was asked for: the driver asks for the same joints several
/// times a period (its tick, its state, its tool, the next tick's start), and the seven
/// `sin_cos` are most of what a pose costs. Joints are compared bit for bit, so a remembered
/// pose is exactly the one [`Wam::frames`] would compute.
#[derive(Clone, Debug)]
pub struct Wam {
    dh: [Dh; DOF],
    /// Precomputed (sin α, cos α) per joint.
    sincos_alpha: [(f64, f64); DOF],
    /// Distance from the tool plate (frame 7) to the marker tip along z7, metres.
    tool_length: f64,
    /// Per joint, the farthest the tool can be from its axis (the chain's link lengths beyond it,
    /// and the tool's): no point of the arm moves faster than `Σ |q̇ᵢ| · reachᵢ`.
    reach: [f64; DOF],
    /// The last pose asked for: its joints' bits and its frames.
    last_joints: Cell<[u64; DOF]>,
    last: Cell<Frames>,
}

impl Wam {
    pub fn new(tool_length: f64) -> Self {
        let sincos_alpha = WAM_DH.map(|row| {
            // Exact zeros for ±π/2 keep the kinematics free of 6e-17 noise.
            let (s, c) = row.alpha.sin_cos();
            (s.round_if_close(), c.round_if_close())
        });
        let (mut reach, mut beyond) = ([0.0; DOF], tool_length.abs());
        for i in (0..DOF).rev() {
            beyond += WAM_DH[i].a.hypot(WAM_DH[i].d);
            reach[i] = beyond;
        }
        let unset = Joints::repeat(f64::NAN);
        let wam = Self {
            dh: WAM_DH,
            sincos_alpha,
            tool_length,
            reach,
            last_joints: Cell::new(unset.data.0[0].map(f64::to_bits)),
            last: Cell::new(Frames {
                origins: [Vec3::zeros(); DOF + 1],
                z_axes: [Vec3::z(); DOF + 1],
                tool: Vec3::zeros(),
            }),
        };
        // Remembered from the start as what it is, so even those joints give their own frames.
        wam.last.set(wam.chain(&unset));
        wam
    }

    /// An upper bound on the speed of any point of the arm (the tool included) at joint
    /// velocity `qd`, whatever the pose, m/s.
    pub fn speed_bound(&self, qd: &Joints) -> f64 {
        qd.iter().zip(self.reach).map(|(w, r)| w.abs() * r).sum()
    }

    /// Forward kinematics: every frame origin and z axis.
    pub fn frames(&self, q: &Joints) -> Frames {
        let key = q.data.0[0].map(f64::to_bits);
        let last = self.last_joints.get();
        if key.iter().zip(&last).all(|(a, b)| a == b) {
            return self.last.get();
        }
        let frames = self.chain(q);
        self.last_joints.set(key);
        self.last.set(frames);
        frames
    }

    /// The DH chain: `[R | p]` times each joint's `A_i` in turn.
    fn chain(&self, q: &Joints) -> Frames {
        // Rotation + translation kept as a 3×4 matrix: [R | p].
        let mut t = Matrix3x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let mut origins = [Vec3::zeros(); DOF + 1];
        let mut z_axes = [Vec3::z(); DOF + 1];
        for i in 0..DOF {
            let (st, ct) = q[i].sin_cos();
            let (sa, ca) = self.sincos_alpha[i];
            let Dh { a, d, .. } = self.dh[i];
            // A_i = [[ct, -st·ca, st·sa, a·ct], [st, ct·ca, -ct·sa, a·st], [0, sa, ca, d]]
            let a_i = Matrix3x4::new(
                ct,
                -st * ca,
                st * sa,
                a * ct,
                st,
                ct * ca,
                -ct * sa,
                a * st,
                0.0,
                sa,
                ca,
                d,
            );
            let r = t.fixed_view::<3, 3>(0, 0).into_owned();
            let p = t.column(3).into_owned();
            let r_new = r * a_i.fixed_view::<3, 3>(0, 0);
            let p_new = r * a_i.column(3) + p;
            t.fixed_view_mut::<3, 3>(0, 0).copy_from(&r_new);
            t.set_column(3, &p_new);
            origins[i + 1] = p_new;
            z_axes[i + 1] = r_new.column(2).into_owned();
        }
        let tool = origins[DOF] + z_axes[DOF] * self.tool_length;
        Frames {
            origins,
            z_axes,
            tool,
        }
    }

    /// The tool point.
    pub fn tool(&self, q: &Joints) -> Vec3 {
        self.frames(q).tool
    }

    /// The geometric position Jacobian of the tool point: column i is `z_i × (p_tool − p_i)`.
    pub fn position_jacobian(&self, frames: &Frames) -> PositionJacobian {
        let mut j = PositionJacobian::zeros();
        for i in 0..DOF {
            j.set_column(
                i,
                &frames.z_axes[i].cross(&(frames.tool - frames.origins[i])),
            );
        }
        j
    }
}

trait RoundIfClose {
    fn round_if_close(self) -> Self;
}
impl RoundIfClose for f64 {
    fn round_if_close(self) -> Self {
        let r = self.round();
        if (self - r).abs() < 1e-12 { r } else { self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(v: [f64; 7]) -> Joints {
        Joints::from(v)
    }

    #[test]
    #[expect(
        clippy::approx_constant,
        reason = "libbarrett's home is the literal 3.14, and the reference vector was computed with it"
    )]
    fn forward_kinematics_matches_the_reference_vectors() {
        let wam = Wam::new(0.0);
        let cases = [
            ([0.0; 7], Vec3::new(0.0, 0.0, 0.910)),
            (
                [0.0, 0.0, 0.0, FRAC_PI_2, 0.0, 0.0, 0.0],
                Vec3::new(0.405, 0.0, 0.595),
            ),
            (
                [0.0, -1.9, 0.0, 3.14, 0.0, 0.0, 0.0],
                Vec3::new(-0.209, 0.0, 0.024),
            ),
        ];
        for (joints, want) in cases {
            let got = wam.tool(&q(joints));
            assert!(
                (got - want).norm() < 1.5e-3,
                "{joints:?}: {got:?} vs {want:?}"
            );
        }
        let f = wam.frames(&q([0.0; 7]));
        assert!((f.origins[3] - Vec3::new(0.045, 0.0, 0.55)).norm() < 1e-12);
        assert!((f.origins[5] - Vec3::new(0.0, 0.0, 0.85)).norm() < 1e-12);
        assert!((f.origins[7] - Vec3::new(0.0, 0.0, 0.91)).norm() < 1e-12);
    }

    /// A remembered pose is the one computed, to the bit, whatever came before it (a zero of the
    /// other sign, NaN, the pose the cache starts with).
    #[test]
    fn a_remembered_pose_is_the_computed_one() {
        let bits = |f: &Frames| -> Vec<u64> {
            (f.origins.iter().chain(&f.z_axes).chain([&f.tool]))
                .flat_map(|x| x.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
                .collect()
        };
        let wam = Wam::new(0.12);
        let fresh = Wam::new(0.12);
        let poses = [
            [0.1, 0.6, -0.2, 1.9, 0.3, 0.4, -0.1],
            [0.0; 7],
            [-0.0; 7],
            [f64::NAN; 7],
            [0.1, 0.6, -0.2, 1.9, 0.3, 0.4, -0.1],
        ];
        for joints in poses {
            let want = bits(&fresh.chain(&q(joints)));
            assert_eq!(bits(&wam.frames(&q(joints))), want, "{joints:?}");
            assert_eq!(bits(&wam.frames(&q(joints))), want, "{joints:?} again");
        }
    }

    /// The speed bound is above every point's speed, and not far above the fastest's in a
    /// stretched pose (else it would spare no work).
    #[test]
    fn no_point_of_the_arm_moves_faster_than_the_speed_bound() {
        let wam = Wam::new(0.12);
        let mut x = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let q0 = Joints::from_fn(|_, _| 3.0 * next());
            let qd = Joints::from_fn(|_, _| next());
            let (a, b) = (wam.frames(&q0), wam.frames(&(q0 + qd * 1e-6)));
            let fastest = a
                .origins
                .iter()
                .zip(&b.origins)
                .map(|(p, p2)| (p2 - p).norm())
                .chain([(b.tool - a.tool).norm()])
                .fold(0.0, f64::max)
                / 1e-6;
            let bound = wam.speed_bound(&qd);
            assert!(fastest <= bound, "{fastest} > {bound} at {q0:?}, {qd:?}");
        }
        let mut one = Joints::zeros();
        one[0] = 1.0;
        let stretched = q([0.0, FRAC_PI_2, 0.0, -0.9, 0.0, 0.0, 0.0]);
        let (a, b) = (
            wam.frames(&stretched),
            wam.frames(&(stretched + one * 1e-6)),
        );
        let tool = (b.tool - a.tool).norm() / 1e-6;
        assert!(
            wam.speed_bound(&one) < 1.4 * tool,
            "{} vs {tool}",
            wam.speed_bound(&one)
        );
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let wam = Wam::new(0.12);
        for joints in [
            [0.1, 0.6, -0.2, 1.9, 0.3, 0.4, -0.1],
            [0.0; 7],
            [-0.5, 1.0, 0.5, 0.5, -1.0, -0.8, 1.0],
        ] {
            let q0 = q(joints);
            let j = wam.position_jacobian(&wam.frames(&q0));
            for i in 0..DOF {
                let mut dq = Joints::zeros();
                dq[i] = 1e-6;
                let fd = (wam.tool(&(q0 + dq)) - wam.tool(&(q0 - dq))) / 2e-6;
                assert!(
                    (fd - j.column(i)).norm() < 1e-7,
                    "joint {i}: {fd:?} vs {:?}",
                    j.column(i)
                );
            }
        }
    }
}
