//! The within-subjects study of the paper (§IV-A, §IV-D), in simulation: every participant does one
//! trial with each algorithm, the order counterbalanced over the six permutations; the results are
//! summarised per algorithm and tested as the data allow: a repeated-measures ANOVA (the paper's
//! test) with the Greenhouse–Geisser correction and Bonferroni-corrected paired t-tests for the
//! continuous measures, the Friedman test and Wilcoxon's signed-rank test for those that are mostly
//! zero ([`RANKED`]), and Cochran's Q for whether a trial had any collision at all. A study is
//! repeated over seeds ([`Seeds`]) and reported across them, since one seed of simulated people is
//! one sample of a population.
//!
//! Determinism: participant `i`'s traits come from the stream `("participant", i)` of the seed and
//! each trial's randomness from `("trial", 3i + position)`, so results do not depend on how many
//! threads run them, and the same seed gives the same bytes.

use crate::plot;
use crate::stats::rank::{self, CochranQ, Friedman, Wilcoxon};
use crate::stats::{self, Anova, Interval, MeanSd, PairedT};
use crate::trial::{TrialError, TrialOutcome, run_trial};
use hrc_core::metrics::{Metric, Metrics, TrialMetrics};
use hrc_core::policy::PolicyKind;
use hrc_scene::Scene;
use hrc_world::cast::{TrialSetup, trial_setup};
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

/// One algorithm's measures in one seed's study: mean and SD across participants.
pub type SeedSummary = PerAlgorithm<Metrics<MeanSd>>;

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

/// Measures that are mostly zero with a long tail, or counts against a ceiling: an ANOVA's normal
/// errors do not hold for them, so their omnibus test is Friedman's and their pairs Wilcoxon's.
pub const RANKED: [Metric; 9] = [
    Metric::CollisionTimePct,
    Metric::IdleTimeS,
    Metric::IdlePct,
    Metric::BoxesCompleted,
    Metric::ContactS,
    Metric::ContactStillS,
    Metric::ContactMovingS,
    Metric::LongestContactS,
    Metric::ClampEpisodes,
];

/// Which test a measure is read by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Primary {
    /// The repeated-measures ANOVA's Greenhouse–Geisser p; paired t-tests for the pairs.
    RmAnova,
    /// The Friedman test; Wilcoxon's signed-rank test for the pairs.
    Friedman,
}

impl Primary {
    pub fn of(metric: Metric) -> Self {
        if RANKED.contains(&metric) {
            Self::Friedman
        } else {
            Self::RmAnova
        }
    }
}

/// The tests on one metric.
#[derive(Clone, Debug, Serialize)]
pub struct MetricTests {
    pub metric: Metric,
    /// The test to read: `friedman` for the measures in [`RANKED`], `rm_anova` for the others.
    pub primary: Primary,
    /// `null` when the metric does not vary (e.g. zero collisions everywhere).
    pub anova: Option<Anova>,
    pub friedman: Option<Friedman>,
    /// Hindsight vs predict-then-act, hindsight vs control, predict-then-act vs control.
    pub pairwise: Vec<Pairwise>,
}

