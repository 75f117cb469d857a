//! Power before the study: of K simulated studies of N participants, the share in which each of the
//! paper's hypotheses comes out significant, so that a lab can choose N, and see which outcomes sit
//! at the floor (a measure with no variance cannot be tested at all).
//!
//! - **H1, fluency** (collision time, contact, minimum distance) and **H2, efficiency** (the
//!   durations and idling): the study's own tests on the simulated trials, per measure (the
//!   Greenhouse–Geisser-corrected ANOVA, or the Friedman test for a measure that is mostly zero).
//!   "Better" is significant in that test and hindsight ahead of both others in the
//!   Bonferroni-corrected post hoc tests (paired t, or Wilcoxon), in the measure's good direction.
//! - **H3, the ratings**: the simulated people do not answer surveys, so their answers come from a
//!   [`RatingModel`] fitted by eye to the paper's Table I: a participant's level, a drop after a
//!   trial with a collision, item noise, on the paper's eight items. The model has *no* effect of
//!   the algorithm itself (the paper found none), so the algorithm's row is the test's false
//!   positive rate, and the collision's row is the power to see what the paper saw. The mixed
//!   model is the session's ([`hrc_survey::analyze`]).

use crate::study::StudyResult;
use hrc_core::metrics::Metric;
use hrc_core::policy::PolicyKind;
use hrc_core::rng::Rng;
use hrc_survey::{Questionnaire, Rating};
use serde::Serialize;

/// The significance level.
pub const ALPHA: f64 = 0.05;

/// The measures, their hypothesis, and whether more is better.
pub const MEASURES: [(Metric, &str, bool); 8] = [
    (Metric::CollisionTimePct, "H1", false),
    (Metric::ContactS, "H1", false),
    (Metric::MinDistanceM, "H1", true),
    (Metric::RobotTimeS, "H2", false),
    (Metric::HumanTimeS, "H2", false),
    (Metric::TotalTimeS, "H2", false),
    (Metric::IdleTimeS, "H2", false),
    (Metric::IdlePct, "H2", false),
];

/// Simulated answers: item = round(level + collision drop + noise), clamped to the scale, asked in
/// the negative where the questionnaire says.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RatingModel {
    /// The mean rating after a trial without a collision (Table I: 5.3 to 5.6).
    pub base: f64,
    /// Its change after a trial with a collision (Table I: −1.18 under control, −0.51 under
    /// predict-then-act).
    pub collision: f64,
    /// Between participants, SD.
    pub participant_sd: f64,
    /// Between trials of one participant, SD.
    pub trial_sd: f64,
    /// Between items of one survey, SD.
    pub item_sd: f64,
}

