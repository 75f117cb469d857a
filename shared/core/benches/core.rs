//! Hot paths of the core, each beside a baseline measured in the same run so the ratio survives a
//! noisy machine: the predictor against the bare distance computation it cannot avoid, the hindsight
//! step against one attractor evaluation per robot goal.
//!
//! `cargo bench -p hrc-core`

use divan::{Bencher, black_box};
use hrc_core::Vec3;
use hrc_core::cost::{Attractor, Huber};
use hrc_core::policy::{Hindsight, HindsightConfig, People, Policy, PolicyInput};
use hrc_core::predict::{Belief, GoalPredictor, HandSample, PredictorConfig, PredictorModel};
use hrc_core::restrict::RestrictionSet;
use hrc_core::rng::Rng;
use hrc_core::vexp;

fn main() {
    divan::main();
}

fn goals(n: usize) -> Vec<Vec3> {
    let mut rng = Rng::new(n as u64);
    (0..n)
        .map(|_| {
            Vec3::new(
                rng.range(0.4, 0.8),
                rng.range(-0.5, 0.5),
                rng.range(-0.35, -0.25),
            )
        })
        .collect()
}

/// A hand path to replay: a reach with noise, so every sample differs.
fn path() -> Vec<Vec3> {
    let mut rng = Rng::new(7);
    (0..256)
        .map(|k| {
            Vec3::new(1.0 - 0.0015 * f64::from(k), 0.001 * f64::from(k), -0.25)
                + Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.004
        })
        .collect()
}

/// One hand sample into one human's predictor (the paper's model).
#[divan::bench(args = [4, 64, 1024])]
fn predictor_update(bencher: Bencher, n: usize) {
    predictor_update_with(bencher, n, PredictorModel::Paper);
}

/// The same with the heading model: one more O(goals) pass per sample, against the paper's above.
#[divan::bench(args = [4, 64, 1024])]
fn predictor_update_heading(bencher: Bencher, n: usize) {
    predictor_update_with(bencher, n, PredictorModel::Heading);
}

fn predictor_update_with(bencher: Bencher, n: usize, model: PredictorModel) {
    let config = PredictorConfig {
        model,
        ..PredictorConfig::default()
    };
    let mut pred = GoalPredictor::new(config, goals(n)).unwrap();
    let path = path();
    let mut k = 0usize;
    bencher.bench_local(|| {
        k += 1;
        let s = HandSample {
            t: k as f64 / 30.0,
            position: path[k % path.len()],
        };
        black_box(pred.observe(s).map(|b| b.probs()[0]).ok());
    });
}

/// Baseline, scalar: the `n` hand-to-goal distances and exponentials any predictor of this form must
/// compute, one goal at a time with libm's `exp` (how the predictor computed them before).
#[divan::bench(args = [4, 64, 1024])]
fn baseline_distances_and_exp(bencher: Bencher, n: usize) {
    let g = goals(n);
    let path = path();
    let mut out = vec![0.0; n];
    let mut k = 0usize;
    bencher.bench_local(|| {
        k += 1;
        let p = path[k % path.len()];
        for (o, g) in out.iter_mut().zip(&g) {
            *o = (-(p - g).norm()).exp();
        }
        black_box(out[0]);
    });
}

/// Baseline, vectorised: the same distances over goals laid out as arrays, their exponentials and
/// the sum that normalises them, with the predictor's own wide kernels (`vexp`). The floor of the
/// predictor's per-goal work.
#[divan::bench(args = [4, 64, 1024])]
fn baseline_vectorised_distances_and_exp(bencher: Bencher, n: usize) {
    let g = goals(n);
    let (gx, gy, gz): (Vec<f64>, Vec<f64>, Vec<f64>) = (
        g.iter().map(|g| g.x).collect(),
        g.iter().map(|g| g.y).collect(),
        g.iter().map(|g| g.z).collect(),
    );
    let path = path();
    let (mut d, mut e) = (vec![0.0; n], vec![0.0; n]);
    let mut k = 0usize;
    bencher.bench_local(|| {
        k += 1;
        let p = path[k % path.len()];
        vexp::distances([p.x, p.y, p.z], &gx, &gy, &gz, &mut d);
        black_box(vexp::exp_shifted_sum(&d, 0.0, &mut e));
    });
}

