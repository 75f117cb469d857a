//! The session's analysis, as the paper's §IV-E: H1 and H2 on the trials' metrics (one-way
//! repeated-measures ANOVA over the participants with all three trials), H3 on the surveys
//! ([`hrc_survey::analyze`]), and who and what was left out, and why.
//!
//! - A participant excluded for non-compliance leaves every analysis.
//! - A trial with tracking errors leaves the fluency measures only (the paper's rule): the
//!   distances and collisions (§IV-B), which a lost hand corrupts. Its participant leaves those
//!   measures' within-subjects tests; the durations (efficiency) and the survey stay.
//! - A trial not finished (interrupted, failed, still pending), or stopped by the experimenter
//!   (its durations cut short), leaves its participant out of the within-subjects tests; a
//!   stopped trial's survey stays in H3.

use crate::db::{Participant, Rated};
use hrc_core::metrics::Metric;
use hrc_core::policy::PolicyKind;
use hrc_stats::Anova;
use hrc_survey::Questionnaire;
use serde::{Deserialize, Serialize};

/// The fluency measures (H1, §IV-B: the hands' distance, time in collision; and ours, contact
/// with the arm): left out for a trial with tracking errors.
pub const FLUENCY: [Metric; 3] = [
    Metric::CollisionTimePct,
    Metric::ContactS,
    Metric::MinDistanceM,
];

/// The paper's measures, in its order: fluency (H1), then efficiency (H2).
pub const MEASURES: [Metric; 8] = [
    Metric::CollisionTimePct,
    Metric::ContactS,
    Metric::MinDistanceM,
    Metric::RobotTimeS,
    Metric::HumanTimeS,
    Metric::TotalTimeS,
    Metric::IdleTimeS,
    Metric::IdlePct,
];

/// When a trial's tracking counts as erroneous.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackingRule {
    /// More seconds lost to dropouts than this.
    pub max_dropout_s: f64,
    /// A tracker slower than this, Hz.
    pub min_rate_hz: f64,
}