impl Default for RatingModel {
    fn default() -> Self {
        Self {
            base: 5.4,
            collision: -0.85,
            participant_sd: 0.8,
            trial_sd: 0.6,
            item_sd: 0.9,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct MeasurePower {
    pub metric: Metric,
    pub hypothesis: &'static str,
    /// Share of studies whose test across the algorithms is significant: the
    /// Greenhouse–Geisser-corrected ANOVA, or the Friedman test for a measure that is mostly zero.
    pub omnibus: f64,
    /// Share where hindsight is also significantly ahead of both others.
    pub hindsight_better: f64,
    /// Share where the measure cannot be tested (no variance: the floor).
    pub untestable: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct H3Power {
    /// Share of studies where the collision term is significant.
    pub collision: f64,
    /// Share where hindsight's term against control is significant (no such effect is simulated:
    /// this is the false-positive rate).
    pub hindsight_vs_control: f64,
    /// Share where the model cannot have the collision term (no trial, or every trial, collided).
    pub collision_not_estimable: f64,
    /// Share where the model could not be fitted at all.
    pub not_fitted: f64,
    /// Mean share of trials with a collision.
    pub trials_with_collision: f64,
    pub model: RatingModel,
}

#[derive(Clone, Debug, Serialize)]
pub struct Power {
    pub studies: usize,
    pub participants: usize,
    pub alpha: f64,
    pub measures: Vec<MeasurePower>,
    pub h3: H3Power,
}

/// The power of `studies` (each a simulated study of the same size, different seeds); `seed`
/// draws the simulated answers.
pub fn power(studies: &[StudyResult], model: &RatingModel, seed: u64) -> Power {
    let k = studies.len().max(1) as f64;
    let analyses: Vec<_> = studies.iter().map(StudyResult::analysis).collect();
    let measures = MEASURES
        .iter()
        .map(|&(metric, hypothesis, more_is_better)| {
            let (mut omnibus, mut better, mut untestable) = (0.0, 0.0, 0.0);
            let m = metric.index();
            for analysis in &analyses {
                let tests = &analysis.metrics[m];
                let Some(p) = tests.p() else {
                    untestable += 1.0;
                    continue;
                };
                if p >= ALPHA {
                    continue;
                }
                omnibus += 1.0;
                let ahead = |other: PolicyKind| {
                    let Some(pair) = tests.pairwise.iter().find(|t| {
                        (t.a, t.b) == (PolicyKind::Hindsight, other)
                            || (t.b, t.a) == (PolicyKind::Hindsight, other)
                    }) else {
                        return false;
                    };
                    // Which way the pair's own test says hindsight lies.
                    let Some(a_lower) = pair.a_lower(tests.primary) else {
                        return false;
                    };
                    let hindsight_lower = if pair.a == PolicyKind::Hindsight {
                        a_lower
                    } else {
                        !a_lower
                    };
                    let p = pair.p(tests.primary).unwrap_or(1.0);
                    hindsight_lower != more_is_better && p < ALPHA
                };
                if ahead(PolicyKind::PredictThenAct) && ahead(PolicyKind::Control) {
                    better += 1.0;
                }
            }
            MeasurePower {
                metric,
                hypothesis,
                omnibus: omnibus / k,
                hindsight_better: better / k,
                untestable: untestable / k,
            }
        })
        .collect();
    Power {
        studies: studies.len(),
        participants: studies.first().map_or(0, |s| s.participants),
        alpha: ALPHA,
        measures,
        h3: h3(studies, model, seed),
    }
}

fn h3(studies: &[StudyResult], model: &RatingModel, seed: u64) -> H3Power {
    let q = Questionnaire::paper();
    let k = studies.len().max(1) as f64;
    let (mut coll, mut hind, mut not_est, mut not_fitted, mut share) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (si, s) in studies.iter().enumerate() {
        let mut rng = Rng::derive(seed, "ratings", si as u64);
        let levels: Vec<f64> = (0..s.participants)
            .map(|_| model.base + model.participant_sd * rng.normal())
            .collect();
        let ratings: Vec<Rating> = s
            .rows
            .iter()
            .map(|r| {
                let m = &r.metrics;
                let collision = m.collision_time_pct > 0.0 || m.contact_s > 0.0;
                let level = levels[(r.participant - 1).min(levels.len() - 1)]
                    + model.trial_sd * rng.normal()
                    + if collision { model.collision } else { 0.0 };
                let answers = (0..q.items.len())
                    .map(|j| {
                        let [lo, hi] = q.scale;
                        let v = (level + model.item_sd * rng.normal()).round() as i64;
                        let v = v.clamp(lo, hi);
                        if q.items[j].reverse { lo + hi - v } else { v }
                    })
                    .collect();
                Rating {
                    participant: format!("p{}", r.participant),
                    algorithm: r.algorithm,
                    collision,
                    answers,
                }
            })
            .collect();
        share +=
            ratings.iter().filter(|r| r.collision).count() as f64 / ratings.len().max(1) as f64;
        let report = hrc_survey::analyze(&ratings, &q);
        let Ok(m) = report.mixed_model else {
            not_est += 1.0;
            not_fitted += 1.0;
            continue;
        };
        let p = |name: &str| {
            m.fixed_effects
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, e)| e.p)
        };
        match p("collision[T.True]") {
            Some(p) if p < ALPHA => coll += 1.0,
            Some(_) => {}
            None => not_est += 1.0,
        }
        if p("C(algorithm, Treatment('control'))[T.hindsight]").is_some_and(|p| p < ALPHA) {
            hind += 1.0;
        }
    }
    H3Power {
        collision: coll / k,
        hindsight_vs_control: hind / k,
        collision_not_estimable: not_est / k,
        not_fitted: not_fitted / k,
        trials_with_collision: share / k,
        model: *model,
    }
}

/// The table, one row per measure.
pub fn table(p: &Power) -> String {
    let mut out = format!(
        "power: {} simulated studies of {} participants, significance {}\n\n",
        p.studies, p.participants, p.alpha
    );
    out += "| hypothesis | measure | significant (ANOVA-GG, or Friedman for *) | hindsight better than both | untestable (floor) |\n";
    out += "|---|---|---:|---:|---:|\n";
    let pct = |x: f64| format!("{:.0} %", 100.0 * x);
    for m in &p.measures {
        out += &format!(
            "| {} | {}{} | {} | {} | {} |\n",
            m.hypothesis,
            m.metric,
            if crate::study::RANKED.contains(&m.metric) {
                " *"
            } else {
                ""
            },
            pct(m.omnibus),
            pct(m.hindsight_better),
            pct(m.untestable)
        );
    }
    let h = &p.h3;
    out += &format!(
        "| H3 | rating: collision term (simulated answers) | {} | — | {} |\n",
        pct(h.collision),
        pct(h.collision_not_estimable)
    );
    out += &format!(
        "| H3 | rating: hindsight vs control (no effect simulated: false positives) | {} | — | {} |\n",
        pct(h.hindsight_vs_control),
        pct(h.not_fitted)
    );
    out += &format!(
        "\ntrials with a collision: {} on average\n",
        pct(h.trials_with_collision)
    );
    out
}
