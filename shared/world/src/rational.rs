//! Reaches of a noisy-rational person with a known β, for checking that `hrc calibrate` recovers it.
//!
//! The MaxEnt model behind the predictor says a person reaching for `g` takes a path ξ with
//! probability ∝ exp(−β·C(ξ)). This walker takes steps of length δ, each in a direction drawn from
//! the von Mises–Fisher distribution about the direction to its goal with concentration κ = βδ.
//! Given `g`, a path's probability is ∏ₖ exp(βδ·cos θₖ) / Z(βδ), and `δ·cos θₖ` is the step's
//! progress toward `g` to first order in δ / |p − g|: the path's log-probability is β times its
//! progress toward `g`, up to a constant that does not depend on `g`, which is exactly the
//! predictor's posterior. A track of these reaches is labelled data with a known β.
//!
//! After each reach the hand rests at where it arrived (the predictor's next segment starts when it
//! leaves), then reaches for another goal, drawn uniformly.

use hrc_core::Vec3;
use hrc_core::rng::Rng;

/// How the walker moves.
#[derive(Clone, Debug, PartialEq)]
pub struct Walker {
    /// Rationality, 1/m.
    pub beta: f64,
    /// Step length δ, m. The model holds to first order in δ / |p − g|: small steps keep it exact.
    pub step: f64,
    /// Steps between samples.
    pub steps_per_sample: usize,
    /// Samples per second (the tracker's rate).
    pub rate: f64,
    /// The reach ends this close to its goal, m.
    pub arrive: f64,
    /// The hand rests this long after each reach, s.
    pub rest: f64,
    /// A reach that has not arrived after this many steps ends where it is.
    pub max_steps: usize,
}

impl Walker {
    pub fn with_beta(beta: f64) -> Self {
        Self {
            beta,
            step: 0.005,
            steps_per_sample: 4,
            rate: 30.0,
            arrive: 0.07,
            rest: 0.6,
            max_steps: 100_000,
        }
    }

    /// `reaches` reaches from `start` among `goals`: (time, hand, goal reached for) per sample.
    pub fn track(
        &self,
        goals: &[Vec3],
        start: Vec3,
        reaches: usize,
        rng: &mut Rng,
    ) -> Vec<(f64, Vec3, usize)> {
        let mut out = vec![];
        let mut p = start;
        let mut t = 0.0;
        let dt = 1.0 / self.rate;
        let mut last: Option<usize> = None;
        for _ in 0..reaches {
            if goals.is_empty() {
                break;
            }
            let goal = loop {
                let g = rng.below(goals.len());
                if goals.len() == 1 || Some(g) != last {
                    break g;
                }
            };
            // The reach starts from the last rest sample (the first reach from a sample of its own).
            if last.is_none() {
                out.push((t, p, goal));
            }
            last = Some(goal);
            for k in 1..=self.max_steps {
                let to = goals[goal] - p;
                if to.norm() <= self.arrive {
                    if k % self.steps_per_sample.max(1) != 1 {
                        t += dt;
                        out.push((t, p, goal));
                    }
                    break;
                }
                p += vmf(to.normalize(), self.beta * self.step, rng) * self.step;
                if k % self.steps_per_sample.max(1) == 0 {
                    t += dt;
                    out.push((t, p, goal));
                }
            }
            let rest_steps = (self.rest * self.rate).round() as usize;
            for _ in 0..rest_steps {
                t += dt;
                out.push((t, p, goal));
            }
        }
        out
    }
}

/// A unit vector from the von Mises–Fisher distribution on the sphere about `mean`, concentration
/// `kappa` (Wood's method for three dimensions: the cosine has a closed-form inverse CDF).
pub fn vmf(mean: Vec3, kappa: f64, rng: &mut Rng) -> Vec3 {
    let u = rng.uniform().max(f64::MIN_POSITIVE);
    let w = if kappa < 1e-9 {
        2.0 * u - 1.0
    } else {
        (1.0 + (u + (1.0 - u) * (-2.0 * kappa).exp()).ln() / kappa).clamp(-1.0, 1.0)
    };
    let phi = rng.range(0.0, std::f64::consts::TAU);
    // Two unit vectors orthogonal to the mean.
    let helper = if mean.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let e1 = mean.cross(&helper).normalize();
    let e2 = mean.cross(&e1);
    mean * w + (e1 * phi.cos() + e2 * phi.sin()) * (1.0 - w * w).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_cosine_is_the_von_mises_fisher_one() {
        let mut rng = Rng::new(3);
        let mean = Vec3::new(0.0, 0.6, 0.8);
        for kappa in [0.0, 0.5, 2.0] {
            let n = 20_000;
            let c: f64 = (0..n)
                .map(|_| vmf(mean, kappa, &mut rng).dot(&mean))
                .sum::<f64>()
                / n as f64;
            // E[cos θ] = coth κ − 1/κ (0 for κ = 0).
            let want = if kappa == 0.0 {
                0.0
            } else {
                1.0 / kappa.tanh() - 1.0 / kappa
            };
            assert!((c - want).abs() < 0.02, "κ = {kappa}: {c} vs {want}");
        }
    }

    #[test]
    fn reaches_arrive_and_are_labelled() {
        let goals = [Vec3::new(0.6, -0.2, -0.3), Vec3::new(0.6, 0.2, -0.3)];
        let w = Walker::with_beta(40.0);
        let track = w.track(&goals, Vec3::new(1.0, 0.0, -0.25), 4, &mut Rng::new(1));
        let mut labels: Vec<usize> = track.iter().map(|s| s.2).collect();
        labels.dedup();
        assert_eq!(labels.len(), 4, "{labels:?}");
        for pair in track.windows(2) {
            assert!(pair[1].0 > pair[0].0);
            if pair[1].2 != pair[0].2 {
                // The previous reach arrived at its goal.
                assert!((pair[0].1 - goals[pair[0].2]).norm() <= w.arrive + 1e-9);
            }
        }
    }
}
