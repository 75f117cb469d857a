//! The per-goal cost-to-go of the robot, after Javdani et al. (RSS 2015): a Huber-like function of
//! the distance to the goal, quadratic within `delta` of it and linear beyond. Constants are those of
//! the public `ada_assistance_policy` (translation part), see `notes/hop-peers.md` §1.1.

use crate::Vec3;
use serde::{Deserialize, Serialize};

/// `V(d) = c·d + (m/2δ)·d²` for `d ≤ δ`, `(m + c)·d − m·δ/2` beyond: C¹ at `δ`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Huber {
    /// Slope of the linear part, less `constant` (ADA: 2.25).
    pub linear: f64,
    /// Where the quadratic part meets the linear one, metres (ADA: 0.07).
    pub delta: f64,
    /// A linear term everywhere, so the gradient does not vanish at the goal (ADA: 0.2).
    pub constant: f64,
}

impl Default for Huber {
    fn default() -> Self {
        Self {
            linear: 2.25,
            delta: 0.07,
            constant: 0.2,
        }
    }
}

impl Huber {
    /// The cost-to-go at distance `d` from the goal.
    pub fn value(&self, d: f64) -> f64 {
        if d <= self.delta {
            self.constant * d + 0.5 * self.linear / self.delta * d * d
        } else {
            (self.linear + self.constant) * d - 0.5 * self.linear * self.delta
        }
    }

    /// `dV/dd`: the far-field slope `linear + constant` beyond `delta`, shrinking to `constant` at the goal.
    pub fn slope(&self, d: f64) -> f64 {
        if d <= self.delta {
            self.constant + self.linear / self.delta * d
        } else {
            self.linear + self.constant
        }
    }

    /// The far-field slope, the largest the gradient gets.
    pub fn max_slope(&self) -> f64 {
        self.linear + self.constant
    }

    /// `∇ₓ V(|x − g|)`; zero at the goal.
    pub fn gradient(&self, x: &Vec3, goal: &Vec3) -> Vec3 {
        let diff = x - goal;
        let d = diff.norm();
        if d <= f64::EPSILON {
            return Vec3::zeros();
        }
        diff * (self.slope(d) / d)
    }
}

/// The first-order action toward one goal: `a = −∇V / λ`, where `λ` is the weight of the quadratic
/// action cost `(λ/2)·|a|²`. The caller clamps the result to the arm's limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attractor {
    pub huber: Huber,
    /// Inverse of the action-cost weight, in (m/s) per unit of gradient.
    pub inv_lambda: f64,
    /// Below this distance the action shrinks linearly to zero, so the arm settles without chatter
    /// (ADA uses 0.02 m).
    pub settle_radius: f64,
}

impl Attractor {
    /// An attractor whose far-field action is `far_speed` (m/s); with `far_speed` above the arm's
    /// speed limit the arm moves at its limit until it nears the goal.
    pub fn with_far_speed(huber: Huber, far_speed: f64) -> Self {
        Self {
            huber,
            inv_lambda: far_speed / huber.max_slope(),
            settle_radius: 0.02,
        }
    }

    /// `−∇V_g(x)/λ`, tapered inside the settle radius.
    pub fn action(&self, x: &Vec3, goal: &Vec3) -> Vec3 {
        let grad = self.huber.gradient(x, goal);
        let d = (x - goal).norm();
        let taper = if d < self.settle_radius {
            d / self.settle_radius
        } else {
            1.0
        };
        grad * (-self.inv_lambda * taper)
    }
}

/// Clamp a velocity to a speed, keeping its direction.
pub fn clamp_speed(v: Vec3, max_speed: f64) -> Vec3 {
    let s = v.norm();
    if s > max_speed && s > 0.0 {
        v * (max_speed / s)
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huber_is_c1_at_delta_and_matches_ada_constants() {
        let h = Huber::default();
        let eps = 1e-9;
        assert!((h.value(h.delta - eps) - h.value(h.delta + eps)).abs() < 1e-8);
        assert!((h.slope(h.delta - eps) - h.slope(h.delta + eps)).abs() < 1e-6);
        // ADA: both sides equal 0.09275 at 0.07 m with slope 2.45.
        assert!((h.value(0.07) - 0.09275).abs() < 1e-12);
        assert!((h.max_slope() - 2.45).abs() < 1e-12);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let h = Huber::default();
        let g = Vec3::new(0.6, 0.1, -0.3);
        for x in [Vec3::new(0.3, 0.0, 0.05), Vec3::new(0.62, 0.11, -0.29)] {
            let grad = h.gradient(&x, &g);
            for i in 0..3 {
                let mut dx = Vec3::zeros();
                dx[i] = 1e-7;
                let fd = (h.value((x + dx - g).norm()) - h.value((x - dx - g).norm())) / 2e-7;
                assert!((fd - grad[i]).abs() < 1e-6, "axis {i}: {fd} vs {}", grad[i]);
            }
        }
    }

    #[test]
    fn attractor_points_at_goal_and_settles() {
        let a = Attractor::with_far_speed(Huber::default(), 0.3);
        let g = Vec3::new(0.5, 0.0, 0.0);
        let v = a.action(&Vec3::zeros(), &g);
        assert!((v.normalize() - Vec3::x()).norm() < 1e-12);
        assert!((v.norm() - 0.3).abs() < 1e-12);
        assert_eq!(a.action(&g, &g), Vec3::zeros());
        assert!(a.action(&Vec3::new(0.499, 0.0, 0.0), &g).norm() < 0.01);
    }
}
