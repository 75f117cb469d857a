//! Studies side by side: the ablation of every rule beyond the paper, and the same cell with other
//! people or another tracker. Each variant is a whole study at the same seeds (same participants),
//! so the rows differ only by what the variant changes, and each row is reported across its seeds.

use crate::stats::{self, Interval};
use crate::study::{PerAlgorithm, Seeds, StudyConfig, StudyResult};
use crate::trial::TrialError;
use hrc_core::metrics::Metric;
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
pub const RULES: [Rule; 14] = [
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
        name: "release from a lost person",
        off: "robot.driver.ssm.release_lost = false",
        switch_off: |s| s.robot.driver.ssm.release_lost = false,
    },
    Rule {
        name: "occluded hands kept",
        off: "robot.driver.ssm.keep_occluded = false",
        switch_off: |s| s.robot.driver.ssm.keep_occluded = false,
    },
    Rule {
        name: "a lost person never forgotten",
        off: "robot.driver.ssm.forget_after = 10",
        switch_off: |s| s.robot.driver.ssm.forget_after = Some(10.0),
    },
    Rule {
        name: "ISO/TS 15066's hand speed, 1.6 m/s",
        off: "robot.driver.ssm.human_speed = 0.5",
        switch_off: |s| s.robot.driver.ssm.human_speed = 0.5,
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

/// In how many seeds hindsight's mean was strictly the lowest of the three, and in how many it
/// tied for the lowest: a tie is not a win.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Wins {
    pub wins: usize,
    pub ties: usize,
}

impl Wins {
    fn count(seeds: impl Iterator<Item = [f64; 3]>) -> Self {
        let mut w = Self::default();
        for [h, p, c] in seeds {
            let best = p.min(c);
            if h < best {
                w.wins += 1;
            } else if h == best {
                w.ties += 1;
            }
        }
        w
    }

    fn text(self) -> String {
        match self.ties {
            0 => self.wins.to_string(),
            t => format!("{} ({t} tied)", self.wins),
        }
    }
}

/// One variant's study over its seeds, as the comparison tables give it.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub variant: String,
    pub seeds: Vec<u64>,
    /// Collision time, % (hand within 8 cm of the tool): the mean over seeds of each seed's mean,
    /// with its 95 % interval across seeds; so are the others.
    pub collision_time_pct: PerAlgorithm<Interval>,
    /// Robot time, s.
    pub robot_time_s: PerAlgorithm<Interval>,
    /// Hindsight's mean robot time over control's, each seed's.
    pub robot_time_ratio_hindsight_to_control: Interval,
    /// Human idle time, s.
    pub idle_time_s: PerAlgorithm<Interval>,
    /// Trials with any collision time, % of every seed's trials.
    pub trials_with_collision_pct: PerAlgorithm<f64>,
    /// Seeds where hindsight had the least collision time, and the least idle time.
    pub hindsight_clearest: Wins,
    pub hindsight_least_idle: Wins,
    /// Seeds whose test across the three algorithms reached p < 0.05 (the Friedman test on
    /// collision and idle time, the Greenhouse–Geisser-corrected ANOVA on robot time).
    pub significant_collision: usize,
    pub significant_robot_time: usize,
    pub significant_idle: usize,
    pub incomplete_trials: usize,
}

impl Row {
    pub fn of(variant: &str, study: &Seeds) -> Self {
        let (collision, robot, idle) = (
            Metric::CollisionTimePct,
            Metric::RobotTimeS,
            Metric::IdleTimeS,
        );
        let across = |m| PerAlgorithm::from_fn(|k| stats::interval(&study.seed_means(k, m)));
        let analysis = study.analysis();
        let significant = |m: Metric| analysis.significance[m.index()].omnibus;
        let wins = |m: Metric| {
            let means = PolicyKind::ALL.map(|k| study.seed_means(k, m));
            Wins::count((0..study.results.len()).map(|s| means.each_ref().map(|v| v[s])))
        };
        Self {
            variant: variant.to_owned(),
            seeds: study.seeds(),
            collision_time_pct: across(collision),
            robot_time_s: across(robot),
            robot_time_ratio_hindsight_to_control: analysis.robot_time_ratio_hindsight_to_control,
            idle_time_s: across(idle),
            trials_with_collision_pct: PerAlgorithm::from_fn(|k| {
                let v: Vec<f64> = study
                    .results
                    .iter()
                    .flat_map(|r| r.values(k, collision))
                    .collect();
                100.0 * v.iter().filter(|&&x| x > 0.0).count() as f64 / v.len().max(1) as f64
            }),
            hindsight_clearest: wins(collision),
            hindsight_least_idle: wins(idle),
            significant_collision: significant(collision),
            significant_robot_time: significant(robot),
            significant_idle: significant(idle),
            incomplete_trials: incomplete(&study.results),
        }
    }
}

/// Trials of every seed that did not complete.
fn incomplete(results: &[StudyResult]) -> usize {
    results
        .iter()
        .flat_map(|r| &r.rows)
        .filter(|r| !r.completed)
        .count()
}

