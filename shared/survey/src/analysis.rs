//! The paper's H3: are the eight items one scale (Cronbach's α), and do ratings depend on the
//! algorithm once a collision is accounted for (the linear mixed model)?

use crate::questionnaire::Questionnaire;
use crate::ratings::Rating;
use hrc_core::policy::PolicyKind;
use hrc_stats::mixed::{self, MixedError};
use nalgebra::DMatrix;
use serde::Serialize;

/// The model, as statsmodels writes it.
pub const FORMULA: &str = "rating ~ C(algorithm, Treatment('control')) * collision";
const REFERENCE: PolicyKind = PolicyKind::Control;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub questionnaire: Used,
    /// The same as `questionnaire.scale` and `.reverse_coded`, for scripts.
    pub scale: [i64; 2],
    pub reverse_coded: Vec<String>,
    pub n_participants: usize,
    pub n_ratings: usize,
    /// Over every rating's items, reverse-coded; `None` if the totals have no variance.
    pub cronbach_alpha: Option<f64>,
    /// `Err` says why the model could not be fitted (too few ratings, one participant, …).
    #[serde(serialize_with = "ok_or_error")]
    pub mixed_model: Result<Model, String>,
    /// Table I: the mean rating (reverse-coded items averaged) by algorithm and collision.
    pub table: Vec<Cell>,
}

/// What the analysis used of the questionnaire.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Used {
    pub name: String,
    pub scale: [i64; 2],
    pub items: Vec<String>,
    pub reverse_coded: Vec<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Model {
    pub formula: &'static str,
    pub groups: &'static str,
    pub method: &'static str,
    /// Keyed as statsmodels' `fe_params`, in the formula's order (an object in JSON).
    #[serde(serialize_with = "as_map")]
    pub fixed_effects: Vec<(String, Effect)>,
    /// Terms of the formula the data cannot estimate (a level never seen, no trial with a
    /// collision, or a collision under one algorithm only), and so left out of the fit.
    pub not_estimable: Vec<String>,
    pub group_variance: f64,
    pub residual_variance: f64,
    /// The participants' variance sits at 0.
    pub at_boundary: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Effect {
    pub estimate: f64,
    pub se: f64,
    pub z: f64,
    pub p: f64,
}

/// One cell of Table I.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Cell {
    pub algorithm: PolicyKind,
    pub collision: bool,
    pub n: usize,
    pub mean: Option<f64>,
    pub sd: Option<f64>,
}

fn as_map<S: serde::Serializer>(v: &[(String, Effect)], s: S) -> Result<S::Ok, S::Error> {
    s.collect_map(v.iter().map(|(k, e)| (k, e)))
}

fn ok_or_error<S: serde::Serializer>(m: &Result<Model, String>, s: S) -> Result<S::Ok, S::Error> {
    match m {
        Ok(m) => m.serialize(s),
        Err(e) => {
            use serde::ser::SerializeMap;
            let mut map = s.serialize_map(Some(1))?;
            map.serialize_entry("error", e)?;
            map.end()
        }
    }
}

/// A rating's items, reverse-coded where they ask in the negative.
pub fn coded(q: &Questionnaire, r: &Rating) -> Vec<f64> {
    r.answers
        .iter()
        .enumerate()
        .map(|(j, &a)| q.coded(j, a))
        .collect()
}

/// A rating's score: the mean of its reverse-coded items.
pub fn score(q: &Questionnaire, r: &Rating) -> f64 {
    let c = coded(q, r);
    c.iter().sum::<f64>() / c.len() as f64
}

/// Analyse `ratings` (already checked against `q` by [`crate::parse_csv`] or the study database).
pub fn analyze(ratings: &[Rating], q: &Questionnaire) -> Report {
    let rows: Vec<Vec<f64>> = ratings.iter().map(|r| coded(q, r)).collect();
    let y: Vec<f64> = ratings.iter().map(|r| score(q, r)).collect();
    let mut participants: Vec<&str> = ratings.iter().map(|r| r.participant.as_str()).collect();
    participants.sort_unstable();
    participants.dedup();
    let reverse_coded = q.reverse_coded();
    Report {
        questionnaire: Used {
            name: q.name.clone(),
            scale: q.scale,
            items: q.items.iter().map(|i| i.id.clone()).collect(),
            reverse_coded: reverse_coded.clone(),
        },
        scale: q.scale,
        reverse_coded,
        n_participants: participants.len(),
        n_ratings: ratings.len(),
        cronbach_alpha: hrc_stats::reliability::cronbach_alpha(&rows),
        mixed_model: model(ratings, &y),
        table: table(ratings, &y),
    }
}

