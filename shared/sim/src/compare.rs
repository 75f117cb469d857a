//! Studies side by side: the ablation of every rule beyond the paper, and the same cell with other
//! people or another tracker. Each variant is a whole study (same participants count and seed), so
//! the rows differ only by what the variant changes.

use crate::stats::{self, Interval, MeanSd};
use crate::study::{PerAlgorithm, StudyConfig, StudyResult, run_study};
use crate::trial::TrialError;
use hrc_core::metrics::TrialMetrics;
use hrc_core::policy::PolicyKind;
use hrc_scene::Scene;
use serde::Serialize;
use std::fmt::Write as _;

/// A named cell to run the study on.
#[derive(Clone, Debug)]
pub struct Variant {
    pub name: String,
    pub scene: Scene,
}

/// A rule of ours, beyond the paper, and how to switch it off.
pub struct Rule {
    pub name: &'static str,
    /// The scene key that switches it off, as the ablation table names it.
    pub off: &'static str,
    pub switch_off: fn(&mut Scene),
}

/// Every rule beyond the paper that a scene can switch off, in the README's order.
pub const RULES: [Rule; 11] = [
    Rule {
        name: "dwell evidence in the predictor",
        off: "predictor.dwell_cost = 0",
        switch_off: |s| s.predictor.dwell_cost = 0.0,
    },
    Rule {
        name: "contention preference",
        off: "robot.hindsight.contention_preference = 0",
        switch_off: |s| s.robot.hindsight.contention_preference = 0.0,
    },
    Rule {
        name: "hand-proximity rule",
        off: "robot.hindsight.occupied_radius = 0",
        switch_off: |s| s.robot.hindsight.occupied_radius = 0.0,
    },
    Rule {
        name: "commit radius",
        off: "robot.task.commit_radius = arrive_tolerance",
        switch_off: |s| s.robot.task.commit_radius = s.robot.task.arrive_tolerance,
    },
    Rule {
        name: "decisiveness 2",
        off: "robot.task.decisiveness = 1",
        switch_off: |s| s.robot.task.decisiveness = 1.0,
    },
    Rule {
        name: "backing away in a protective stop",
        off: "robot.driver.ssm.retreat_speed = 0",
        switch_off: |s| s.robot.driver.ssm.retreat_speed = 0.0,
    },
    Rule {
        name: "release from a protective stop",
        off: "robot.driver.ssm.release = false",
        switch_off: |s| s.robot.driver.ssm.release = false,
    },
    Rule {
        name: "occluded hands kept",
        off: "robot.driver.ssm.keep_occluded = false",
        switch_off: |s| s.robot.driver.ssm.keep_occluded = false,
    },
    Rule {
        name: "worst case over a person's samples",
        off: "robot.driver.ssm.window = 0",
        switch_off: |s| s.robot.driver.ssm.window = 0.0,
    },
    Rule {
        name: "giving up a held approach or stamp",
        off: "robot.task.yield_radius, stop_patience, stall_time = 0",
        switch_off: |s| {
            let task = &mut s.robot.task;
            (task.yield_radius, task.stop_patience, task.stall_time) = (0.0, 0.0, 0.0);
        },
    },
    Rule {
        name: "speed and separation monitoring",
        off: "robot.driver.ssm.enabled = false",
        switch_off: |s| s.robot.driver.ssm.enabled = false,
    },
];

/// `base` with every rule beyond the paper off: the paper's models (`scenes/paper-exact.toml`).
pub fn paper_exact(base: &Scene) -> Scene {
    let mut scene = base.clone();
    for rule in &RULES {
        (rule.switch_off)(&mut scene);
    }
    scene
}

/// The ablation: `base`, then each rule off on its own, then all of them off.
pub fn ablation(base: &Scene) -> Vec<Variant> {
    let mut variants = vec![Variant {
        name: "every rule on (the default)".into(),
        scene: base.clone(),
    }];
    for rule in &RULES {
        let mut scene = base.clone();
        (rule.switch_off)(&mut scene);
        variants.push(Variant {
            name: format!("− {} (`{}`)", rule.name, rule.off),
            scene,
        });
    }
    variants.push(Variant {
        name: "every rule off: the paper's models (`scenes/paper-exact.toml`)".into(),
        scene: paper_exact(base),
    });
    variants
}

/// One variant's study, as the comparison tables give it.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub variant: String,
    /// Mean collision time, % (hand within 8 cm of the tool).
    pub collision_time_pct: PerAlgorithm<f64>,
    /// Mean robot time, s.
    pub robot_time_s: PerAlgorithm<f64>,
    /// Hindsight's mean robot time over control's.
    pub robot_time_ratio_hindsight_to_control: f64,
    /// Human idle time, mean and SD, s.
    pub idle_time_s: PerAlgorithm<MeanSd>,
    /// Arm within the collision distance of a hand at all, % of trials.
    pub trials_with_collision_pct: PerAlgorithm<f64>,
    pub incomplete_trials: usize,
}