/// Run the study on every variant at each of `seeds`: each variant's row and its contact row.
pub fn compare(
    variants: &[Variant],
    config: &StudyConfig,
    seeds: &[u64],
    mut progress: impl FnMut(&str, u64),
) -> Result<Vec<(Row, ContactRow)>, TrialError> {
    variants
        .iter()
        .map(|v| {
            let study = Seeds::run(&v.scene, config, seeds, |seed| progress(&v.name, seed))?;
            Ok((Row::of(&v.name, &study), ContactRow::of(&v.name, &study)))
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
    /// Trials with any contact (a hand within the collision distance of the tool) at all.
    pub contact_trials: PerAlgorithm<usize>,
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
    pub fn of(variant: &str, study: &Seeds) -> Self {
        let results = &study.results;
        let per_seed = |k, m| study.seed_means(k, m);
        let every = |k, m| -> Vec<f64> { results.iter().flat_map(|r| r.values(k, m)).collect() };
        let (clamps, contact, longest) = (
            Metric::ClampEpisodes,
            Metric::ContactS,
            Metric::LongestContactS,
        );
        Self {
            variant: variant.to_owned(),
            seeds: study.seeds(),
            trials: results.iter().map(|r| r.participants).sum(),
            clamp_episodes: PerAlgorithm::from_fn(|k| {
                every(k, clamps).iter().sum::<f64>() as usize
            }),
            contact_trials: PerAlgorithm::from_fn(|k| {
                every(k, contact).iter().filter(|&&s| s > 0.0).count()
            }),
            long_contact_trials: PerAlgorithm::from_fn(|k| {
                every(k, contact)
                    .iter()
                    .filter(|&&s| s > LONG_CONTACT_S)
                    .count()
            }),
            contact_still_s: PerAlgorithm::from_fn(|k| {
                stats::interval(&per_seed(k, Metric::ContactStillS))
            }),
            contact_moving_s: PerAlgorithm::from_fn(|k| {
                stats::interval(&per_seed(k, Metric::ContactMovingS))
            }),
            longest_contact_s: PerAlgorithm::from_fn(|k| {
                every(k, longest).into_iter().fold(0.0, f64::max)
            }),
            robot_time_s: PerAlgorithm::from_fn(|k| {
                stats::interval(&per_seed(k, Metric::RobotTimeS))
            }),
            incomplete_trials: incomplete(results),
        }
    }
}

/// The contact rows as a markdown table, per algorithm (H, P, C).
pub fn contact_markdown(first_column: &str, rows: &[ContactRow]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| {first_column} | clamp episodes H / P / C | trials with contact H / P / C | trials > {LONG_CONTACT_S:.0} s contact H / P / C | contact s per trial, tool still H / P / C | tool moving H / P / C | longest contact s H / P / C | robot s H / P / C |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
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
            "| {}{incomplete} | {} | {} | {} | {} | {} | {} | {} |",
            r.variant,
            three(&|k| r.clamp_episodes.get(k).to_string()),
            three(&|k| r.contact_trials.get(k).to_string()),
            three(&|k| r.long_contact_trials.get(k).to_string()),
            three(&|k| ci(r.contact_still_s.get(k))),
            three(&|k| ci(r.contact_moving_s.get(k))),
            three(&|k| format!("{:.1}", r.longest_contact_s.get(k))),
            three(&|k| ci1(r.robot_time_s.get(k))),
        );
    }
    out
}

/// The rows as a markdown table: collision %, robot time, idle time per algorithm (H, P, C) with
/// their intervals across seeds, in how many seeds hindsight was best, and in how many the test
/// across the algorithms was significant.
pub fn markdown(first_column: &str, rows: &[Row]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| {first_column} | collision % H / P / C | robot s H / P / C | H ÷ C robot time | idle s H / P / C | seeds hindsight clearest, least idle | seeds p < 0.05: collision, robot, idle |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    let three = |x: &PerAlgorithm<Interval>, digits: usize| {
        PolicyKind::ALL
            .map(|k| {
                let i = x.get(k);
                format!("{:.digits$} ± {:.digits$}", i.mean, i.half_width)
            })
            .join(" / ")
    };
    for r in rows {
        let incomplete = if r.incomplete_trials > 0 {
            format!(" ({} trials incomplete)", r.incomplete_trials)
        } else {
            String::new()
        };
        let ratio = &r.robot_time_ratio_hindsight_to_control;
        let _ = writeln!(
            out,
            "| {}{incomplete} | {} | {} | {:.3} ± {:.3} | {} | {}, {} of {} | {} / {} / {} |",
            r.variant,
            three(&r.collision_time_pct, 2),
            three(&r.robot_time_s, 1),
            ratio.mean,
            ratio.half_width,
            three(&r.idle_time_s, 2),
            r.hindsight_clearest.text(),
            r.hindsight_least_idle.text(),
            r.seeds.len(),
            r.significant_collision,
            r.significant_robot_time,
            r.significant_idle,
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn a_tie_is_not_a_win() {
        let none = Wins::count([[0.0, 0.0, 0.0]].into_iter());
        assert_eq!(none, Wins { wins: 0, ties: 1 });
        assert_eq!(none.text(), "0 (1 tied)");
        let seeds = [[0.1, 0.2, 0.3], [0.2, 0.1, 0.3], [0.1, 0.1, 0.3]];
        assert_eq!(Wins::count(seeds.into_iter()), Wins { wins: 1, ties: 1 });
        assert_eq!(Wins { wins: 3, ties: 0 }.text(), "3");
    }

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