impl MetricTests {
    /// The primary test's p (the ANOVA's with the Greenhouse–Geisser correction), `None` when
    /// nothing varies.
    pub fn p(&self) -> Option<f64> {
        match self.primary {
            Primary::RmAnova => self.anova.map(|a| a.p_gg),
            Primary::Friedman => self.friedman.map(|f| f.p),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Pairwise {
    pub a: PolicyKind,
    pub b: PolicyKind,
    /// `mean(a) − mean(b)`.
    pub mean_difference: f64,
    pub test: Option<PairedT>,
    pub wilcoxon: Option<Wilcoxon>,
}

impl Pairwise {
    /// Whether `a` tends lower than `b` by the metric's primary pairwise test: the sign of the mean
    /// difference for the t-test, the signed ranks for Wilcoxon's (on mostly-zero data the mean
    /// and the ranks can disagree). `None` when untestable.
    pub fn a_lower(&self, primary: Primary) -> Option<bool> {
        match primary {
            Primary::RmAnova => self.test.map(|t| t.mean_difference < 0.0),
            Primary::Friedman => self.wilcoxon.map(|w| w.a_lower()),
        }
    }

    /// The Bonferroni-corrected p of the metric's primary pairwise test.
    pub fn p(&self, primary: Primary) -> Option<f64> {
        match primary {
            Primary::RmAnova => self.test.map(|t| t.p_bonferroni),
            Primary::Friedman => self.wilcoxon.map(|w| w.p_bonferroni),
        }
    }
}

/// The three pairs the post hoc tests compare.
pub const PAIRS: [(PolicyKind, PolicyKind); 3] = [
    (PolicyKind::Hindsight, PolicyKind::PredictThenAct),
    (PolicyKind::Hindsight, PolicyKind::Control),
    (PolicyKind::PredictThenAct, PolicyKind::Control),
];

/// The significance level of every test.
pub const ALPHA: f64 = 0.05;

/// One seed's tests, and the headline ratio.
#[derive(Clone, Debug, Serialize)]
pub struct Analysis {
    pub test: &'static str,
    pub participants: usize,
    pub seed: u64,
    pub incomplete_trials: usize,
    pub robot_time_ratio_hindsight_to_control: f64,
    pub paper_robot_time_ratio_hindsight_to_control: f64,
    /// Trials with any collision time at all, per algorithm.
    pub any_collision_trials: PerAlgorithm<usize>,
    /// Cochran's Q on whether each trial had any collision; `null` when no participant differs
    /// between algorithms.
    pub any_collision: Option<CochranQ>,
    pub metrics: Vec<MetricTests>,
}

/// What the tests are, in words.
pub const TESTS: &str = "RM-ANOVA (algorithm, 3 levels) with the Greenhouse–Geisser correction and post hoc paired two-sided t-tests for the continuous measures; the Friedman test and post hoc Wilcoxon signed-rank tests for the measures that are mostly zero; post hoc p Bonferroni-corrected for 3 comparisons and intervals adjusted to match (98.3 %); Cochran's Q on any collision per trial";

/// The paper's means (SD) from §IV-E, where the text gives them.
pub fn paper_value(kind: PolicyKind, metric: Metric) -> Option<MeanSd> {
    use PolicyKind::*;
    let v = |mean, sd| Some(MeanSd { mean, sd });
    match (metric, kind) {
        (Metric::CollisionTimePct, Hindsight) => v(0.0, 0.0),
        (Metric::CollisionTimePct, PredictThenAct) => v(0.44, 0.7),
        (Metric::RobotTimeS, Hindsight) => v(64.6, 5.3),
        (Metric::RobotTimeS, PredictThenAct) => v(56.7, 6.0),
        (Metric::RobotTimeS, Control) => v(46.4, 3.5),
        (Metric::TotalTimeS, Hindsight) => v(65.9, 6.3),
        (Metric::TotalTimeS, PredictThenAct) => v(60.6, 7.1),
        (Metric::TotalTimeS, Control) => v(58.6, 14.1),
        (Metric::IdleTimeS, Hindsight) => v(0.46, 0.93),
        (Metric::IdleTimeS, Control) => v(1.62, 2.1),
        (Metric::IdlePct, Hindsight) => v(0.9, 1.9),
        (Metric::IdlePct, Control) => v(2.8, 3.6),
        _ => None,
    }
}

/// `mean (SD)`, or a dash for none.
fn mean_sd_cell(m: Option<MeanSd>) -> String {
    match m {
        Some(MeanSd { mean, sd }) => format!("{mean:.2} ({sd:.2})"),
        None => "—".to_owned(),
    }
}

/// The measures' rows: `ours(algorithm, metric)` in columns `width` wide, then the paper's mean (SD).
fn measures_table(
    out: &mut String,
    width: [usize; 3],
    ours: impl Fn(PolicyKind, Metric) -> String,
) {
    let [a, b, c] = width;
    let _ = writeln!(
        out,
        "{:<20} {:>a$} {:>b$} {:>c$} │ {:>15} {:>17} {:>15}",
        "metric",
        "hindsight",
        "predict_then_act",
        "control",
        "paper hindsight",
        "paper p-then-act",
        "paper control"
    );
    for name in Metric::ALL {
        let o = PolicyKind::ALL.map(|k| ours(k, name));
        let paper = PolicyKind::ALL.map(|k| mean_sd_cell(paper_value(k, name)));
        let _ = writeln!(
            out,
            "{name:<20} {:>a$} {:>b$} {:>c$} │ {:>15} {:>17} {:>15}",
            o[0], o[1], o[2], paper[0], paper[1], paper[2]
        );
    }
}

fn p_text(x: f64) -> String {
    if x < 0.001 {
        "<0.001".to_owned()
    } else {
        format!("{x:.3}")
    }
}

impl StudyResult {
    /// One metric's values for one algorithm, by participant.
    pub fn values(&self, kind: PolicyKind, metric: Metric) -> Vec<f64> {
        self.rows
            .iter()
            .filter(|r| r.algorithm == kind)
            .map(|r| *r.metrics.get(metric))
            .collect()
    }

    pub fn summary(&self) -> SeedSummary {
        PerAlgorithm::from_fn(|k| Metrics::from_fn(|m| stats::mean_sd(&self.values(k, m))))
    }

    pub fn analysis(&self) -> Analysis {
        let metrics = Metric::ALL
            .into_iter()
            .map(|m| {
                let data: Vec<Vec<f64>> =
                    PolicyKind::ALL.iter().map(|&k| self.values(k, m)).collect();
                let mean = |k| stats::mean_sd(&self.values(k, m)).mean;
                MetricTests {
                    metric: m,
                    primary: Primary::of(m),
                    anova: stats::rm_anova(&data),
                    friedman: rank::friedman(&data),
                    pairwise: PAIRS
                        .iter()
                        .map(|&(a, b)| {
                            let (x, y) = (self.values(a, m), self.values(b, m));
                            Pairwise {
                                a,
                                b,
                                mean_difference: mean(a) - mean(b),
                                test: stats::paired_t(&x, &y, PAIRS.len()),
                                wilcoxon: rank::wilcoxon(&x, &y, PAIRS.len()),
                            }
                        })
                        .collect(),
                }
            })
            .collect();
        let robot = Metric::RobotTimeS;
        let mean = |k| stats::mean_sd(&self.values(k, robot)).mean;
        let collided = |k| -> Vec<bool> {
            self.values(k, Metric::CollisionTimePct)
                .iter()
                .map(|&c| c > 0.0)
                .collect()
        };
        Analysis {
            test: TESTS,
            participants: self.participants,
            seed: self.seed,
            incomplete_trials: self.rows.iter().filter(|r| !r.completed).count(),
            robot_time_ratio_hindsight_to_control: mean(PolicyKind::Hindsight)
                / mean(PolicyKind::Control),
            paper_robot_time_ratio_hindsight_to_control: 64.6 / 46.4,
            any_collision_trials: PerAlgorithm::from_fn(|k| {
                collided(k).iter().filter(|&&c| c).count()
            }),
            any_collision: rank::cochran_q(&PolicyKind::ALL.map(collided)),
            metrics,
        }
    }

    /// The rows of `trials.csv`, without its header.
    fn csv_rows(&self, out: &mut String) {
        for r in &self.rows {
            let _ = write!(
                out,
                "{},{},{},{},{},{}",
                self.seed, r.participant, r.population, r.algorithm, r.order, r.completed
            );
            for v in r.metrics.into_array() {
                let _ = write!(out, ",{v:.6}");
            }
            let _ = writeln!(out, ",{:.3}", r.protective_stop_s);
        }
    }

    /// How many participants had each order, in [`ORDERS`]' order.
    pub fn order_counts(&self) -> [usize; 6] {
        let mut counts = [0; 6];
        // The rows are sorted by participant, then order: three to a participant.
        for trio in self.rows.chunks_exact(3) {
            let order = [trio[0].algorithm, trio[1].algorithm, trio[2].algorithm];
            if let Some(i) = ORDERS.iter().position(|o| *o == order) {
                counts[i] += 1;
            }
        }
        counts
    }

    /// The one-seed table for people: our mean (SD) per algorithm beside the paper's, then the
    /// tests.
    fn table(&self) -> String {
        let summary = self.summary();
        let analysis = self.analysis();
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{} participants, seed {}: mean (SD); the paper's values where its text gives them\n",
            self.participants, self.seed
        );
        measures_table(&mut out, [15, 17, 15], |k, m| {
            mean_sd_cell(Some(*summary.get(k).get(m)))
        });
        let _ = writeln!(
            out,
            "\nTests: {TESTS}. * marks the measures tested on ranks."
        );
        let _ = writeln!(
            out,
            "{:<21} {:>28} {:>9} │ {:>16} {:>16} {:>16}",
            "metric", "test", "p", "hind vs p-t-a", "hind vs control", "p-t-a vs control"
        );
        for t in &analysis.metrics {
            let statistic = match t.primary {
                Primary::RmAnova => t.anova.map(|a| {
                    format!(
                        "F({:.0},{:.0}) = {:.2}, ε {:.2}",
                        a.df_conditions, a.df_error, a.f, a.epsilon_gg
                    )
                }),
                Primary::Friedman => t
                    .friedman
                    .map(|f| format!("Friedman χ²({:.0}) = {:.2}", f.df, f.chi2)),
            };
            let (statistic, pv) = match (statistic, t.p()) {
                (Some(s), Some(p)) => (s, p_text(p)),
                _ => ("no variance".to_owned(), "—".to_owned()),
            };
            let pw: Vec<String> = t
                .pairwise
                .iter()
                .map(|pw| pw.p(t.primary).map_or("—".to_owned(), p_text))
                .collect();
            let star = if t.primary == Primary::Friedman {
                " *"
            } else {
                ""
            };
            let _ = writeln!(
                out,
                "{:<21} {statistic:>28} {pv:>9} │ {:>16} {:>16} {:>16}",
                format!("{}{star}", t.metric),
                pw[0],
                pw[1],
                pw[2]
            );
        }
        let any = &analysis.any_collision_trials;
        let _ = writeln!(
            out,
            "Trials with any collision: {} / {} / {} of {}; Cochran's Q {}.",
            any.hindsight,
            any.predict_then_act,
            any.control,
            self.participants,
            analysis
                .any_collision
                .map_or("untestable (no participant differs)".to_owned(), |q| {
                    format!("({:.0}) = {:.2}, p {}", q.df, q.q, p_text(q.p))
                })
        );
        let _ = writeln!(
            out,
            "\nEffect sizes: Cohen's d_z of the paired differences (first minus second), 98.3 % CI (95 % for the three together)."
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
                        format!("{:+.2} [{:+.2}, {:+.2}]", t.d_z, t.d_z_ci[0], t.d_z_ci[1])
                    })
                })
                .collect();
            let _ = writeln!(
                out,
                "{:<20} {:>22} {:>22} {:>22}",
                t.metric, d[0], d[1], d[2]
            );
        }
        out
    }
}

