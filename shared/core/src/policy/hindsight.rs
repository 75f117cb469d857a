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
//! for last is what makes a robot wait at the end of a trial. Zero gives the paper's policy.
//!
//! With several humans the hypotheses are the joint goals, the humans independent; a robot goal is
//! allowed only if no human's goal restricts it. The weights are computed without enumerating the
//! joint hypotheses (up to 256^8 at the soak's load): the pursued goal is the first of the value
//! order that nobody blocks, so a sweep folds in one person at a time a distribution over *which
//! positions of that order are blocked*. It stops at the positions the people can block at all
//! (`people · widest + 1`, see `sweep`), so it is exact for any restriction set as long as that is
//! at most 64 (the bits of a mask). Joint states below `prune_mass` are dropped and at most
//! `max_hypotheses` kept, their mass spread over the rest as the enumeration does; twice the
//! dropped mass bounds the error ([`Hindsight::error_bound`], tested). The enumeration stays as the reference
//! ([`Hindsight::goal_weights_enumerated`]), compared with the sweep by a property test.
//!
//! Cost: O(G_r + m log m) to order the first `m` robot goals, then O(people · states · blocking
//! goals); for one person and "the same box", a handful of states.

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
    /// Upper bound on the joint states the sweep keeps per tick (and on the joint hypotheses of
    /// the reference enumeration).
    pub max_hypotheses: usize,
    /// Joint states of the sweep less likely than this are dropped (and, in the enumeration, each
    /// person's least likely goals holding less than this in all).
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

/// The most positions of the value order the sweep tracks (the bits of its masks): enough for 63
/// people who each block one box.
const MAX_POSITIONS: usize = 64;

/// Up to this many positions the sweep merges states in a table of 2^m (2 MiB at 18).
const DENSE_POSITIONS: usize = 18;

