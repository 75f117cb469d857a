//! The within-subjects study of the paper (§IV-A, §IV-D), in simulation: every participant does one
//! trial with each algorithm, the order counterbalanced over the six permutations; the results are
//! summarised per algorithm and tested with a repeated-measures ANOVA and Bonferroni-corrected
//! paired t-tests, as the paper did.
//!
//! Determinism: participant `i`'s traits come from the stream `("participant", i)` of the seed and
//! each trial's randomness from `("trial", 3i + position)`, so results do not depend on how many
//! threads run them, and the same seed gives the same bytes.

use crate::human::Participant;
use crate::plot;
use crate::stats::{self, Anova, MeanSd, PairedT};
use crate::trial::{TrialError, TrialOutcome, TrialSetup, run_trial};
use hrc_core::metrics::{Metrics, TrialMetrics};
use hrc_core::policy::PolicyKind;
use hrc_core::rng::Rng;
use hrc_scene::Scene;
use serde::Serialize;
use std::fmt::Write as _;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

pub use hrc_core::design::ORDERS;

#[derive(Clone, Debug)]
pub struct StudyConfig {
    pub participants: usize,
    pub seed: u64,
    /// Worker threads (results do not depend on it).
    pub threads: usize,
}

/// One row of `trials.csv`.
#[derive(Clone, Debug, Serialize)]
pub struct TrialRow {
    pub participant: usize,
    pub algorithm: PolicyKind,
    /// 1-based position of the trial in the participant's sequence.
    pub order: usize,
    pub completed: bool,
    pub metrics: TrialMetrics,
    /// Simulated seconds.
    pub sim_time: f64,
    /// The population of each person at the table, `+`-joined.
    pub population: String,
    /// Simulated seconds the arm spent in a protective stop (speed and separation monitoring).
    pub protective_stop_s: f64,
    /// Tasks started before the scene's task precedence allowed them (none, unless something
    /// ignores the order).
    #[serde(skip_serializing_if = "is_zero")]
    pub precedence_violations: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

#[derive(Clone, Debug)]
pub struct StudyResult {
    pub participants: usize,
    pub seed: u64,
    /// The scene declares task precedence: the report counts its violations.
    pub precedence: bool,
    /// Sorted by participant, then order.
    pub rows: Vec<TrialRow>,
}

/// Run the study; `progress(done, total)` is called as participants finish (from worker threads).
pub fn run_study(
    scene: &Scene,
    config: &StudyConfig,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<StudyResult, TrialError> {
    run_study_with(scene, config, progress, |_, setup| run_trial(scene, setup))
}

/// Which trial of the study a [`run_study_with`] call runs.
#[derive(Clone, Debug)]
pub struct TrialInfo {
    /// 1-based.
    pub participant: usize,
    /// 1-based position in the participant's sequence.
    pub order: usize,
    /// The population of each person at the table, `+`-joined.
    pub population: String,
}

/// Run the study with `trial` running each trial (from worker threads): [`run_trial`], or a trial
/// whose messages are recorded.
pub fn run_study_with<E: From<TrialError> + Send>(
    scene: &Scene,
    config: &StudyConfig,
    progress: impl Fn(usize, usize) + Sync,
    trial: impl Fn(&TrialInfo, &TrialSetup) -> Result<TrialOutcome, E> + Sync,
) -> Result<StudyResult, E> {
    let n = config.participants;
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Result<Vec<TrialRow>, E>>> = Mutex::new(Vec::with_capacity(n));
    std::thread::scope(|s| {
        for _ in 0..config.threads.max(1).min(n.max(1)) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    let rows = run_participant(scene, config.seed, i, &trial);
                    results.lock().unwrap_or_else(|e| e.into_inner()).push(rows);
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1, n);
                }
            });
        }
    });
    let mut rows = Vec::with_capacity(3 * n);
    for r in results.into_inner().unwrap_or_else(|e| e.into_inner()) {
        rows.extend(r?);
    }
    rows.sort_by_key(|r| (r.participant, r.order));
    Ok(StudyResult {
        participants: n,
        seed: config.seed,
        precedence: !scene.precedence().is_empty(),
        rows,
    })
}