impl Default for TrackingRule {
    fn default() -> Self {
        Self {
            max_dropout_s: 1.0,
            min_rate_hz: 10.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Left {
    pub participant: String,
    /// 1-based; `None` for the whole participant.
    pub trial: Option<usize>,
    pub algorithm: Option<PolicyKind>,
    /// Which analyses it leaves: "all", "fluency", "within-subjects".
    pub leaves: &'static str,
    pub why: String,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Measure {
    pub metric: Metric,
    /// H1 (fluency) or H2 (efficiency).
    pub hypothesis: &'static str,
    pub fluency: bool,
    /// Participants in the test: every one of their three trials counts for this measure.
    pub n: usize,
    /// Mean by algorithm, over those participants.
    pub means: Vec<(PolicyKind, f64)>,
    pub anova: Option<Anova>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SessionReport {
    pub participants: usize,
    pub left_out: Vec<Left>,
    pub tracking_rule: TrackingRule,
    pub measures: Vec<Measure>,
    pub h3: hrc_survey::Report,
}

fn metric(t: &crate::db::Trial, metric: Metric) -> Option<f64> {
    t.metrics.as_ref()?.get(metric.name())?.as_f64()
}

/// Why a trial's tracking is erroneous under `rule`, if it is.
fn tracking_error(t: &crate::db::Trial, rule: &TrackingRule) -> Option<String> {
    let tr = t.tracking.as_ref()?;
    let f = |k: &str| tr.get(k).and_then(serde_json::Value::as_f64);
    let dropout = f("dropout_s").unwrap_or(0.0);
    let rate = f("rate_hz").unwrap_or(0.0);
    if dropout > rule.max_dropout_s {
        return Some(format!(
            "{dropout:.2} s of tracking dropouts (more than {} s)",
            rule.max_dropout_s
        ));
    }
    if rate < rule.min_rate_hz {
        return Some(format!(
            "the tracker ran at {rate:.1} Hz (below {} Hz)",
            rule.min_rate_hz
        ));
    }
    None
}

pub fn analyze(
    participants: &[Participant],
    ratings: &[Rated],
    questionnaire: &Questionnaire,
    rule: TrackingRule,
) -> SessionReport {
    let mut left = vec![];
    let mut kept: Vec<&Participant> = vec![];
    for p in participants {
        if let Some(why) = &p.excluded {
            left.push(Left {
                participant: p.code.clone(),
                trial: None,
                algorithm: None,
                leaves: "all",
                why: format!("excluded: {why}"),
            });
            continue;
        }
        kept.push(p);
        for t in &p.trials {
            let finished = t.status == "done" && t.metrics.is_some();
            if !finished {
                left.push(Left {
                    participant: p.code.clone(),
                    trial: Some(t.position + 1),
                    algorithm: Some(t.algorithm),
                    leaves: "within-subjects",
                    why: if t.status == "stopped" {
                        "stopped by the experimenter, its durations cut short".into()
                    } else {
                        format!("the trial is {}", t.status)
                    },
                });
            } else if let Some(why) = tracking_error(t, &rule) {
                left.push(Left {
                    participant: p.code.clone(),
                    trial: Some(t.position + 1),
                    algorithm: Some(t.algorithm),
                    leaves: "fluency",
                    why,
                });
            }
        }
    }
    let measures = MEASURES
        .iter()
        .map(|&m| {
            let fluency = FLUENCY.contains(&m);
            // data[k][s]: algorithm k, participant s, over those with all three values.
            let mut data: Vec<Vec<f64>> = vec![vec![]; 3];
            for p in &kept {
                let vals: Option<Vec<f64>> = PolicyKind::ALL
                    .iter()
                    .map(|&k| {
                        let t = p.trials.iter().find(|t| t.algorithm == k)?;
                        if t.status != "done" {
                            return None;
                        }
                        if fluency && tracking_error(t, &rule).is_some() {
                            return None;
                        }
                        metric(t, m)
                    })
                    .collect();
                if let Some(v) = vals {
                    for (k, x) in v.into_iter().enumerate() {
                        data[k].push(x);
                    }
                }
            }
            Measure {
                metric: m,
                hypothesis: if fluency { "H1" } else { "H2" },
                fluency,
                n: data[0].len(),
                means: PolicyKind::ALL
                    .iter()
                    .zip(&data)
                    .map(|(&k, v)| (k, hrc_stats::mean_sd(v).mean))
                    .collect(),
                anova: hrc_stats::rm_anova(&data),
            }
        })
        .collect();
    let rows: Vec<hrc_survey::Rating> = ratings.iter().map(|r| r.rating.clone()).collect();
    SessionReport {
        participants: kept.len(),
        left_out: left,
        tracking_rule: rule,
        measures,
        h3: hrc_survey::analyze(&rows, questionnaire),
    }
}

/// The ratings as `hrc survey analyze` reads them (so that a lab can take them elsewhere).
pub fn ratings_csv(ratings: &[Rated], q: &Questionnaire) -> String {
    let quote = |s: &str| {
        if s.contains([',', '"']) {
            format!("\"{}\"", s.replace('"', "\"\""))
        } else {
            s.to_owned()
        }
    };
    let mut out = String::from("participant,algorithm,collision,trial");
    for i in &q.items {
        out += &format!(",{}", i.id);
    }
    out.push('\n');
    for r in ratings {
        out += &format!(
            "{},{},{},{}",
            quote(&r.rating.participant),
            r.rating.algorithm,
            r.rating.collision,
            r.position + 1
        );
        for a in &r.rating.answers {
            out += &format!(",{a}");
        }
        out.push('\n');
    }
    out
}

/// The report as the terminal shows it.
pub fn text(r: &SessionReport) -> String {
    let mut out = format!("{} participants in the analysis\n", r.participants);
    if r.left_out.is_empty() {
        out += "nothing left out\n";
    }
    for l in &r.left_out {
        out += &format!(
            "left out of {}: {}{}: {}\n",
            l.leaves,
            l.participant,
            l.trial.map_or(String::new(), |t| format!(
                ", trial {t} ({})",
                l.algorithm.map_or("?", PolicyKind::name)
            )),
            l.why
        );
    }
    out += &format!(
        "\n{:<23} {:>3} {:>17} {:>17} {:>17}   RM-ANOVA\n",
        "measure", "n", "hindsight", "predict_then_act", "control"
    );
    for m in &r.measures {
        out += &format!("{} {:<20} {:>3}", m.hypothesis, m.metric, m.n);
        for (_, v) in &m.means {
            out += &if v.is_finite() {
                format!(" {v:>17.3}")
            } else {
                format!(" {:>17}", "—")
            };
        }
        out += &match &m.anova {
            Some(a) => format!(
                "   F({}, {}) = {:.3}, p = {:.4}\n",
                a.df_conditions, a.df_error, a.f, a.p
            ),
            None => "   —\n".to_owned(),
        };
    }
    out += "\nH3, the surveys:\n";
    out += &hrc_survey::analysis::text(&r.h3);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::db::Trial;

    fn trial(position: usize, algorithm: PolicyKind, dropout_s: f64, robot: f64) -> Trial {
        Trial {
            position,
            algorithm,
            status: "done".into(),
            attempts: 1,
            completed: Some(true),
            recording: None,
            checksum: None,
            metrics: Some(serde_json::json!({
                "collision_time_pct": 0.1 * position as f64,
                "contact_s": 0.0,
                "min_distance_m": 0.2 + 0.01 * robot,
                "robot_time_s": robot + position as f64,
                "human_time_s": 60.0,
                "total_time_s": robot + 2.0 * position as f64,
                "idle_time_s": 0.5 * position as f64,
                "idle_pct": 1.0,
            })),
            tracking: Some(serde_json::json!({"dropout_s": dropout_s, "rate_hz": 30.0})),
            error: None,
            surveyed: false,
        }
    }

    fn participant(id: i64, dropout_s: f64, excluded: Option<&str>) -> Participant {
        Participant {
            id,
            code: format!("P{id}"),
            number: id as usize,
            consent_at: 0.0,
            excluded: excluded.map(str::to_owned),
            trials: PolicyKind::ALL
                .iter()
                .enumerate()
                .map(|(i, &k)| trial(i, k, if i == 1 { dropout_s } else { 0.0 }, 50.0 + id as f64))
                .collect(),
        }
    }

    #[test]
    fn tracking_errors_leave_the_fluency_measures_only_and_exclusions_leave_everything() {
        let people = vec![
            participant(1, 0.0, None),
            participant(2, 2.5, None),
            participant(3, 0.0, None),
            participant(4, 0.0, Some("did not follow the instructions")),
        ];
        let r = analyze(
            &people,
            &[],
            &Questionnaire::paper(),
            TrackingRule::default(),
        );
        assert_eq!(r.participants, 3);
        let n = |m: Metric| r.measures.iter().find(|x| x.metric == m).unwrap().n;
        // P2's second trial lost 2.5 s of tracking: out of the fluency measures, in the others.
        assert_eq!(n(Metric::MinDistanceM), 2);
        assert_eq!(n(Metric::CollisionTimePct), 2);
        assert_eq!(n(Metric::RobotTimeS), 3);
        assert_eq!(n(Metric::IdleTimeS), 3);
        let leaves: Vec<(&str, &str)> = r
            .left_out
            .iter()
            .map(|l| (l.participant.as_str(), l.leaves))
            .collect();
        assert_eq!(leaves, [("P2", "fluency"), ("P4", "all")]);
        // With a looser rule nothing leaves for tracking.
        let loose = TrackingRule {
            max_dropout_s: 3.0,
            ..TrackingRule::default()
        };
        let r = analyze(&people, &[], &Questionnaire::paper(), loose);
        assert_eq!(r.left_out.len(), 1);
    }
}