/// One measure of one algorithm across the seeds' studies.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct AcrossSeeds {
    /// The mean over seeds of each seed's mean.
    pub mean: f64,
    /// The half-width of its 95 % interval across seeds (Student's t; 0 for one seed).
    pub half_width: f64,
    /// The mean over seeds of each seed's SD across participants.
    pub sd: f64,
    /// The lowest and highest seed's mean.
    pub min: f64,
    pub max: f64,
}

/// `summary.json`: every measure of every algorithm across the seeds.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub participants: usize,
    pub seeds: Vec<u64>,
    pub algorithms: PerAlgorithm<Metrics<AcrossSeeds>>,
}

/// In how many seeds a pair's test reached p < [`ALPHA`], by the direction of the difference.
#[derive(Clone, Debug, Serialize)]
pub struct PairCount {
    pub a: PolicyKind,
    pub b: PolicyKind,
    /// Significant with `a` lower.
    pub lower: usize,
    /// Significant with `a` higher.
    pub higher: usize,
}

/// In how many seeds each of a measure's tests reached p < [`ALPHA`].
#[derive(Clone, Debug, Serialize)]
pub struct Significance {
    pub metric: Metric,
    pub primary: Primary,
    pub omnibus: usize,
    /// Seeds where the measure did not vary, so nothing could be tested.
    pub untestable: usize,
    pub pairwise: Vec<PairCount>,
}