/// The participant's traits for this study.
pub fn participant(scene: &Scene, seed: u64, i: usize) -> Vec<Participant> {
    (0..scene.human.rest.len())
        .map(|h| {
            Participant::draw(
                i,
                &scene.human,
                &mut Rng::derive(seed, "participant", (i * 64 + h) as u64),
            )
        })
        .collect()
}

/// The study's trial of participant `i` (0-based) with `algorithm`: who, in which position of their
/// sequence, with which seed.
pub fn trial_setup(scene: &Scene, seed: u64, i: usize, algorithm: PolicyKind) -> TrialSetup {
    let order = ORDERS[i % ORDERS.len()];
    let pos = order.iter().position(|&k| k == algorithm).unwrap_or(0);
    TrialSetup {
        algorithm,
        participants: participant(scene, seed, i),
        trial_index: pos,
        seed: Rng::derive(seed, "trial", (3 * i + pos) as u64).next_u64(),
    }
}

fn run_participant<E>(
    scene: &Scene,
    seed: u64,
    i: usize,
    trial: impl Fn(&TrialInfo, &TrialSetup) -> Result<TrialOutcome, E>,
) -> Result<Vec<TrialRow>, E> {
    ORDERS[i % ORDERS.len()]
        .iter()
        .enumerate()
        .map(|(pos, &algorithm)| {
            let setup = trial_setup(scene, seed, i, algorithm);
            let info = TrialInfo {
                participant: i + 1,
                order: pos + 1,
                population: setup
                    .participants
                    .iter()
                    .map(|p| p.population.as_str())
                    .collect::<Vec<_>>()
                    .join("+"),
            };
            let out = trial(&info, &setup)?;
            Ok(TrialRow {
                participant: info.participant,
                algorithm,
                order: info.order,
                completed: out.completed,
                metrics: out.metrics,
                sim_time: out.sim_time,
                population: info.population,
                protective_stop_s: out.protective_stop_s,
                precedence_violations: out.precedence_violations,
            })
        })
        .collect()
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub participants: usize,
    pub seed: u64,
    pub algorithms: PerAlgorithm<Metrics<MeanSd>>,
}

#[derive(Clone, Debug, Serialize)]
pub struct PerAlgorithm<T> {
    pub hindsight: T,
    pub predict_then_act: T,
    pub control: T,
}

impl<T> PerAlgorithm<T> {
    pub fn get(&self, kind: PolicyKind) -> &T {
        match kind {
            PolicyKind::Hindsight => &self.hindsight,
            PolicyKind::PredictThenAct => &self.predict_then_act,
            PolicyKind::Control => &self.control,
        }
    }
    pub fn from_fn(mut f: impl FnMut(PolicyKind) -> T) -> Self {
        Self {
            hindsight: f(PolicyKind::Hindsight),
            predict_then_act: f(PolicyKind::PredictThenAct),
            control: f(PolicyKind::Control),
        }
    }
}

/// The tests on one metric.
#[derive(Clone, Debug, Serialize)]
pub struct MetricTests {
    pub metric: &'static str,
    /// `null` when the metric does not vary (e.g. zero collisions everywhere).
    pub anova: Option<Anova>,
    /// Hindsight vs predict-then-act, hindsight vs control, predict-then-act vs control.
    pub pairwise: Vec<Pairwise>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Pairwise {
    pub a: PolicyKind,
    pub b: PolicyKind,
    pub test: Option<PairedT>,
}

/// `stats.json`: the tests, and the headline ratio.
#[derive(Clone, Debug, Serialize)]
pub struct Analysis {
    pub test: &'static str,
    pub participants: usize,
    pub seed: u64,
    pub incomplete_trials: usize,
    pub robot_time_ratio_hindsight_to_control: f64,
    pub paper_robot_time_ratio_hindsight_to_control: f64,
    pub metrics: Vec<MetricTests>,
}

/// The paper's means (SD) from §IV-E, where the text gives them.
pub fn paper_value(kind: PolicyKind, metric: &str) -> Option<MeanSd> {
    use PolicyKind::*;
    let v = |mean, sd| Some(MeanSd { mean, sd });
    match (metric, kind) {
        ("collision_time_pct", Hindsight) => v(0.0, 0.0),
        ("collision_time_pct", PredictThenAct) => v(0.44, 0.7),
        ("robot_time_s", Hindsight) => v(64.6, 5.3),
        ("robot_time_s", PredictThenAct) => v(56.7, 6.0),
        ("robot_time_s", Control) => v(46.4, 3.5),
        ("total_time_s", Hindsight) => v(65.9, 6.3),
        ("total_time_s", PredictThenAct) => v(60.6, 7.1),
        ("total_time_s", Control) => v(58.6, 14.1),
        ("idle_time_s", Hindsight) => v(0.46, 0.93),
        ("idle_time_s", Control) => v(1.62, 2.1),
        ("idle_pct", Hindsight) => v(0.9, 1.9),
        ("idle_pct", Control) => v(2.8, 3.6),
        _ => None,
    }
}

impl StudyResult {
    /// One metric's values for one algorithm, by participant.
    pub fn values(&self, kind: PolicyKind, metric: usize) -> Vec<f64> {
        self.rows
            .iter()
            .filter(|r| r.algorithm == kind)
            .map(|r| r.metrics.into_array()[metric])
            .collect()
    }

