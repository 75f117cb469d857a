//! Hindsight optimisation / QMDP (paper §III-B, after Javdani et al.).
//!
//! The system state is `(x, g^h)` with the belief over `g^h`. For a known human goal the robot's cost
//! and value are the minimum over the robot goals that are still open and not restricted with `g^h`:
//! `V((x, g^h)) = min_{g^r allowed} V_{g^r}(x)`. QMDP picks `argmin_a Σ b(g^h)·Q((x, g^h), a)`; with the
//! quadratic action cost `(λ/2)|a|²` its first-order solution is the belief-weighted negative gradient
//!
//! `a* = −(1/λ) · Σ_{g^h} b(g^h) · ∇V_{g*(g^h)}(x)`,  `g*(g^h) = argmin_{g^r allowed} V_{g^r}(x)`.
//!
//! A hypothesis under which no robot goal is allowed (the human is using the last open box) has home
//! as its goal: the robot waits out of the way, not next to the box the person is about to use.
//!
//! A box with a tracked hand at it (within `occupied_radius`) is physically in use whatever the
//! belief says about goals, so it is neither pursued nor committed to: a person may rest their hands
//! at a box they have finished while the robot still has to stamp it.
//!
//! Beyond the paper, the per-goal value may prefer contended goals: `V_{g^r}` is lowered by
//! `contention_preference` (metres of path) while a person still has to achieve a goal restricted
//! with `g^r`. A goal the people are done with can be achieved at any time; leaving a contended one
//! for last is what makes a robot wait at the end of a trial. Zero gives the paper's policy. With several humans the hypotheses are the joint
//! goals, the humans independent; a robot goal is allowed only if no human's goal restricts it.
//! Joint hypotheses are enumerated exactly after dropping, per human, the goals that together hold
//! less than `prune_mass` of the belief, and at most `max_hypotheses` of them (the least likely goals
//! go first). For one human nothing is ever dropped below the cap.
//!
//! Cost: the open robot goals are sorted by value once per tick, so each hypothesis finds its
//! `g*` by scanning from the closest goal: O(G_r log G_r + hypotheses · humans · k), k usually 1 or 2.

use super::{Policy, PolicyInput, PolicyKind};
use crate::Vec3;
use crate::cost::Attractor;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HindsightConfig {
    /// On reaching a box, start stamping only if the probability that a human is using it (or a goal
    /// restricted with it) is below this.
    pub commit_threshold: f64,
    /// Upper bound on the joint hypotheses enumerated per tick.
    pub max_hypotheses: usize,
    /// Per human, goals whose combined probability is below this are dropped before enumeration.
    pub prune_mass: f64,
    /// How much nearer, in metres, a goal that people still contend for looks (0: the paper's policy).
    pub contention_preference: f64,
    /// A robot goal with a tracked hand within this distance is in use, m.
    pub occupied_radius: f64,
}

impl Default for HindsightConfig {
    fn default() -> Self {
        Self {
            commit_threshold: 0.5,
            max_hypotheses: 4096,
            prune_mass: 1e-9,
            contention_preference: 0.1,
            occupied_radius: 0.1,
        }
    }
}

/// Marks a human with no goal left: restricts nothing.
const NO_GOAL: usize = usize::MAX;

#[derive(Clone, Debug)]
pub struct Hindsight {
    config: HindsightConfig,
    attractor: Attractor,
    // Scratch, reused every tick so the control loop does not allocate.
    by_value: Vec<(f64, usize)>,
    hypotheses: Vec<Vec<(usize, f64)>>,
    odometer: Vec<usize>,
    weight: Vec<f64>,
    /// Weight of the hypotheses under which no robot goal is allowed.
    wait_weight: f64,
}

impl Hindsight {
    pub fn new(config: HindsightConfig, attractor: Attractor) -> Self {
        Self {
            config,
            attractor,
            by_value: Vec::new(),
            hypotheses: Vec::new(),
            odometer: Vec::new(),
            weight: Vec::new(),
            wait_weight: 0.0,
        }
    }

    pub fn attractor(&self) -> &Attractor {
        &self.attractor
    }