/// One sample for each of `humans` people, 4 goals each (one predictor per person).
#[divan::bench(args = [1, 8])]
fn predictor_update_humans(bencher: Bencher, humans: usize) {
    let mut preds: Vec<GoalPredictor> = (0..humans)
        .map(|_| GoalPredictor::new(PredictorConfig::default(), goals(4)).unwrap())
        .collect();
    let path = path();
    let mut k = 0usize;
    bencher.bench_local(|| {
        k += 1;
        for (h, pred) in preds.iter_mut().enumerate() {
            let s = HandSample {
                t: k as f64 / 30.0,
                position: path[(k + 17 * h) % path.len()],
            };
            black_box(pred.observe(s).is_ok());
        }
    });
}

struct PolicyCase {
    targets: Vec<Vec3>,
    beliefs: Vec<Belief>,
    achieved: Vec<bool>,
    human_open: Vec<bool>,
    restrictions: RestrictionSet,
}

fn policy_case(humans: usize, n: usize) -> PolicyCase {
    let mut rng = Rng::new(3);
    let beliefs = (0..humans)
        .map(|_| {
            let w: Vec<f64> = (0..n).map(|_| rng.uniform() + 0.01).collect();
            let s: f64 = w.iter().sum();
            Belief::from_probs(w.iter().map(|x| x / s).collect())
        })
        .collect();
    PolicyCase {
        targets: goals(n),
        beliefs,
        achieved: vec![false; n],
        human_open: vec![true; n],
        restrictions: RestrictionSet::same_goal(n),
    }
}

impl PolicyCase {
    fn input(&self) -> PolicyInput<'_> {
        PolicyInput {
            t: 0.0,
            ee: Vec3::new(0.3, 0.0, 0.05),
            people: People {
                beliefs: &self.beliefs,
                hands: &[],
                open: &self.human_open,
            },
            targets: &self.targets,
            achieved: &self.achieved,
            restrictions: &self.restrictions,
            home: Vec3::new(0.3, 0.0, 0.05),
        }
    }
}

fn attractor() -> Attractor {
    Attractor::with_far_speed(Huber::default(), 0.24)
}

/// One hindsight step: `n` human goals × `n` robot goals, one person, belief spread over all of them.
#[divan::bench(args = [4, 64])]
fn hindsight_step(bencher: Bencher, n: usize) {
    let c = policy_case(1, n);
    let mut policy = Hindsight::new(HindsightConfig::default(), attractor());
    let input = c.input();
    bencher.bench_local(|| black_box(policy.reach(black_box(&input))));
}

/// Several people, 4 goals: the sweep over blocked positions (what the policy runs).
#[divan::bench(args = [2, 4, 6, 8])]
fn hindsight_step_humans(bencher: Bencher, humans: usize) {
    let c = policy_case(humans, 4);
    let mut policy = Hindsight::new(HindsightConfig::default(), attractor());
    let input = c.input();
    bencher.bench_local(|| black_box(policy.reach(black_box(&input))));
}

/// Reference for `hindsight_step_humans`: the same weights by enumerating the 4^humans joint
/// hypotheses (capped at `max_hypotheses`, 4096, so 8 people are enumerated in part only).
#[divan::bench(args = [2, 4, 6, 8])]
fn hindsight_enumerated_humans(bencher: Bencher, humans: usize) {
    let c = policy_case(humans, 4);
    let mut policy = Hindsight::new(HindsightConfig::default(), attractor());
    let input = c.input();
    bencher.bench_local(|| black_box(policy.goal_weights_enumerated(black_box(&input))[0]));
}

/// The soak's load: `humans` people over 256 goals, beliefs spread over all of them.
#[divan::bench(args = [1, 8, 16])]
fn hindsight_step_256_goals(bencher: Bencher, humans: usize) {
    let c = policy_case(humans, 256);
    let mut policy = Hindsight::new(HindsightConfig::default(), attractor());
    let input = c.input();
    bencher.bench_local(|| black_box(policy.reach(black_box(&input))));
}

/// Baseline: one attractor action per robot goal, the least a policy over `n` goals evaluates.
#[divan::bench(args = [4, 64, 256])]
fn baseline_attractors(bencher: Bencher, n: usize) {
    let targets = goals(n);
    let a = attractor();
    let ee = Vec3::new(0.3, 0.0, 0.05);
    bencher.bench_local(|| {
        black_box(
            targets
                .iter()
                .map(|g| a.action(black_box(&ee), g))
                .sum::<Vec3>(),
        )
    });
}