    pub fn summary(&self) -> Summary {
        Summary {
            participants: self.participants,
            seed: self.seed,
            algorithms: PerAlgorithm::from_fn(|k| {
                Metrics::from_fn(|m| stats::mean_sd(&self.values(k, m)))
            }),
        }
    }

    pub fn analysis(&self) -> Analysis {
        let pairs = [
            (PolicyKind::Hindsight, PolicyKind::PredictThenAct),
            (PolicyKind::Hindsight, PolicyKind::Control),
            (PolicyKind::PredictThenAct, PolicyKind::Control),
        ];
        let metrics = TrialMetrics::NAMES
            .iter()
            .enumerate()
            .map(|(m, &metric)| {
                let data: Vec<Vec<f64>> =
                    PolicyKind::ALL.iter().map(|&k| self.values(k, m)).collect();
                MetricTests {
                    metric,
                    anova: stats::rm_anova(&data),
                    pairwise: pairs
                        .iter()
                        .map(|&(a, b)| Pairwise {
                            a,
                            b,
                            test: stats::paired_t(
                                &self.values(a, m),
                                &self.values(b, m),
                                pairs.len(),
                            ),
                        })
                        .collect(),
                }
            })
            .collect();
        let robot = TrialMetrics::NAMES
            .iter()
            .position(|&n| n == "robot_time_s")
            .unwrap_or(3);
        let mean = |k| stats::mean_sd(&self.values(k, robot)).mean;
        Analysis {
            test: "one-way repeated-measures ANOVA (algorithm, 3 levels); post hoc paired two-sided t-tests, Bonferroni-corrected for 3 comparisons",
            participants: self.participants,
            seed: self.seed,
            incomplete_trials: self.rows.iter().filter(|r| !r.completed).count(),
            robot_time_ratio_hindsight_to_control: mean(PolicyKind::Hindsight)
                / mean(PolicyKind::Control),
            paper_robot_time_ratio_hindsight_to_control: 64.6 / 46.4,
            metrics,
        }
    }

    /// `trials.csv`: one row per trial.
    pub fn trials_csv(&self) -> String {
        let mut out = String::from("participant,population,algorithm,order,completed");
        for name in TrialMetrics::NAMES {
            out.push(',');
            out.push_str(name);
        }
        out.push_str(",protective_stop_s\n");
        for r in &self.rows {
            let _ = write!(
                out,
                "{},{},{},{},{}",
                r.participant, r.population, r.algorithm, r.order, r.completed
            );
            for v in r.metrics.into_array() {
                let _ = write!(out, ",{v:.6}");
            }
            let _ = writeln!(out, ",{:.3}", r.protective_stop_s);
        }
        out
    }