/// `stats.json`: each seed's tests, and how many seeds reach each significance.
#[derive(Clone, Debug, Serialize)]
pub struct SeedsAnalysis {
    pub test: &'static str,
    pub participants: usize,
    pub seeds: Vec<u64>,
    pub alpha: f64,
    /// Hindsight's robot time over control's: each seed's ratio, across seeds.
    pub robot_time_ratio_hindsight_to_control: Interval,
    pub paper_robot_time_ratio_hindsight_to_control: f64,
    pub significance: Vec<Significance>,
    /// Seeds where Cochran's Q on any collision reached p < [`ALPHA`].
    pub any_collision_significant: usize,
    pub per_seed: Vec<Analysis>,
}

/// The study at several seeds (SEED, SEED + 1, …): each is a new sample of simulated people, so
/// what holds across them is what the study shows.
#[derive(Clone, Debug)]
pub struct Seeds {
    /// In seed order; at least one.
    pub results: Vec<StudyResult>,
}

impl Seeds {
    /// The study at each of `seeds`; `progress(seed)` before each.
    pub fn run(
        scene: &Scene,
        config: &StudyConfig,
        seeds: &[u64],
        mut progress: impl FnMut(u64),
    ) -> Result<Self, TrialError> {
        let results = seeds
            .iter()
            .map(|&seed| {
                progress(seed);
                run_study(
                    scene,
                    &StudyConfig {
                        seed,
                        ..config.clone()
                    },
                    |_, _| {},
                )
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { results })
    }

    pub fn one(result: StudyResult) -> Self {
        Self {
            results: vec![result],
        }
    }

    pub fn seeds(&self) -> Vec<u64> {
        self.results.iter().map(|r| r.seed).collect()
    }

    fn participants(&self) -> usize {
        self.results.first().map_or(0, |r| r.participants)
    }

    /// Each seed's mean of `metric` for `kind`.
    pub fn seed_means(&self, kind: PolicyKind, metric: Metric) -> Vec<f64> {
        self.results
            .iter()
            .map(|r| stats::mean_sd(&r.values(kind, metric)).mean)
            .collect()
    }

    pub fn summary(&self) -> Summary {
        let across = |k: PolicyKind, m: Metric| {
            let means = self.seed_means(k, m);
            let sds: Vec<f64> = self
                .results
                .iter()
                .map(|r| stats::mean_sd(&r.values(k, m)).sd)
                .collect();
            let i = stats::interval(&means);
            AcrossSeeds {
                mean: i.mean,
                half_width: i.half_width,
                sd: stats::mean_sd(&sds).mean,
                min: means.iter().copied().fold(f64::INFINITY, f64::min),
                max: means.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            }
        };
        Summary {
            participants: self.participants(),
            seeds: self.seeds(),
            algorithms: PerAlgorithm::from_fn(|k| Metrics::from_fn(|m| across(k, m))),
        }
    }

    pub fn analysis(&self) -> SeedsAnalysis {
        let per_seed: Vec<Analysis> = self.results.iter().map(StudyResult::analysis).collect();
        let significant = |p: Option<f64>| p.is_some_and(|p| p < ALPHA);
        let significance = Metric::ALL
            .into_iter()
            .map(|metric| {
                let tests: Vec<&MetricTests> = per_seed
                    .iter()
                    .map(|a| &a.metrics[metric.index()])
                    .collect();
                Significance {
                    metric,
                    primary: Primary::of(metric),
                    omnibus: tests.iter().filter(|t| significant(t.p())).count(),
                    untestable: tests.iter().filter(|t| t.p().is_none()).count(),
                    pairwise: (0..PAIRS.len())
                        .map(|i| {
                            let count = |lower: bool| {
                                tests
                                    .iter()
                                    .filter(|t| {
                                        let pw = &t.pairwise[i];
                                        significant(pw.p(t.primary))
                                            && pw.a_lower(t.primary) == Some(lower)
                                    })
                                    .count()
                            };
                            PairCount {
                                a: PAIRS[i].0,
                                b: PAIRS[i].1,
                                lower: count(true),
                                higher: count(false),
                            }
                        })
                        .collect(),
                }
            })
            .collect();
        let ratios: Vec<f64> = per_seed
            .iter()
            .map(|a| a.robot_time_ratio_hindsight_to_control)
            .collect();
        SeedsAnalysis {
            test: TESTS,
            participants: self.participants(),
            seeds: self.seeds(),
            alpha: ALPHA,
            robot_time_ratio_hindsight_to_control: stats::interval(&ratios),
            paper_robot_time_ratio_hindsight_to_control: 64.6 / 46.4,
            significance,
            any_collision_significant: per_seed
                .iter()
                .filter(|a| significant(a.any_collision.map(|q| q.p)))
                .count(),
            per_seed,
        }
    }

    /// `trials.csv`: one row per trial of every seed.
    pub fn trials_csv(&self) -> String {
        let mut out = String::from("seed,participant,population,algorithm,order,completed");
        for name in Metric::ALL {
            out.push(',');
            out.push_str(name.name());
        }
        out.push_str(",protective_stop_s\n");
        for r in &self.results {
            r.csv_rows(&mut out);
        }
        out
    }

    /// The table for people: with one seed its means (SD) and tests; with more, every measure
    /// across the seeds beside the paper's, and in how many seeds each test is significant.
    pub fn table(&self) -> String {
        let analysis = self.analysis();
        let mut out = match self.results.as_slice() {
            [one] => one.table(),
            _ => self.seeds_table(&analysis),
        };
        let participants = self.participants();
        if !participants.is_multiple_of(ORDERS.len()) {
            let _ = writeln!(
                out,
                "\nThe orders are not balanced: {participants} participants is not a multiple of {} (each order {:?} times).",
                ORDERS.len(),
                self.results[0].order_counts()
            );
        }
        let ratio = analysis.robot_time_ratio_hindsight_to_control;
        let rows: Vec<&TrialRow> = self.results.iter().flat_map(|r| &r.rows).collect();
        let protective: f64 = rows.iter().map(|r| r.protective_stop_s).sum();
        let incomplete = rows.iter().filter(|r| !r.completed).count();
        let spread = if self.results.len() > 1 {
            format!(" ± {:.3} across seeds", ratio.half_width)
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "\nRobot time, hindsight / control: {:.3}{spread} (paper: {:.3}). Incomplete trials: {incomplete}. \
             Protective stops: {protective:.1} s in all.",
            ratio.mean, analysis.paper_robot_time_ratio_hindsight_to_control,
        );
        if self.results.iter().any(|r| r.precedence) {
            let per: Vec<String> = PolicyKind::ALL
                .iter()
                .map(|&k| {
                    let n: usize = rows
                        .iter()
                        .filter(|r| r.algorithm == k)
                        .map(|r| r.precedence_violations)
                        .sum();
                    format!("{} {n}", k.name())
                })
                .collect();
            let all: usize = rows.iter().map(|r| r.precedence_violations).sum();
            let _ = writeln!(
                out,
                "Precedence violations: {all} in {} trials ({}).",
                rows.len(),
                per.join(", ")
            );
        }
        out
    }

    fn seeds_table(&self, analysis: &SeedsAnalysis) -> String {
        let summary = self.summary();
        let seeds = self.seeds();
        let n = seeds.len();
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{} participants × {n} seeds ({}–{}): the mean over seeds of each seed's mean ± its 95 % interval across seeds (the mean SD across participants); the paper's mean (SD) where its text gives them\n",
            self.participants(),
            seeds[0],
            seeds[n - 1]
        );
        measures_table(&mut out, [20, 20, 20], |k, m| {
            let a = *summary.algorithms.get(k).get(m);
            format!("{:.2} ± {:.2} ({:.2})", a.mean, a.half_width, a.sd)
        });
        let _ = writeln!(
            out,
            "\nSeeds (of {n}) where each test reaches p < {ALPHA}. Tests: {TESTS}. * marks the measures tested on ranks; a pair's count is split by which is lower, first / second."
        );
        let _ = writeln!(
            out,
            "{:<21} {:>18} │ {:>16} {:>16} {:>16}",
            "metric", "omnibus", "hind vs p-t-a", "hind vs control", "p-t-a vs control"
        );
        for s in &analysis.significance {
            let star = if s.primary == Primary::Friedman {
                " *"
            } else {
                ""
            };
            let omnibus = if s.untestable > 0 {
                format!("{} ({} no variance)", s.omnibus, s.untestable)
            } else {
                s.omnibus.to_string()
            };
            let pw: Vec<String> = s
                .pairwise
                .iter()
                .map(|c| format!("{} / {}", c.lower, c.higher))
                .collect();
            let _ = writeln!(
                out,
                "{:<21} {omnibus:>18} │ {:>16} {:>16} {:>16}",
                format!("{}{star}", s.metric),
                pw[0],
                pw[1],
                pw[2]
            );
        }
        let trials = |k: PolicyKind| -> usize {
            analysis
                .per_seed
                .iter()
                .map(|a| *a.any_collision_trials.get(k))
                .sum()
        };
        let _ = writeln!(
            out,
            "Trials with any collision: {} / {} / {} of {}; Cochran's Q p < {ALPHA} in {} of {n} seeds.",
            trials(PolicyKind::Hindsight),
            trials(PolicyKind::PredictThenAct),
            trials(PolicyKind::Control),
            n * self.participants(),
            analysis.any_collision_significant
        );
        out
    }

