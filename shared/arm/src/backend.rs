//! The arm behind a trait. The driver computes joint velocities (through the Cartesian controller and
//! the joint limiter, the same for every backend); a backend only applies them.

use crate::control::{ArmConfig, ArmError, rest_posture};
use crate::wam::Joints;
use hrc_core::Vec3;

pub trait ArmBackend: Send {
    /// Measured joint positions and velocities.
    fn joints(&self) -> (Joints, Joints);
    /// Apply joint velocity `qd` (already within every limit) for `dt` seconds, which should take the
    /// arm to `q_next`.
    fn apply(&mut self, qd: &Joints, q_next: &Joints, dt: f64);
    /// A short name for logs.
    fn name(&self) -> &'static str;
    /// Why the arm cannot be commanded now (its measurements stale, its link down), if it cannot:
    /// the driver then applies nothing and reports the fault until this clears.
    fn fault(&self) -> Option<String> {
        None
    }
}

/// A simulated WAM: it goes exactly where it is told.
#[derive(Clone, Debug)]
pub struct SimWam {
    q: Joints,
    qd: Joints,
}

impl SimWam {
    pub fn at(q: Joints) -> Self {
        Self {
            q,
            qd: Joints::zeros(),
        }
    }

    /// At rest with its tool at `home`.
    pub fn at_home(config: &ArmConfig, home: Vec3) -> Result<Self, ArmError> {
        rest_posture(config, home).map(Self::at)
    }
}

impl ArmBackend for SimWam {
    fn joints(&self) -> (Joints, Joints) {
        (self.q, self.qd)
    }
    fn apply(&mut self, qd: &Joints, q_next: &Joints, _dt: f64) {
        self.q = *q_next;
        self.qd = *qd;
    }
    fn name(&self) -> &'static str {
        "simulated WAM"
    }
}