    /// The table for people: our mean (SD) per algorithm beside the paper's, then the tests.
    pub fn table(&self) -> String {
        let summary = self.summary();
        let analysis = self.analysis();
        let cell = |m: Option<MeanSd>| match m {
            Some(MeanSd { mean, sd }) => format!("{mean:.2} ({sd:.2})"),
            None => "—".to_owned(),
        };
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{} participants, seed {}: mean (SD); the paper's values where its text gives them\n",
            self.participants, self.seed
        );
        let _ = writeln!(
            out,
            "{:<20} {:>15} {:>17} {:>15} │ {:>15} {:>17} {:>15}",
            "metric",
            "hindsight",
            "predict_then_act",
            "control",
            "paper hindsight",
            "paper p-then-act",
            "paper control"
        );
        for (m, name) in TrialMetrics::NAMES.iter().enumerate() {
            let ours =
                PolicyKind::ALL.map(|k| cell(Some(summary.algorithms.get(k).into_array()[m])));
            let paper = PolicyKind::ALL.map(|k| cell(paper_value(k, name)));
            let _ = writeln!(
                out,
                "{name:<20} {:>15} {:>17} {:>15} │ {:>15} {:>17} {:>15}",
                ours[0], ours[1], ours[2], paper[0], paper[1], paper[2]
            );
        }
        let _ = writeln!(out, "\nTests: {}.", analysis.test);
        let _ = writeln!(
            out,
            "{:<20} {:>18} {:>9} │ {:>16} {:>16} {:>16}",
            "metric", "F", "p", "hind vs p-t-a", "hind vs control", "p-t-a vs control"
        );
        let p = |x: f64| {
            if x < 0.001 {
                "<0.001".to_owned()
            } else {
                format!("{x:.3}")
            }
        };
        for t in &analysis.metrics {
            let (f, pv) = match t.anova {
                Some(a) => (
                    format!("F({:.0},{:.0}) = {:.2}", a.df_conditions, a.df_error, a.f),
                    p(a.p),
                ),
                None => ("no variance".to_owned(), "—".to_owned()),
            };
            let pw: Vec<String> = t
                .pairwise
                .iter()
                .map(|pw| pw.test.map_or("—".to_owned(), |t| p(t.p_bonferroni)))
                .collect();
            let _ = writeln!(
                out,
                "{:<20} {f:>18} {pv:>9} │ {:>16} {:>16} {:>16}",
                t.metric, pw[0], pw[1], pw[2]
            );
        }
        let _ = writeln!(
            out,
            "\nEffect sizes: Cohen's d_z of the paired differences (first minus second), 95 % CI."
        );
        let _ = writeln!(
            out,
            "{:<20} {:>22} {:>22} {:>22}",
            "metric", "hind − p-t-a", "hind − control", "p-t-a − control"
        );
        for t in &analysis.metrics {
            let d: Vec<String> = t
                .pairwise
                .iter()
                .map(|pw| {
                    pw.test.map_or("—".to_owned(), |t| {
                        format!(
                            "{:+.2} [{:+.2}, {:+.2}]",
                            t.d_z, t.d_z_ci95[0], t.d_z_ci95[1]
                        )
                    })
                })
                .collect();
            let _ = writeln!(
                out,
                "{:<20} {:>22} {:>22} {:>22}",
                t.metric, d[0], d[1], d[2]
            );
        }
        let protective: f64 = self.rows.iter().map(|r| r.protective_stop_s).sum();
        let _ = writeln!(
            out,
            "\nRobot time, hindsight / control: {:.3} (paper: {:.3}). Incomplete trials: {}. \
             Protective stops: {protective:.1} s in all.",
            analysis.robot_time_ratio_hindsight_to_control,
            analysis.paper_robot_time_ratio_hindsight_to_control,
            analysis.incomplete_trials
        );
        if self.precedence {
            let per: Vec<String> = PolicyKind::ALL
                .iter()
                .map(|&k| {
                    let n: usize = self
                        .rows
                        .iter()
                        .filter(|r| r.algorithm == k)
                        .map(|r| r.precedence_violations)
                        .sum();
                    format!("{} {n}", k.name())
                })
                .collect();
            let all: usize = self.rows.iter().map(|r| r.precedence_violations).sum();
            let _ = writeln!(
                out,
                "Precedence violations: {all} in {} trials ({}).",
                self.rows.len(),
                per.join(", ")
            );
        }
        out
    }