impl Row {
    fn of(variant: &str, result: &StudyResult) -> Self {
        let metric = |name: &str| {
            TrialMetrics::NAMES
                .iter()
                .position(|&n| n == name)
                .unwrap_or(0)
        };
        let (collision, robot, idle) = (
            metric("collision_time_pct"),
            metric("robot_time_s"),
            metric("idle_time_s"),
        );
        let mean = |k, m| stats::mean_sd(&result.values(k, m)).mean;
        let robot_time_s = PerAlgorithm::from_fn(|k| mean(k, robot));
        Self {
            variant: variant.to_owned(),
            collision_time_pct: PerAlgorithm::from_fn(|k| mean(k, collision)),
            robot_time_ratio_hindsight_to_control: robot_time_s.hindsight / robot_time_s.control,
            robot_time_s,
            idle_time_s: PerAlgorithm::from_fn(|k| stats::mean_sd(&result.values(k, idle))),
            trials_with_collision_pct: PerAlgorithm::from_fn(|k| {
                let v = result.values(k, collision);
                100.0 * v.iter().filter(|&&x| x > 0.0).count() as f64 / v.len().max(1) as f64
            }),
            incomplete_trials: result.rows.iter().filter(|r| !r.completed).count(),
        }
    }

    /// Hindsight keeps the hand clearest (least collision time) and idles the person least.
    pub fn hindsight_wins(&self) -> (bool, bool) {
        let c = &self.collision_time_pct;
        let i = &self.idle_time_s;
        (
            c.hindsight <= c.predict_then_act && c.hindsight <= c.control,
            i.hindsight.mean <= i.predict_then_act.mean && i.hindsight.mean <= i.control.mean,
        )
    }
}

/// Run the study on every variant.
pub fn compare(
    variants: &[Variant],
    config: &StudyConfig,
    mut progress: impl FnMut(&str),
) -> Result<Vec<Row>, TrialError> {
    variants
        .iter()
        .map(|v| {
            progress(&v.name);
            let result = run_study(&v.scene, config, |_, _| {})?;
            Ok(Row::of(&v.name, &result))
        })
        .collect()
}

/// More contact than this in one trial is what the monitor must never allow (issue 25), s.
pub const LONG_CONTACT_S: f64 = 3.0;

/// One variant over several seeds: the hazard a monitor can create, and what it costs.
#[derive(Clone, Debug, Serialize)]
pub struct ContactRow {
    pub variant: String,
    pub seeds: Vec<u64>,
    /// Trials per algorithm, over every seed.
    pub trials: usize,
    /// Clamp episodes over every trial: a protective stop longer than 1 s with a hand within the
    /// collision distance of the arm.
    pub clamp_episodes: PerAlgorithm<usize>,
    /// Trials with more than [`LONG_CONTACT_S`] of contact.
    pub long_contact_trials: PerAlgorithm<usize>,
    /// Contact seconds per trial, the tool still and moving: the mean over seeds of each seed's
    /// mean, with its 95 % interval across seeds.
    pub contact_still_s: PerAlgorithm<Interval>,
    pub contact_moving_s: PerAlgorithm<Interval>,
    /// The longest contact in any trial, s.
    pub longest_contact_s: PerAlgorithm<f64>,
    /// Robot time, s: the mean over seeds of each seed's mean, with its 95 % interval.
    pub robot_time_s: PerAlgorithm<Interval>,
    pub incomplete_trials: usize,
}

impl ContactRow {
    /// The row of `variant` from its study at each seed.
    pub fn of(variant: &str, results: &[StudyResult]) -> Self {
        let metric = |name: &str| {
            TrialMetrics::NAMES
                .iter()
                .position(|&n| n == name)
                .expect("a metric's name")
        };
        let per_seed = |k, m| -> Vec<f64> {
            results
                .iter()
                .map(|r| stats::mean_sd(&r.values(k, m)).mean)
                .collect()
        };
        let every = |k, m| -> Vec<f64> { results.iter().flat_map(|r| r.values(k, m)).collect() };
        let (clamps, contact, longest) = (
            metric("clamp_episodes"),
            metric("contact_s"),
            metric("longest_contact_s"),
        );
        Self {
            variant: variant.to_owned(),
            seeds: results.iter().map(|r| r.seed).collect(),
            trials: results.iter().map(|r| r.participants).sum(),
            clamp_episodes: PerAlgorithm::from_fn(|k| {
                every(k, clamps).iter().sum::<f64>() as usize
            }),
            long_contact_trials: PerAlgorithm::from_fn(|k| {
                every(k, contact)
                    .iter()
                    .filter(|&&s| s > LONG_CONTACT_S)
                    .count()
            }),
            contact_still_s: PerAlgorithm::from_fn(|k| {
                stats::interval(&per_seed(k, metric("contact_still_s")))
            }),
            contact_moving_s: PerAlgorithm::from_fn(|k| {
                stats::interval(&per_seed(k, metric("contact_moving_s")))
            }),
            longest_contact_s: PerAlgorithm::from_fn(|k| {
                every(k, longest).into_iter().fold(0.0, f64::max)
            }),
            robot_time_s: PerAlgorithm::from_fn(|k| {
                stats::interval(&per_seed(k, metric("robot_time_s")))
            }),
            incomplete_trials: results
                .iter()
                .flat_map(|r| &r.rows)
                .filter(|r| !r.completed)
                .count(),
        }
    }
}