/// The design's columns in patsy's order (intercept, the algorithm's levels but the reference,
/// alphabetically, collision, then the interactions), each with its name and values.
fn columns(ratings: &[Rating]) -> Vec<(String, Vec<f64>)> {
    let alg = "C(algorithm, Treatment('control'))";
    let mut levels: Vec<PolicyKind> = PolicyKind::ALL
        .into_iter()
        .filter(|&k| k != REFERENCE)
        .collect();
    levels.sort_by_key(|k| k.name());
    let is = |k: PolicyKind| -> Vec<f64> {
        ratings
            .iter()
            .map(|r| f64::from(u8::from(r.algorithm == k)))
            .collect()
    };
    let collided: Vec<f64> = ratings
        .iter()
        .map(|r| f64::from(u8::from(r.collision)))
        .collect();
    let mut cols = vec![("Intercept".to_owned(), vec![1.0; ratings.len()])];
    for &k in &levels {
        cols.push((format!("{alg}[T.{k}]"), is(k)));
    }
    cols.push(("collision[T.True]".to_owned(), collided.clone()));
    for &k in &levels {
        let v = is(k).iter().zip(&collided).map(|(a, b)| a * b).collect();
        cols.push((format!("{alg}[T.{k}]:collision[T.True]"), v));
    }
    cols
}