    /// The figures, as (file name, SVG).
    pub fn figures(&self) -> Vec<(&'static str, String)> {
        let summary = self.summary();
        let panel = |metric: &'static str, title: &'static str, unit: &'static str| {
            let m = TrialMetrics::NAMES
                .iter()
                .position(|&n| n == metric)
                .unwrap_or(0);
            plot::Panel {
                title,
                unit,
                bars: PolicyKind::ALL
                    .iter()
                    .map(|&k| plot::Bar {
                        label: k.name(),
                        value: summary.algorithms.get(k).into_array()[m],
                        paper: paper_value(k, metric),
                    })
                    .collect(),
            }
        };
        vec![
            (
                "fig5_distance.svg",
                plot::figure(
                    "Distance metrics (cf. paper Fig. 5)",
                    &[
                        panel("min_distance_m", "Minimum hand-tool distance", "m"),
                        panel("collision_time_pct", "Time in collision (< 8 cm)", "%"),
                        panel("arm_min_distance_m", "Minimum hand-arm distance", "m"),
                    ],
                ),
            ),
            (
                "fig6_durations.svg",
                plot::figure(
                    "Duration metrics (cf. paper Fig. 6)",
                    &[
                        panel("human_time_s", "Human task time", "s"),
                        panel("robot_time_s", "Robot task time", "s"),
                        panel("total_time_s", "Total time", "s"),
                    ],
                ),
            ),
            (
                "fig7_idle.svg",
                plot::figure(
                    "Idle time metrics (cf. paper Fig. 7)",
                    &[
                        panel("idle_time_s", "Human idle time", "s"),
                        panel("idle_pct", "Idle, % of human time", "%"),
                    ],
                ),
            ),
        ]
    }
}

/// One mean across repeated studies: its mean, SD, and range over the seeds.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub sd: f64,
    pub min: f64,
    pub max: f64,
}

/// `seeds.json`: the study repeated over seeds, the spread of each algorithm's mean across them.
#[derive(Clone, Debug, Serialize)]
pub struct SeedSpread {
    pub participants: usize,
    pub seeds: Vec<u64>,
    pub algorithms: PerAlgorithm<Metrics<Spread>>,
}

impl SeedSpread {
    pub fn of(results: &[StudyResult]) -> Self {
        let means: Vec<Summary> = results.iter().map(StudyResult::summary).collect();
        let spread = |k: PolicyKind, m: usize| {
            let v: Vec<f64> = means
                .iter()
                .map(|s| s.algorithms.get(k).into_array()[m].mean)
                .collect();
            let MeanSd { mean, sd } = stats::mean_sd(&v);
            Spread {
                mean,
                sd,
                min: v.iter().copied().fold(f64::INFINITY, f64::min),
                max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            }
        };
        Self {
            participants: results.first().map_or(0, |r| r.participants),
            seeds: results.iter().map(|r| r.seed).collect(),
            algorithms: PerAlgorithm::from_fn(|k| Metrics::from_fn(|m| spread(k, m))),
        }
    }

    /// Per metric and algorithm: the mean of the per-seed means, their SD, and their range.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "\nAcross {} seeds ({} participants each): mean of the per-seed means, (SD), [min, max]",
            self.seeds.len(),
            self.participants
        );
        let _ = writeln!(
            out,
            "{:<20} {:>28} {:>28} {:>28}",
            "metric", "hindsight", "predict_then_act", "control"
        );
        for (m, name) in TrialMetrics::NAMES.iter().enumerate() {
            let cells = PolicyKind::ALL.map(|k| {
                let s = self.algorithms.get(k).into_array()[m];
                format!("{:.2} ({:.2}) [{:.2}, {:.2}]", s.mean, s.sd, s.min, s.max)
            });
            let _ = writeln!(
                out,
                "{name:<20} {:>28} {:>28} {:>28}",
                cells[0], cells[1], cells[2]
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_bytes_whatever_the_thread_count() {
        let scene = Scene::default();
        let one = run_study(
            &scene,
            &StudyConfig {
                participants: 4,
                seed: 9,
                threads: 1,
            },
            |_, _| {},
        )
        .unwrap();
        let two = run_study(
            &scene,
            &StudyConfig {
                participants: 4,
                seed: 9,
                threads: 3,
            },
            |_, _| {},
        )
        .unwrap();
        assert_eq!(one.trials_csv(), two.trials_csv());
        let a = serde_json::to_string(&one.summary()).unwrap();
        assert_eq!(a, serde_json::to_string(&two.summary()).unwrap());
        let other = run_study(
            &scene,
            &StudyConfig {
                participants: 4,
                seed: 10,
                threads: 2,
            },
            |_, _| {},
        )
        .unwrap();
        assert_ne!(one.trials_csv(), other.trials_csv());
        assert_eq!(one.rows.len(), 12);
        assert!(one.table().contains("hindsight"));
    }
}