/// Run the study on every variant at each of `seeds`.
pub fn compare_seeds(
    variants: &[Variant],
    config: &StudyConfig,
    seeds: &[u64],
    mut progress: impl FnMut(&str, u64),
) -> Result<Vec<ContactRow>, TrialError> {
    variants
        .iter()
        .map(|v| {
            let results = seeds
                .iter()
                .map(|&seed| {
                    progress(&v.name, seed);
                    let config = StudyConfig {
                        seed,
                        ..config.clone()
                    };
                    run_study(&v.scene, &config, |_, _| {})
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok(ContactRow::of(&v.name, &results))
        })
        .collect()
}

/// The contact rows as a markdown table, per algorithm (H, P, C).
pub fn contact_markdown(first_column: &str, rows: &[ContactRow]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| {first_column} | clamp episodes H / P / C | trials > {LONG_CONTACT_S:.0} s contact H / P / C | contact s per trial, tool still H / P / C | tool moving H / P / C | longest contact s H / P / C | robot s H / P / C |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    let ci = |i: &Interval| format!("{:.2} ± {:.2}", i.mean, i.half_width);
    let ci1 = |i: &Interval| format!("{:.1} ± {:.1}", i.mean, i.half_width);
    for r in rows {
        let incomplete = if r.incomplete_trials > 0 {
            format!(" ({} trials incomplete)", r.incomplete_trials)
        } else {
            String::new()
        };
        let three = |f: &dyn Fn(PolicyKind) -> String| PolicyKind::ALL.map(f).join(" / ");
        let _ = writeln!(
            out,
            "| {}{incomplete} | {} | {} | {} | {} | {} | {} |",
            r.variant,
            three(&|k| r.clamp_episodes.get(k).to_string()),
            three(&|k| r.long_contact_trials.get(k).to_string()),
            three(&|k| ci(r.contact_still_s.get(k))),
            three(&|k| ci(r.contact_moving_s.get(k))),
            three(&|k| format!("{:.1}", r.longest_contact_s.get(k))),
            three(&|k| ci1(r.robot_time_s.get(k))),
        );
    }
    out
}

/// The rows as a markdown table: collision %, robot time, idle time per algorithm (H, P, C).
pub fn markdown(first_column: &str, rows: &[Row]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| {first_column} | collision % H / P / C | robot s H / P / C | H ÷ C robot time | idle s H / P / C | hindsight clearest, least idle |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|");
    let yes = |b: bool| if b { "yes" } else { "**no**" };
    for r in rows {
        let c = &r.collision_time_pct;
        let t = &r.robot_time_s;
        let i = &r.idle_time_s;
        let (clear, idle) = r.hindsight_wins();
        let incomplete = if r.incomplete_trials > 0 {
            format!(" ({} trials incomplete)", r.incomplete_trials)
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "| {}{incomplete} | {:.2} / {:.2} / {:.2} | {:.1} / {:.1} / {:.1} | {:.3} | {:.2} / {:.2} / {:.2} | {}, {} |",
            r.variant,
            c.hindsight,
            c.predict_then_act,
            c.control,
            t.hindsight,
            t.predict_then_act,
            t.control,
            r.robot_time_ratio_hindsight_to_control,
            i.hindsight.mean,
            i.predict_then_act.mean,
            i.control.mean,
            yes(clear),
            yes(idle),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn the_shipped_paper_exact_scene_is_every_rule_off() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
        let shipped = Scene::load(&dir.join("paper-exact.toml")).unwrap();
        assert_eq!(shipped, paper_exact(&Scene::default()));
        // And each rule really changes the scene: none is a no-op.
        for rule in &RULES {
            let mut s = Scene::default();
            (rule.switch_off)(&mut s);
            assert_ne!(s, Scene::default(), "{}", rule.name);
        }
    }
}