    /// The belief-weighted probability of each robot goal being the one pursued, `Σ b · [g* = r]`;
    /// the remainder (to 1) is [`Self::wait_weight`].
    pub fn goal_weights(&mut self, input: &PolicyInput) -> &[f64] {
        self.compute_weights(input);
        &self.weight
    }

    /// The weight of the hypotheses under which the robot must wait, from the last computation.
    pub fn wait_weight(&self) -> f64 {
        self.wait_weight
    }

    fn compute_weights(&mut self, input: &PolicyInput) {
        let n_r = input.targets.len();
        self.weight.clear();
        self.weight.resize(n_r, 0.0);
        self.wait_weight = 0.0;

        self.by_value.clear();
        let preference = self.config.contention_preference;
        let occupied = self.config.occupied_radius;
        self.by_value.extend(
            input
                .open_goals()
                .filter(|&r| !input.hand_at(r, occupied))
                .map(|r| {
                    let d = (input.ee - input.targets[r]).norm();
                    (
                        if input.contended(r) {
                            d - preference
                        } else {
                            d
                        },
                        r,
                    )
                }),
        );
        if self.by_value.is_empty() {
            return;
        }
        // Distance (less the preference) orders the Huber values; ties go to the lower index.
        self.by_value
            .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));

        self.build_hypotheses(input);
        let humans = self.hypotheses.len();
        self.odometer.clear();
        self.odometer.resize(humans, 0);
        let mut total = 0.0;
        loop {
            let mut w = 1.0;
            for h in 0..humans {
                w *= self.hypotheses[h][self.odometer[h]].1;
            }
            total += w;
            let allowed = self.by_value.iter().map(|&(_, r)| r).find(|&r| {
                (0..humans).all(|h| {
                    let g = self.hypotheses[h][self.odometer[h]].0;
                    g == NO_GOAL || !input.restrictions.is_restricted(g, r)
                })
            });
            match allowed {
                Some(r) => self.weight[r] += w,
                None => self.wait_weight += w,
            }
            // Advance the odometer.
            let mut h = 0;
            while h < humans {
                self.odometer[h] += 1;
                if self.odometer[h] < self.hypotheses[h].len() {
                    break;
                }
                self.odometer[h] = 0;
                h += 1;
            }
            if h == humans {
                break;
            }
        }
        if total > 0.0 {
            for w in &mut self.weight {
                *w /= total;
            }
            self.wait_weight /= total;
        }
    }

    fn build_hypotheses(&mut self, input: &PolicyInput) {
        let humans = input.people.beliefs.len();
        self.hypotheses.resize_with(humans, Vec::new);
        for (list, belief) in self.hypotheses.iter_mut().zip(input.people.beliefs) {
            list.clear();
            list.extend(
                belief
                    .probs()
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|&(_, p)| p > 0.0),
            );
            list.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            // Drop the tail that holds less than prune_mass in all.
            let mut tail = 0.0;
            while list.len() > 1 && tail + list[list.len() - 1].1 < self.config.prune_mass {
                tail += list[list.len() - 1].1;
                list.pop();
            }
            if list.is_empty() {
                list.push((NO_GOAL, 1.0));
            }
        }
        // Respect the cap by dropping the least likely goal of the longest list.
        let cap = self.config.max_hypotheses.max(1);
        while self
            .hypotheses
            .iter()
            .map(Vec::len)
            .try_fold(1usize, |acc, n| acc.checked_mul(n))
            .is_none_or(|n| n > cap)
        {
            let Some(longest) = self.hypotheses.iter_mut().max_by_key(|l| l.len()) else {
                break;
            };
            if longest.len() <= 1 {
                break;
            }
            longest.pop();
        }
    }
}

impl Policy for Hindsight {
    fn kind(&self) -> PolicyKind {
        PolicyKind::Hindsight
    }

    fn reach(&mut self, input: &PolicyInput) -> Vec3 {
        self.compute_weights(input);
        let attractor = self.attractor;
        let wait = attractor.action(&input.ee, &input.home) * self.wait_weight;
        self.weight
            .iter()
            .enumerate()
            .filter(|&(_, &w)| w > 0.0)
            .map(|(r, &w)| attractor.action(&input.ee, &input.targets[r]) * w)
            .sum::<Vec3>()
            + wait
    }