/// The sweep's scratch.
#[derive(Clone, Debug, Default)]
struct Sweep {
    /// Per human goal, the positions of the value order it blocks (bit j: the j-th closest goal).
    masks: Vec<u64>,
    /// The human goals with a nonzero mask this tick.
    touched: Vec<usize>,
    /// One person's distribution over masks.
    buckets: Vec<(u64, f64)>,
    /// The joint distribution over blocked positions of the people folded in so far.
    states: Vec<(u64, f64)>,
    next: Vec<(u64, f64)>,
    /// Up to this many positions (`DENSE_POSITIONS`; tests lower it to reach the sorted merge),
    /// states are merged in a table indexed by mask.
    dense_limit: usize,
    dense: Vec<f64>,
    active: Vec<u64>,
}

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
    /// Probability mass the last sweep dropped or could not resolve.
    dropped: f64,
    scratch: Sweep,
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
            dropped: 0.0,
            scratch: Sweep {
                dense_limit: DENSE_POSITIONS,
                ..Sweep::default()
            },
        }
    }

    pub fn attractor(&self) -> &Attractor {
        &self.attractor
    }

    /// The belief-weighted probability of each robot goal being the one pursued, `Σ b · [g* = r]`;
    /// the remainder (to 1) is [`Self::wait_weight`], when any goal may be pursued at all (with
    /// none, every weight and the wait weight are 0: the robot stays where it is).
    pub fn goal_weights(&mut self, input: &PolicyInput) -> &[f64] {
        self.compute_weights(input);
        &self.weight
    }

    /// The weight of the hypotheses under which the robot must wait, from the last computation.
    pub fn wait_weight(&self) -> f64 {
        self.wait_weight
    }

    /// The same weights by enumerating every joint hypothesis (after `prune_mass` and
    /// `max_hypotheses` per person): the reference the sweep is tested and benchmarked against.
    pub fn goal_weights_enumerated(&mut self, input: &PolicyInput) -> &[f64] {
        if self.order_goals(input) {
            self.enumerate(input);
        }
        &self.weight
    }

    /// An upper bound on the L1 error of the last [`Self::goal_weights`] (its weights and the
    /// wait weight): twice the probability of the joint states the sweep dropped (then spread
    /// over the rest) or could not resolve (past `MAX_POSITIONS`, read as waiting); 0 when exact.
    pub fn error_bound(&self) -> f64 {
        2.0 * self.dropped
    }

    fn compute_weights(&mut self, input: &PolicyInput) {
        if self.order_goals(input) {
            self.sweep(input);
        }
    }

    /// Clear the weights and gather the robot goals that may be pursued, with their values, into
    /// `by_value`; false when there is none.
    fn order_goals(&mut self, input: &PolicyInput) -> bool {
        let n_r = input.targets.len();
        self.weight.clear();
        self.weight.resize(n_r, 0.0);
        self.wait_weight = 0.0;
        self.dropped = 0.0;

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
        !self.by_value.is_empty()
    }

    /// Sort the first `m` of `by_value` (all of them with `m` = its length) into value order:
    /// distance less the preference orders the Huber values; ties go to the lower index.
    fn sort_goals(&mut self, m: usize) {
        let order = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        if m < self.by_value.len() {
            self.by_value.select_nth_unstable_by(m, order);
        }
        self.by_value[..m].sort_unstable_by(order);
    }

    /// The exact sweep. The pursued goal is the first of `by_value` that no person blocks, so its
    /// weight is the probability that every goal before it is blocked and it is not. People are
    /// independent, so that is a product over people of a distribution over which of the first `m`
    /// goals each one blocks: fold them in one at a time, keeping the joint distribution over the
    /// set of blocked positions (a bit mask). One person blocks at most `widest` goals, so `H` people
    /// block at most `H · widest`, and `m = H · widest + 1` positions decide every case: past them
    /// nothing changes (`m` is cut at 64, the bits of a mask; the mass of "all 64 blocked" is then
    /// read as waiting and counted in the bound). Work: O(people · states · blocking goals), with
    /// states ≤ 2^m but in practice the few masks with any probability; states below `prune_mass`
    /// are dropped, and at most `max_hypotheses` kept ([`Self::error_bound`]).
    fn sweep(&mut self, input: &PolicyInput) {
        let k = self.by_value.len();
        let humans = input.people.beliefs.len();
        let widest = input.restrictions.widest();
        let m = (humans * widest)
            .saturating_add(1)
            .min(k)
            .min(MAX_POSITIONS);
        self.sort_goals(m);
        let sweep = &mut self.scratch;
        // Which of the first m positions each human goal blocks.
        for &g in &sweep.touched {
            sweep.masks[g] = 0;
        }
        sweep.touched.clear();
        sweep.masks.resize(input.restrictions.human_goals(), 0);
        for (j, &(_, r)) in self.by_value[..m].iter().enumerate() {
            for &g in input.restrictions.restrictors(r) {
                if sweep.masks[g] == 0 {
                    sweep.touched.push(g);
                }
                sweep.masks[g] |= 1 << j;
            }
        }
        sweep.states.clear();
        sweep.states.push((0, 1.0));
        let cap = self.config.max_hypotheses.max(1);
        for (person, belief) in input.people.beliefs.iter().enumerate() {
            let probs = belief.probs();
            let total: f64 = probs.iter().filter(|p| **p > 0.0).sum();
            if total <= 0.0 {
                continue; // no goal left: this person blocks nothing
            }
            sweep.buckets.clear();
            let mut free = total;
            for &g in &sweep.touched {
                let p = probs.get(g).copied().unwrap_or(0.0);
                if p > 0.0 {
                    sweep.buckets.push((sweep.masks[g], p / total));
                    free -= p;
                }
            }
            if sweep.buckets.is_empty() {
                continue;
            }
            let free = (free / total).max(0.0);
            // The people still to come block at most `reach` more positions, so the first free
            // one ends among the first `reach + 1` free ones now: bits past those never decide
            // it, and clearing them merges states that can no longer differ.
            let reach = (humans - person - 1) * widest;
            let positions = if m >= 64 { u64::MAX } else { (1 << m) - 1 };
            let relevant = |s: u64| {
                let mut free = !s;
                // Fewer free positions than that among the m: nothing to clear.
                if ((free & positions).count_ones() as usize) <= reach {
                    return s;
                }
                for _ in 0..reach {
                    free &= free.wrapping_sub(1);
                }
                match free.trailing_zeros() {
                    top @ 0..63 => s & ((2 << top) - 1),
                    _ => s,
                }
            };
            sweep.next.clear();
            for &(s, ps) in &sweep.states {
                if free > 0.0 {
                    sweep.next.push((relevant(s), ps * free));
                }
                for &(b, pb) in &sweep.buckets {
                    sweep.next.push((relevant(s | b), ps * pb));
                }
            }
            sweep.states.clear();
            if m <= sweep.dense_limit {
                // Merge equal masks in a table indexed by mask: no sort.
                sweep.dense.resize(1 << m, 0.0);
                for &(s, p) in &sweep.next {
                    let cell = &mut sweep.dense[s as usize];
                    if *cell == 0.0 && p > 0.0 {
                        sweep.active.push(s);
                    }
                    *cell += p;
                }
                for s in sweep.active.drain(..) {
                    let cell = &mut sweep.dense[s as usize];
                    sweep.states.push((s, *cell));
                    *cell = 0.0;
                }
            } else {
                sweep.next.sort_unstable_by_key(|&(s, _)| s);
                for &(s, p) in &sweep.next {
                    match sweep.states.last_mut() {
                        Some(last) if last.0 == s => last.1 += p,
                        _ => sweep.states.push((s, p)),
                    }
                }
            }
            let prune = self.config.prune_mass;
            let dropped = &mut self.dropped;
            sweep.states.retain(|&(_, p)| {
                let keep = p >= prune;
                if !keep {
                    *dropped += p;
                }
                keep
            });
            if sweep.states.len() > cap {
                sweep
                    .states
                    .select_nth_unstable_by(cap, |a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
                self.dropped += sweep.states[cap..].iter().map(|s| s.1).sum::<f64>();
                sweep.states.truncate(cap);
            }
        }
        let mut unresolved = 0.0;
        for &(s, p) in &sweep.states {
            let first_free = (!s).trailing_zeros() as usize;
            if first_free < m {
                self.weight[self.by_value[first_free].1] += p;
            } else {
                // Every one of the m positions blocked: with m = k nothing may be pursued; with
                // m cut at MAX_POSITIONS the rest is unknown, and waiting is the safe reading.
                self.wait_weight += p;
                if m < k {
                    unresolved += p;
                }
            }
        }
        // What was dropped is spread over what was kept, as the enumeration does, so the action
        // keeps its size: the weights are the kept states' distribution, conditioned.
        if self.dropped > 0.0 {
            let kept = self.weight.iter().sum::<f64>() + self.wait_weight;
            if kept > 0.0 {
                self.weight.iter_mut().for_each(|w| *w /= kept);
                self.wait_weight /= kept;
            }
        }
        self.dropped += unresolved;
    }

    /// The enumeration of joint hypotheses.
    fn enumerate(&mut self, input: &PolicyInput) {
        self.sort_goals(self.by_value.len());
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
        let config = |max_hypotheses| HindsightConfig {
            max_hypotheses,
            prune_mass: 0.0,
            ..Default::default()
        };
        let mut pol = Hindsight::new(config(1000), *policy().attractor());
        let w = pol.goal_weights_enumerated(&input);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let n: usize = pol.hypotheses.iter().map(Vec::len).product();
        assert!(n <= 1000, "{n} hypotheses");
        // The sweep keeps at most that many joint states, and says how much it dropped.
        let exact = Hindsight::new(config(usize::MAX), *policy().attractor())
            .goal_weights(&input)
            .to_vec();
        let mut capped = Hindsight::new(config(3), *policy().attractor());
        let w = capped.goal_weights(&input).to_vec();
        assert!(capped.scratch.states.len() <= 3);
        let err = l1(&w, capped.wait_weight(), &exact, 0.0);
        assert!(capped.error_bound() > 0.0);
        assert!(
            err <= capped.error_bound() + 1e-12,
            "{err} > {}",
            capped.error_bound()
        );
    }

    /// 70 people, each certainly at a box of their own among 80: past the 64 positions a mask holds.
    /// The one joint hypothesis is known, so the enumeration is the answer; the sweep cannot see
    /// past 64 positions, reads "all blocked" as waiting, and its bound covers that.
    #[test]
    fn past_sixty_four_positions_the_bound_covers_what_the_sweep_cannot_see() {
        let n = 80;
        let targets: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new(0.6, -0.4 + 0.01 * i as f64, -0.3))
            .collect();
        let r_set = RestrictionSet::same_goal(n);
        let achieved = vec![false; n];
        let open = vec![true; n];
        let beliefs: Vec<Belief> = (0..70)
            .map(|h| {
                let mut p = vec![0.0; n];
                p[h] = 1.0;
                Belief::from_probs(p)
            })
            .collect();
        let input = PolicyInput {
            t: 0.0,
            ee: Vec3::new(0.6, -0.45, -0.3),
            targets: &targets,
            achieved: &achieved,
            people: People {
                beliefs: &beliefs,
                hands: &[],
                open: &open,
            },
            restrictions: &r_set,
            home: Vec3::new(0.3, 0.0, 0.05),
        };
        let mut reference = policy();
        let want = reference.goal_weights_enumerated(&input).to_vec();
        assert_eq!(want[70], 1.0, "the first free box");
        let mut sweep = policy();
        let got = sweep.goal_weights(&input).to_vec();
        assert_eq!(sweep.wait_weight(), 1.0);
        let err = l1(&got, sweep.wait_weight(), &want, reference.wait_weight());
        assert!(
            err <= sweep.error_bound() + 1e-12,
            "{err} > {}",
            sweep.error_bound()
        );
        assert_eq!(sweep.error_bound(), 2.0);
    }

    fn l1(a: &[f64], wait_a: f64, b: &[f64], wait_b: f64) -> f64 {
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() + (wait_a - wait_b).abs()
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        /// A random cell: robot goals on a line, people with random beliefs over the human goals,
        /// a random restriction set (not only "the same box"), some goals achieved or under a hand.
        /// Goals; per person a belief; restricted pairs; achieved; open; the tool's y.
        type Cell = (
            usize,
            Vec<Vec<f64>>,
            Vec<(usize, usize)>,
            Vec<bool>,
            Vec<bool>,
            f64,
        );

        fn cell() -> impl Strategy<Value = Cell> {
            (1usize..8, 1usize..6).prop_flat_map(|(goals, humans)| {
                (
                    Just(goals),
                    prop::collection::vec(
                        prop::collection::vec(
                            prop_oneof![Just(0.0), 0.0..1.0f64, 1e-6..1e-3f64],
                            goals,
                        ),
                        humans,
                    ),
                    prop::collection::vec((0..goals, 0..goals), 0..3 * goals),
                    prop::collection::vec(prop::bool::weighted(0.2), goals),
                    prop::collection::vec(prop::bool::weighted(0.6), goals),
                    -0.3..0.3f64,
                )
            })
        }

        fn setup(
            goals: usize,
            pairs: &[(usize, usize)],
            diagonal: bool,
        ) -> (Vec<Vec3>, RestrictionSet) {
            let targets = (0..goals)
                .map(|i| Vec3::new(0.6, -0.3 + 0.1 * i as f64, -0.3))
                .collect();
            let mut r = RestrictionSet::none(goals, goals);
            if diagonal {
                (0..goals).for_each(|i| r.restrict(i, i));
            }
            for &(h, g) in pairs {
                r.restrict(h, g);
            }
            (targets, r)
        }

        /// The tool at `(0.4, y, -0.1)`, no tracked hands.
        fn input_at<'a>(
            y: f64,
            targets: &'a [Vec3],
            achieved: &'a [bool],
            beliefs: &'a [Belief],
            open: &'a [bool],
            restrictions: &'a RestrictionSet,
        ) -> PolicyInput<'a> {
            PolicyInput {
                t: 0.0,
                ee: Vec3::new(0.4, y, -0.1),
                targets,
                achieved,
                people: People {
                    beliefs,
                    hands: &[],
                    open,
                },
                restrictions,
                home: Vec3::new(0.3, 0.0, 0.05),
            }
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(512))]

            /// With nothing pruned the sweep is the enumeration, to floating-point error.
            #[test]
            fn the_sweep_equals_the_enumeration(
                (goals, probs, pairs, achieved, open, y) in cell(),
                diagonal in any::<bool>(),
                sorted_merge in any::<bool>(),
            ) {
                let (targets, r_set) = setup(goals, &pairs, diagonal);
                let beliefs: Vec<Belief> = probs.into_iter().map(Belief::from_probs).collect();
                let input = input_at(y, &targets, &achieved, &beliefs, &open, &r_set);
                let config = HindsightConfig { max_hypotheses: usize::MAX, prune_mass: 0.0, ..Default::default() };
                let mut fast = Hindsight::new(config.clone(), *policy().attractor());
                if sorted_merge {
                    fast.scratch.dense_limit = 0;
                }
                let mut slow = Hindsight::new(config, *policy().attractor());
                let w = fast.goal_weights(&input).to_vec();
                let reference = slow.goal_weights_enumerated(&input).to_vec();
                prop_assert_eq!(fast.error_bound(), 0.0);
                let err = l1(&w, fast.wait_weight(), &reference, slow.wait_weight());
                prop_assert!(err < 1e-12, "{:?} + {} vs {:?} + {}", w, fast.wait_weight(), reference, slow.wait_weight());
                let (a, b) = (fast.reach(&input), slow.reach(&input));
                prop_assert!((a - b).norm() < 1e-9, "{} vs {}", a, b);
            }

            /// Many people, too many joint hypotheses to enumerate: the table and the sorted merge
            /// of the joint states agree.
            #[test]
            fn the_two_merges_agree_with_many_people(
                goals in 2usize..20,
                people in prop::collection::vec(prop::collection::vec(0.0..1.0f64, 20), 1..14),
                y in -0.3..0.3f64,
            ) {
                let (targets, r_set) = setup(goals, &[], true);
                let beliefs: Vec<Belief> = people.into_iter().map(|mut p| { p.truncate(goals); Belief::from_probs(p) }).collect();
                let achieved = vec![false; goals];
                let open = vec![true; goals];
                let input = input_at(y, &targets, &achieved, &beliefs, &open, &r_set);
                let config = HindsightConfig { max_hypotheses: usize::MAX, prune_mass: 0.0, ..Default::default() };
                let mut table = Hindsight::new(config.clone(), *policy().attractor());
                let mut sorted = Hindsight::new(config, *policy().attractor());
                sorted.scratch.dense_limit = 0;
                let a = table.goal_weights(&input).to_vec();
                let b = sorted.goal_weights(&input).to_vec();
                prop_assert!(l1(&a, table.wait_weight(), &b, sorted.wait_weight()) < 1e-12);
                prop_assert!((a.iter().sum::<f64>() + table.wait_weight() - 1.0).abs() < 1e-12);
            }

            /// With pruning, the error stays within the bound the sweep reports.
            #[test]
            fn pruning_stays_within_its_bound(
                (goals, probs, pairs, achieved, open, y) in cell(),
                prune in prop_oneof![Just(1e-3), Just(1e-2), Just(0.1)],
                cap in 1usize..6,
            ) {
                let (targets, r_set) = setup(goals, &pairs, true);
                let beliefs: Vec<Belief> = probs.into_iter().map(Belief::from_probs).collect();
                let input = input_at(y, &targets, &achieved, &beliefs, &open, &r_set);
                let exact = HindsightConfig { max_hypotheses: usize::MAX, prune_mass: 0.0, ..Default::default() };
                let mut reference = Hindsight::new(exact, *policy().attractor());
                let want = reference.goal_weights_enumerated(&input).to_vec();
                let mut pruned = Hindsight::new(
                    HindsightConfig { max_hypotheses: cap, prune_mass: prune, ..Default::default() },
                    *policy().attractor(),
                );
                pruned.scratch.dense_limit = if cap % 2 == 0 { 0 } else { DENSE_POSITIONS };
                let got = pruned.goal_weights(&input).to_vec();
                let err = l1(&got, pruned.wait_weight(), &want, reference.wait_weight());
                prop_assert!(err <= pruned.error_bound() + 1e-12, "{} > {}", err, pruned.error_bound());
            }
        }
    }
}