fn model(ratings: &[Rating], y: &[f64]) -> Result<Model, String> {
    if ratings.is_empty() {
        return Err("no ratings yet".into());
    }
    // Keep a column only if it adds a direction the ones before it do not span (Gram–Schmidt):
    // what is left is the part of the formula these data estimate.
    let mut kept: Vec<(String, Vec<f64>)> = vec![];
    let mut basis: Vec<Vec<f64>> = vec![];
    let mut not_estimable = vec![];
    // Without a rating at the reference level the algorithm's terms are not contrasts with
    // control, whatever the algebra leaves: none of them is estimated (patsy would refuse).
    let no_reference = !ratings.iter().any(|r| r.algorithm == REFERENCE);
    for (name, col) in columns(ratings) {
        if no_reference && name.starts_with("C(algorithm") {
            not_estimable.push(name);
            continue;
        }
        let mut v = col.clone();
        for b in &basis {
            let dot: f64 = v.iter().zip(b).map(|(x, y)| x * y).sum();
            v.iter_mut().zip(b).for_each(|(x, y)| *x -= dot * y);
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let scale = col.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-9 * scale.max(1.0) && scale > 0.0 {
            basis.push(v.iter().map(|x| x / norm).collect());
            kept.push((name, col));
        } else {
            not_estimable.push(name);
        }
    }
    let x = DMatrix::from_fn(ratings.len(), kept.len(), |i, j| kept[j].1[i]);
    let groups: Vec<&str> = ratings.iter().map(|r| r.participant.as_str()).collect();
    let fit = mixed::random_intercept_reml(y, &x, &groups).map_err(|e| match e {
        MixedError::TooFew { n, p } => format!(
            "{n} ratings for {p} fixed effects: the model needs more ratings than fixed effects"
        ),
        e => e.to_string(),
    })?;
    Ok(Model {
        formula: FORMULA,
        groups: "participant",
        method: "REML",
        fixed_effects: kept
            .iter()
            .zip(&fit.fixed)
            .map(|((name, _), c)| {
                (
                    name.clone(),
                    Effect {
                        estimate: c.estimate,
                        se: c.se,
                        z: c.z,
                        p: c.p,
                    },
                )
            })
            .collect(),
        not_estimable,
        group_variance: fit.group_variance,
        residual_variance: fit.residual_variance,
        at_boundary: fit.at_boundary,
    })
}

/// The report as the terminal shows it.
pub fn text(r: &Report) -> String {
    let mut out = format!(
        "{} ratings from {} participants, questionnaire {} ({} items on [{}, {}], reverse-coded: {})\n",
        r.n_ratings,
        r.n_participants,
        r.questionnaire.name,
        r.questionnaire.items.len(),
        r.scale[0],
        r.scale[1],
        if r.reverse_coded.is_empty() {
            "none".to_owned()
        } else {
            r.reverse_coded.join(", ")
        }
    );
    out += &match r.cronbach_alpha {
        Some(a) => format!("Cronbach's alpha {a:.3}\n"),
        None => "Cronbach's alpha: undefined (the totals do not vary)\n".to_owned(),
    };
    out += "\nTable I: mean rating (SD) and N\n";
    out += &format!(
        "{:<18} {:>16} {:>4} {:>16} {:>4}\n",
        "algorithm", "no collision", "N", "collision", "N"
    );
    for pair in r.table.chunks(2) {
        let cell = |c: &Cell| match (c.mean, c.sd) {
            (Some(m), Some(sd)) => format!("{m:.3} ({sd:.2})"),
            (Some(m), None) => format!("{m:.3}"),
            _ => "—".to_owned(),
        };
        out += &format!(
            "{:<18} {:>16} {:>4} {:>16} {:>4}\n",
            pair[0].algorithm.name(),
            cell(&pair[0]),
            pair[0].n,
            cell(&pair[1]),
            pair[1].n
        );
    }
    out += &format!("\nmixed model (REML): {FORMULA}, a random intercept per participant\n");
    match &r.mixed_model {
        Err(why) => out += &format!("  not fitted: {why}\n"),
        Ok(m) => {
            out += &format!(
                "{:<76} {:>9} {:>9} {:>8} {:>8}\n",
                "term", "estimate", "SE", "z", "p"
            );
            for (name, e) in &m.fixed_effects {
                out += &format!(
                    "{name:<76} {:>9.3} {:>9.3} {:>8.3} {:>8.4}\n",
                    e.estimate, e.se, e.z, e.p
                );
            }
            out += &format!(
                "participant variance {:.4}, residual variance {:.4}{}\n",
                m.group_variance,
                m.residual_variance,
                if m.at_boundary {
                    " (the participants' variance is at its bound, 0)"
                } else {
                    ""
                }
            );
            for t in &m.not_estimable {
                out += &format!("  not estimable from these data, left out: {t}\n");
            }
        }
    }
    out
}

fn table(ratings: &[Rating], y: &[f64]) -> Vec<Cell> {
    let mut out = vec![];
    for algorithm in [
        PolicyKind::Control,
        PolicyKind::PredictThenAct,
        PolicyKind::Hindsight,
    ] {
        for collision in [false, true] {
            let v: Vec<f64> = ratings
                .iter()
                .zip(y)
                .filter(|(r, _)| r.algorithm == algorithm && r.collision == collision)
                .map(|(_, &y)| y)
                .collect();
            let ms = hrc_stats::mean_sd(&v);
            out.push(Cell {
                algorithm,
                collision,
                n: v.len(),
                mean: (!v.is_empty()).then_some(ms.mean),
                sd: (v.len() > 1).then_some(ms.sd),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rating(p: &str, algorithm: PolicyKind, collision: bool, a: i64) -> Rating {
        Rating {
            participant: p.into(),
            algorithm,
            collision,
            answers: vec![a, 8 - a, a, 8 - a, a, 8 - a, a, 8 - a],
        }
    }

    #[test]
    fn reverse_coding_makes_a_consistent_scale_and_the_table_counts_cells() {
        let q = Questionnaire::paper();
        let r = vec![
            rating("a", PolicyKind::Control, true, 3),
            rating("a", PolicyKind::Hindsight, false, 6),
            rating("b", PolicyKind::Control, false, 5),
            rating("b", PolicyKind::Hindsight, false, 7),
        ];
        let report = analyze(&r, &q);
        // Every item reverse-coded agrees with every other: α = 1.
        assert!((report.cronbach_alpha.unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(score(&q, &r[0]), 3.0);
        let cell = |a, c| {
            report
                .table
                .iter()
                .find(|x| x.algorithm == a && x.collision == c)
                .unwrap()
                .clone()
        };
        assert_eq!(cell(PolicyKind::Hindsight, false).n, 2);
        assert_eq!(cell(PolicyKind::Hindsight, false).mean, Some(6.5));
        assert_eq!(cell(PolicyKind::Hindsight, true).n, 0);
        assert_eq!(report.n_participants, 2);
    }

    /// As in the paper's Table I: no collision under the POMDP, and no predict-then-act trial
    /// here. Those terms leave the fit, named.
    #[test]
    fn terms_the_data_cannot_estimate_are_named_and_left_out() {
        let q = Questionnaire::paper();
        let mut r = vec![];
        for (i, p) in ["a", "b", "c", "d", "e"].iter().enumerate() {
            r.push(rating(
                p,
                PolicyKind::Control,
                i % 2 == 0,
                3 + (i as i64 % 3),
            ));
            r.push(rating(p, PolicyKind::Hindsight, false, 4 + (i as i64 % 4)));
        }
        let m = analyze(&r, &q).mixed_model.unwrap();
        let alg = "C(algorithm, Treatment('control'))";
        assert_eq!(
            m.not_estimable,
            [
                format!("{alg}[T.predict_then_act]"),
                format!("{alg}[T.hindsight]:collision[T.True]"),
                format!("{alg}[T.predict_then_act]:collision[T.True]"),
            ]
        );
        assert_eq!(
            m.fixed_effects
                .iter()
                .map(|(k, _)| k.as_str())
                .collect::<Vec<_>>(),
            [
                "Intercept",
                &format!("{alg}[T.hindsight]"),
                "collision[T.True]"
            ]
        );
    }

    #[test]
    fn too_few_ratings_say_so_rather_than_fit() {
        let q = Questionnaire::paper();
        let r = vec![
            rating("a", PolicyKind::Control, false, 3),
            rating("a", PolicyKind::Hindsight, false, 5),
            rating("a", PolicyKind::PredictThenAct, false, 4),
        ];
        let report = analyze(&r, &q);
        let err = report.mixed_model.unwrap_err();
        assert!(err.contains("more ratings than fixed effects"), "{err}");
    }
}