    fn may_commit(&mut self, input: &PolicyInput, r: usize) -> bool {
        input.blocked_probability(r) < self.config.commit_threshold
            && !input.hand_at(r, self.config.occupied_radius)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cost::Huber;
    use crate::policy::People;
    use crate::predict::Belief;
    use crate::restrict::RestrictionSet;

    fn boxes() -> Vec<Vec3> {
        [-0.3, -0.1, 0.1, 0.3]
            .iter()
            .map(|&y| Vec3::new(0.6, y, -0.3))
            .collect()
    }

    fn policy() -> Hindsight {
        Hindsight::new(
            HindsightConfig::default(),
            Attractor::with_far_speed(Huber::default(), 0.3),
        )
    }

    /// `E_b[Q(x, a)]` with the exact min inside, for a brute-force check of the first-order action.
    fn expected_q(
        x: &Vec3,
        a: &Vec3,
        b: &[f64],
        targets: &[Vec3],
        r_set: &RestrictionSet,
        inv_lambda: f64,
        dt: f64,
    ) -> f64 {
        let h = Huber::default();
        let next = x + a * dt;
        let effort = 0.5 / inv_lambda * a.norm_squared() * dt;
        b.iter()
            .enumerate()
            .map(|(g, p)| {
                let v = (0..targets.len())
                    .filter(|&r| !r_set.is_restricted(g, r))
                    .map(|r| h.value((next - targets[r]).norm()))
                    .fold(f64::INFINITY, f64::min);
                p * (effort + v)
            })
            .sum()
    }

    #[test]
    fn first_order_action_agrees_with_brute_force_minimum_of_expected_q() {
        let targets = boxes();
        let r_set = RestrictionSet::same_goal(4);
        let achieved = [false; 4];
        let x = Vec3::new(0.3, 0.05, 0.05);
        let beliefs_cases = [
            vec![0.25, 0.25, 0.25, 0.25],
            vec![0.05, 0.7, 0.2, 0.05],
            vec![0.0, 0.0, 1.0, 0.0],
            vec![0.4, 0.1, 0.1, 0.4],
        ];
        for probs in beliefs_cases {
            let beliefs = [Belief::from_probs(probs.clone())];
            let input = PolicyInput {
                t: 0.0,
                ee: x,

                targets: &targets,
                achieved: &achieved,
                people: People {
                    beliefs: &beliefs,
                    hands: &[],
                    open: &[true; 4],
                },
                restrictions: &r_set,
                home: Vec3::new(0.3, 0.0, 0.05),
            };
            let mut pol = policy();
            let a = pol.reach(&input);
            let inv_lambda = pol.attractor().inv_lambda;
            // Fine grid over a ball of actions twice the first-order step; small dt so first order holds.
            let dt = 1e-3;
            let radius = 2.0 * a.norm().max(0.05);
            let steps = 40;
            let mut best = (f64::INFINITY, Vec3::zeros());
            for i in -steps..=steps {
                for j in -steps..=steps {
                    for k in -steps..=steps {
                        let c = Vec3::new(f64::from(i), f64::from(j), f64::from(k))
                            * (radius / f64::from(steps));
                        if c.norm() > radius {
                            continue;
                        }
                        let q = expected_q(&x, &c, &probs, &targets, &r_set, inv_lambda, dt);
                        if q < best.0 {
                            best = (q, c);
                        }
                    }
                }
            }
            let cos = a.dot(&best.1) / (a.norm() * best.1.norm());
            assert!(
                cos > 0.995,
                "belief {probs:?}: first-order {a:?} vs grid {:?} (cos {cos})",
                best.1
            );
            assert!(
                (a.norm() - best.1.norm()).abs() < 0.1 * a.norm() + radius / f64::from(steps),
                "{a:?} vs {:?}",
                best.1
            );
        }
    }

    #[test]
    fn known_human_goal_is_never_approached() {
        // Integrate the policy from home with the belief concentrated on each box in turn.
        let targets = boxes();
        let r_set = RestrictionSet::same_goal(4);
        let achieved = [false; 4];
        let home = Vec3::new(0.3, 0.0, 0.05);
        for g in 0..4 {
            let mut probs = vec![0.0; 4];
            probs[g] = 1.0;
            let beliefs = [Belief::from_probs(probs)];
            let mut pol = policy();
            let mut x = home;
            let start = (home - targets[g]).norm();
            let mut min_d = start;
            for _ in 0..2000 {
                let input = PolicyInput {
                    t: 0.0,
                    ee: x,

                    targets: &targets,
                    achieved: &achieved,
                    people: People {
                        beliefs: &beliefs,
                        hands: &[],
                        open: &[true; 4],
                    },
                    restrictions: &r_set,
                    home: Vec3::new(0.3, 0.0, 0.05),
                };
                x += crate::cost::clamp_speed(pol.reach(&input), 0.3) * 0.01;
                min_d = min_d.min((x - targets[g]).norm());
            }
            assert!(min_d >= 0.19, "box {g}: came within {min_d} m");
            let reached = (0..4)
                .filter(|&r| r != g)
                .any(|r| (x - targets[r]).norm() < 0.01);
            assert!(
                reached,
                "box {g}: ended at {x:?} without reaching another box"
            );
            let input = PolicyInput {
                t: 0.0,
                ee: targets[g],

                targets: &targets,
                achieved: &achieved,
                people: People {
                    beliefs: &beliefs,
                    hands: &[],
                    open: &[true; 4],
                },
                restrictions: &r_set,
                home: Vec3::new(0.3, 0.0, 0.05),
            };
            assert!(!pol.may_commit(&input, g));
        }
    }

    #[test]
    fn waits_at_home_when_the_human_holds_the_only_open_box() {
        let targets = boxes();
        let r_set = RestrictionSet::same_goal(4);
        let achieved = [true, true, false, true];
        let beliefs = [Belief::from_probs(vec![0.0, 0.0, 1.0, 0.0])];
        let home = Vec3::new(0.3, 0.0, 0.05);
        let input = PolicyInput {
            t: 0.0,
            ee: home,

            targets: &targets,
            achieved: &achieved,
            people: People {
                beliefs: &beliefs,
                hands: &[],
                open: &[true; 4],
            },
            restrictions: &r_set,
            home,
        };
        assert_eq!(policy().reach(&input), Vec3::zeros());
        // Caught near the box: it backs off toward home.
        let near = targets[2] + Vec3::new(-0.05, 0.0, 0.05);
        let v = policy().reach(&PolicyInput { ee: near, ..input });
        assert!(
            v.dot(&(home - near)) > 0.0 && v.dot(&(targets[2] - near)) < 0.0,
            "{v:?}"
        );
    }

    #[test]
    fn prefers_goals_people_still_need_when_the_preference_is_on() {
        let targets = boxes();
        let r_set = RestrictionSet::same_goal(4);
        let achieved = [false; 4];
        let beliefs = [Belief::from_probs(vec![0.0, 0.0, 0.0, 1.0])];
        // The tool is slightly nearer box 1 (tied already) than box 0 (still to tie).
        let ee = Vec3::new(0.5, -0.19, -0.2);
        let human_open = [true, false, false, true];
        let input = PolicyInput {
            t: 0.0,
            ee,

            targets: &targets,
            achieved: &achieved,
            people: People {
                beliefs: &beliefs,
                hands: &[],
                open: &human_open,
            },
            restrictions: &r_set,
            home: Vec3::new(0.3, 0.0, 0.05),
        };
        let mut paper = Hindsight::new(
            HindsightConfig {
                contention_preference: 0.0,
                ..Default::default()
            },
            *policy().attractor(),
        );
        assert_eq!(paper.goal_weights(&input)[1], 1.0);
        assert_eq!(policy().goal_weights(&input)[0], 1.0);
    }

    #[test]
    fn several_humans_block_all_their_likely_goals() {
        let targets = boxes();
        let r_set = RestrictionSet::same_goal(4);
        let achieved = [false; 4];
        // Human A at box 1, human B at box 2: the robot must head for 0 or 3, never 1 or 2.
        let beliefs = [
            Belief::from_probs(vec![0.0, 1.0, 0.0, 0.0]),
            Belief::from_probs(vec![0.0, 0.0, 1.0, 0.0]),
        ];
        let input = PolicyInput {
            t: 0.0,
            ee: Vec3::new(0.3, -0.02, 0.05),

            targets: &targets,
            achieved: &achieved,
            people: People {
                beliefs: &beliefs,
                hands: &[],
                open: &[true; 4],
            },
            restrictions: &r_set,
            home: Vec3::new(0.3, 0.0, 0.05),
        };
        let mut pol = policy();
        let w = pol.goal_weights(&input).to_vec();
        assert_eq!(w[1] + w[2], 0.0);
        assert!((w[0] - 1.0).abs() < 1e-12, "{w:?}");
        // Uncertain humans: weights still sum to at most one and spread as the product belief says.
        let beliefs = [
            Belief::from_probs(vec![0.5, 0.5, 0.0, 0.0]),
            Belief::from_probs(vec![0.0, 0.0, 0.5, 0.5]),
        ];
        let input = PolicyInput {
            people: People {
                beliefs: &beliefs,
                ..input.people
            },
            ..input
        };
        let w = pol.goal_weights(&input).to_vec();
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_box_with_a_hand_resting_at_it_is_not_pursued_even_if_no_goal_says_so() {
        // The person is done with box 2 (their belief is all on box 0) but their hand rests at box 2.
        let targets = boxes();
        let r_set = RestrictionSet::same_goal(4);
        let achieved = [false, true, false, true];
        let beliefs = [Belief::from_probs(vec![1.0, 0.0, 0.0, 0.0])];
        let hands = [targets[2] + Vec3::new(0.03, 0.0, 0.0)];
        let open = [true, false, false, false];
        let input = PolicyInput {
            t: 0.0,
            ee: Vec3::new(0.45, 0.05, -0.1),
            people: People {
                beliefs: &beliefs,
                hands: &hands,
                open: &open,
            },
            targets: &targets,
            achieved: &achieved,
            restrictions: &r_set,
            home: Vec3::new(0.3, 0.0, 0.05),
        };
        let mut pol = policy();
        assert_eq!(pol.goal_weights(&input)[2], 0.0);
        assert!(
            (pol.wait_weight() - 1.0).abs() < 1e-12,
            "box 0 is the person's, box 2 is under their hand: wait"
        );
        assert!(!pol.may_commit(
            &PolicyInput {
                ee: targets[2],
                ..input
            },
            2
        ));
        // The hand leaves: box 2 is fair game again.
        let away = [Vec3::new(1.0, 0.0, -0.25)];
        let input = PolicyInput {
            people: People {
                hands: &away,
                ..input.people
            },
            ..input
        };
        assert_eq!(pol.goal_weights(&input)[2], 1.0);
    }

    #[test]
    fn hypothesis_cap_is_respected() {
        let targets: Vec<Vec3> = (0..64)
            .map(|i| Vec3::new(0.6, -0.3 + 0.01 * f64::from(i), -0.3))
            .collect();
        let r_set = RestrictionSet::same_goal(64);
        let achieved = vec![false; 64];
        let beliefs: Vec<Belief> = (0..3)
            .map(|_| Belief::from_probs(vec![1.0 / 64.0; 64]))
            .collect();
        let input = PolicyInput {
            t: 0.0,
            ee: Vec3::new(0.3, 0.0, 0.05),

            targets: &targets,
            achieved: &achieved,
            people: People {
                beliefs: &beliefs,
                hands: &[],
                open: &[true; 4],
            },
            restrictions: &r_set,
            home: Vec3::new(0.3, 0.0, 0.05),
        };
        let mut pol = Hindsight::new(
            HindsightConfig {
                max_hypotheses: 1000,
                ..Default::default()
            },
            *policy().attractor(),
        );
        let w = pol.goal_weights(&input);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let n: usize = pol.hypotheses.iter().map(Vec::len).product();
        assert!(n <= 1000, "{n} hypotheses");
    }
}