    /// The figures, as (file name, SVG): the means across the seeds.
    pub fn figures(&self) -> Vec<(&'static str, String)> {
        let summary = self.summary();
        let panel = |metric: Metric, title: &'static str, unit: &'static str| plot::Panel {
            title,
            unit,
            bars: PolicyKind::ALL
                .iter()
                .map(|&k| plot::Bar {
                    label: k.name(),
                    value: {
                        let a = *summary.algorithms.get(k).get(metric);
                        MeanSd {
                            mean: a.mean,
                            sd: a.sd,
                        }
                    },
                    paper: paper_value(k, metric),
                })
                .collect(),
        };
        vec![
            (
                "fig5_distance.svg",
                plot::figure(
                    "Distance metrics (cf. paper Fig. 5)",
                    &[
                        panel(Metric::MinDistanceM, "Minimum hand-tool distance", "m"),
                        panel(Metric::CollisionTimePct, "Time in collision (< 8 cm)", "%"),
                        panel(Metric::ArmMinDistanceM, "Minimum hand-arm distance", "m"),
                    ],
                ),
            ),
            (
                "fig6_durations.svg",
                plot::figure(
                    "Duration metrics (cf. paper Fig. 6)",
                    &[
                        panel(Metric::HumanTimeS, "Human task time", "s"),
                        panel(Metric::RobotTimeS, "Robot task time", "s"),
                        panel(Metric::TotalTimeS, "Total time", "s"),
                    ],
                ),
            ),
            (
                "fig7_idle.svg",
                plot::figure(
                    "Idle time metrics (cf. paper Fig. 7)",
                    &[
                        panel(Metric::IdleTimeS, "Human idle time", "s"),
                        panel(Metric::IdlePct, "Idle, % of human time", "%"),
                    ],
                ),
            ),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_bytes_whatever_the_thread_count() {
        let scene = Scene::default();
        let run = |seed, threads| {
            let config = StudyConfig {
                participants: 4,
                seed,
                threads,
            };
            Seeds::one(run_study(&scene, &config, |_, _| {}).unwrap())
        };
        let (one, two, other) = (run(9, 1), run(9, 3), run(10, 2));
        assert_eq!(one.trials_csv(), two.trials_csv());
        let a = serde_json::to_string(&one.summary()).unwrap();
        assert_eq!(a, serde_json::to_string(&two.summary()).unwrap());
        assert_ne!(one.trials_csv(), other.trials_csv());
        assert_eq!(one.results[0].rows.len(), 12);
        assert!(one.table().contains("hindsight"));
        assert!(
            one.table().contains("not a multiple of 6"),
            "{}",
            one.table()
        );
    }

    /// Thirty participants take each of the six orders five times, so every algorithm is first,
    /// second and third for ten of them; twenty-eight (the paper's number) cannot.
    #[test]
    fn a_multiple_of_six_balances_the_orders() {
        let scene = &Scene::default();
        let rows = |n: usize| StudyResult {
            participants: n,
            seed: 1,
            precedence: false,
            rows: (0..n)
                .flat_map(|i| {
                    ORDERS[i % 6]
                        .iter()
                        .enumerate()
                        .map(move |(pos, &algorithm)| {
                            let setup = trial_setup(scene, 1, i, algorithm);
                            assert_eq!(setup.trial_index, pos);
                            TrialRow {
                                participant: i + 1,
                                algorithm,
                                order: pos + 1,
                                completed: true,
                                metrics: TrialMetrics::default(),
                                sim_time: 0.0,
                                population: String::new(),
                                protective_stop_s: 0.0,
                                precedence_violations: 0,
                            }
                        })
                })
                .collect(),
        };
        let thirty = rows(30);
        assert_eq!(thirty.order_counts(), [5; 6]);
        for k in PolicyKind::ALL {
            for pos in 1..=3 {
                let first = thirty
                    .rows
                    .iter()
                    .filter(|r| r.algorithm == k && r.order == pos)
                    .count();
                assert_eq!(first, 10, "{k} at {pos}");
            }
        }
        // The paper's 28: two orders one short, so control leads 8 times against 10.
        let counts = rows(28).order_counts();
        assert_eq!(counts, [5, 5, 5, 5, 4, 4]);
        let control_first: usize = counts[4] + counts[5];
        assert_eq!(control_first, 8);
    }
}
