//! Fitting the predictor to labelled reaches, and scoring it on reaches it was not fitted on
//! (`hrc calibrate`).
//!
//! A **labelled sample** is a hand sample with the goal the hand is reaching for. The predictor runs
//! over a whole track as it would live (segments, achieved goals and all), and at every labelled
//! sample its [`Evidence`] is kept: the log-prior, the cost that β multiplies and the heading that γ
//! multiplies. Neither depends on β or γ, so one pass over the tracks serves every value tried.
//!
//! A **reach** is a run of consecutive samples with the same label, from its first sample to its
//! arrival: the first sample within `max(at_goal_radius, closest + ARRIVAL_SLACK)` of the goal,
//! where `closest` is the nearest the run came. What follows (tying, resting) is not part of the
//! reach: a belief on a goal the hand is resting at says nothing about prediction. A sample's
//! *fraction* is its time into the reach over the reach's duration.
//!
//! **Fitting** maximises the log-likelihood of the labels, `Σ log P(label | ξ)`, over the reaches'
//! samples: the model is a conditional logit, linear in (β, γ, β_p) (β_p the effort prior's
//! weight on `|p0 − g|`), so the log-likelihood is concave in all three together and Newton's
//! method with a backtracking line search finds its maximum (each ≥ 0). A [`Spec`] says which of
//! them a fit moves. **Scoring** gives,
//! per sample, the mean log-likelihood and the Brier score, and per reach the argmax accuracy at
//! 25 %, 50 % and 75 % of it. [`cross_validate`] fits on K − 1 folds of reaches and scores the
//! held-out fold, K times.

use crate::Vec3;
use crate::predict::{
    Evidence, GoalPredictor, HandSample, PredictError, PredictorConfig, PredictorModel,
};
use crate::rng::Rng;
use thiserror::Error;

/// Arrival is within this of the closest the hand came to its goal, m (trackers are noisy, and the
/// closest sample may come late in a rest).
pub const ARRIVAL_SLACK: f64 = 0.01;

/// A reach needs this many samples from its start to its arrival to be scored at 25, 50 and 75 %.
pub const MIN_REACH_SAMPLES: usize = 4;

/// The fractions of a reach the accuracy is taken at.
pub const FRACTIONS: [f64; 3] = [0.25, 0.5, 0.75];

/// One hand sample of a labelled track.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LabelledSample {
    /// Where it came from (a file's line, a recording's sample number): what errors name.
    pub at: usize,
    pub sample: HandSample,
    /// The goal the hand is reaching for, if the track says.
    pub label: Option<usize>,
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum ReachError {
    #[error("{at}: the sample is rejected: {source}")]
    Sample { at: usize, source: PredictError },
    #[error(
        "{at}: the reach for goal {goal} has {samples} samples up to its arrival; at least {MIN_REACH_SAMPLES} are needed to score it"
    )]
    TooShort {
        at: usize,
        goal: usize,
        samples: usize,
    },
    #[error("{at}: the label names goal {goal}, which was already achieved")]
    Achieved { at: usize, goal: usize },
    #[error("the track has no labelled sample")]
    NoLabels,
}

/// One scored sample of a reach: its fraction and the predictor's evidence, flattened
/// (`log_prior`, `cost`, `heading`, `start`, one entry per goal each).
#[derive(Clone, Debug, PartialEq)]
pub struct ReachSample {
    pub fraction: f64,
    terms: Vec<f64>,
}

impl ReachSample {
    fn new(fraction: f64, e: Evidence) -> Self {
        let mut terms = Vec::with_capacity(4 * e.cost.len());
        terms.extend_from_slice(e.log_prior);
        terms.extend_from_slice(e.cost);
        terms.extend_from_slice(e.heading);
        terms.extend_from_slice(e.start);
        Self { fraction, terms }
    }
    fn goals(&self) -> usize {
        self.terms.len() / 4
    }
    fn log_prior(&self) -> &[f64] {
        &self.terms[..self.goals()]
    }
    fn cost(&self) -> &[f64] {
        let n = self.goals();
        &self.terms[n..2 * n]
    }
    fn heading(&self) -> &[f64] {
        let n = self.goals();
        &self.terms[2 * n..3 * n]
    }
    fn start(&self) -> &[f64] {
        let n = self.goals();
        &self.terms[3 * n..]
    }
}

/// One reach: its goal, where it started in its track, and its samples up to arrival.
#[derive(Clone, Debug, PartialEq)]
pub struct Reach {
    pub goal: usize,
    pub at: usize,
    pub samples: Vec<ReachSample>,
}

/// Run the predictor (`config`, with its model switched to the heading model so the heading terms
/// are taken, and γ = 0 so they do not move the belief) over one track, closing goals at the
/// `closes` times (cell time, ascending; a goal closes for the samples after its time), and cut
/// it into reaches.
pub fn reaches(
    config: &PredictorConfig,
    goals: &[Vec3],
    track: &[LabelledSample],
    closes: &[(f64, usize)],
) -> Result<Vec<Reach>, ReachError> {
    if track.iter().all(|s| s.label.is_none()) {
        return Err(ReachError::NoLabels);
    }
    let config = PredictorConfig {
        model: PredictorModel::Heading,
        heading_gain: 0.0,
        ..config.clone()
    };
    let mut predictor = GoalPredictor::new(config, goals.to_vec())
        .map_err(|source| ReachError::Sample { at: 0, source })?;
    let mut closes = closes.iter().peekable();
    let mut out = Vec::new();
    let mut run: Option<Run> = None;
    let mut cost = Vec::with_capacity(goals.len());
    for s in track {
        while let Some(&&(t, goal)) = closes.peek()
            && t < s.sample.t
        {
            let _ = predictor.remove_goal(goal);
            closes.next();
        }
        predictor
            .observe(s.sample)
            .map_err(|source| ReachError::Sample { at: s.at, source })?;
        if run.as_ref().map(|r| Some(r.goal)) != Some(s.label) {
            if let Some(r) = run.take() {
                out.push(r.finish(predictor.config().at_goal_radius)?);
            }
            run = s.label.map(|goal| Run {
                goal,
                at: s.at,
                samples: vec![],
            });
        }
        if let Some(r) = &mut run {
            if !predictor.is_active(r.goal) {
                return Err(ReachError::Achieved {
                    at: s.at,
                    goal: r.goal,
                });
            }
            let e = predictor.evidence(&mut cost);
            let d = (s.sample.position - goals[r.goal]).norm();
            r.samples.push((s.sample.t, d, ReachSample::new(0.0, e)));
        }
    }
    if let Some(r) = run {
        out.push(r.finish(predictor.config().at_goal_radius)?);
    }
    Ok(out)
}

/// A run of samples with one label, before its arrival is known.
struct Run {
    goal: usize,
    at: usize,
    /// Time, distance to the goal, evidence.
    samples: Vec<(f64, f64, ReachSample)>,
}

impl Run {
    fn finish(self, radius: f64) -> Result<Reach, ReachError> {
        let closest = self
            .samples
            .iter()
            .map(|s| s.1)
            .fold(f64::INFINITY, f64::min);
        let near = radius.max(closest + ARRIVAL_SLACK);
        let arrival = self
            .samples
            .iter()
            .position(|s| s.1 <= near)
            .unwrap_or(self.samples.len().saturating_sub(1));
        let n = arrival + 1;
        if n < MIN_REACH_SAMPLES {
            return Err(ReachError::TooShort {
                at: self.at,
                goal: self.goal,
                samples: n,
            });
        }
        let t0 = self.samples[0].0;
        let span = (self.samples[arrival].0 - t0).max(f64::MIN_POSITIVE);
        let samples = self
            .samples
            .into_iter()
            .take(n)
            .map(|(t, _, mut s)| {
                s.fraction = (t - t0) / span;
                s
            })
            .collect();
        Ok(Reach {
            goal: self.goal,
            at: self.at,
            samples,
        })
    }
}

/// The parameters fitted: β, γ for the heading model, β_p for the effort prior.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub beta: f64,
    pub gain: f64,
    pub effort: f64,
}

impl Params {
    pub fn of(config: &PredictorConfig) -> Self {
        Self {
            beta: config.beta,
            gain: config.heading_gain,
            effort: config.effort_prior,
        }
    }
}

/// A model to fit: the predictor's model, and whether the effort prior is fitted with it (β is
/// always fitted, γ with the heading model).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Spec {
    pub model: PredictorModel,
    pub effort: bool,
}

impl Spec {
    pub fn new(model: PredictorModel, effort: bool) -> Self {
        Self { model, effort }
    }

    /// Which of (β, γ, β_p) a fit moves.
    fn free(self) -> [bool; 3] {
        [true, self.model == PredictorModel::Heading, self.effort]
    }
}

/// The largest values fitting may return: data a goal is never wrong about would otherwise drive
/// β to infinity.
pub const MAX_BETA: f64 = 1.0e4;
pub const MAX_GAIN: f64 = 1.0e3;
pub const MAX_EFFORT: f64 = 1.0e3;

/// The belief of one sample under `model` and `params`, into `probs`; its log-probability of `goal`.
fn belief(
    model: PredictorModel,
    p: Params,
    s: &ReachSample,
    goal: usize,
    probs: &mut [f64],
) -> f64 {
    let gain = if model == PredictorModel::Heading {
        p.gain
    } else {
        0.0
    };
    let lanes = probs
        .iter_mut()
        .zip(s.log_prior().iter().zip(s.start()))
        .zip(s.cost().iter().zip(s.heading()));
    let mut max = f64::NEG_INFINITY;
    for ((z, (lp, st)), (c, h)) in lanes {
        *z = lp - p.beta * c + gain * h - p.effort * st;
        max = max.max(*z);
    }
    let sum: f64 = probs.iter().map(|z| (z - max).exp()).sum();
    let log_sum = max + sum.ln();
    let log_goal = probs[goal] - log_sum;
    probs.iter_mut().for_each(|z| *z = (*z - log_sum).exp());
    log_goal
}

/// Held-out (or in-sample) figures of a model with given parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Scores {
    pub reaches: usize,
    pub samples: usize,
    /// Mean log-likelihood of the label per sample, nats.
    pub log_lik: f64,
    /// Argmax accuracy at [`FRACTIONS`] of each reach.
    pub accuracy: [f64; 3],
    /// Mean Brier score per sample (0 is perfect, 2 the worst).
    pub brier: f64,
}

/// Sums for [`Scores`], so folds add up.
#[derive(Clone, Copy, Debug, Default)]
struct Totals {
    reaches: usize,
    samples: usize,
    log_lik: f64,
    correct: [usize; 3],
    brier: f64,
}

impl Totals {
    fn add(&mut self, o: Totals) {
        self.reaches += o.reaches;
        self.samples += o.samples;
        self.log_lik += o.log_lik;
        for (c, oc) in self.correct.iter_mut().zip(o.correct) {
            *c += oc;
        }
        self.brier += o.brier;
    }
    fn scores(&self) -> Scores {
        let n = self.samples.max(1) as f64;
        let r = self.reaches.max(1) as f64;
        Scores {
            reaches: self.reaches,
            samples: self.samples,
            log_lik: self.log_lik / n,
            accuracy: self.correct.map(|c| c as f64 / r),
            brier: self.brier / n,
        }
    }
}

fn totals(model: PredictorModel, p: Params, reaches: &[&Reach]) -> Totals {
    let mut t = Totals::default();
    let mut probs = vec![];
    for r in reaches {
        t.reaches += 1;
        let mut next = 0;
        for s in &r.samples {
            probs.resize(s.goals(), 0.0);
            t.log_lik += belief(model, p, s, r.goal, &mut probs);
            t.samples += 1;
            t.brier += probs
                .iter()
                .enumerate()
                .map(|(g, q)| (q - f64::from(u8::from(g == r.goal))).powi(2))
                .sum::<f64>();
            while next < FRACTIONS.len() && s.fraction >= FRACTIONS[next] {
                if argmax(&probs) == Some(r.goal) {
                    t.correct[next] += 1;
                }
                next += 1;
            }
        }
    }
    t
}

/// The first goal of highest probability, as [`crate::predict::Belief::argmax`] picks it.
fn argmax(probs: &[f64]) -> Option<usize> {
    probs
        .iter()
        .enumerate()
        .filter(|(_, p)| **p > 0.0)
        .fold(None, |best: Option<(usize, f64)>, (i, &p)| match best {
            Some((_, bp)) if bp >= p => best,
            _ => Some((i, p)),
        })
        .map(|(i, _)| i)
}

/// Score `model` with `params` on `reaches`.
pub fn score(model: PredictorModel, params: Params, reaches: &[Reach]) -> Scores {
    totals(model, params, &reaches.iter().collect::<Vec<_>>()).scores()
}

/// What a fit found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    pub params: Params,
    /// Mean log-likelihood per sample at the fitted parameters (in-sample).
    pub log_lik: f64,
    pub iterations: usize,
    /// A parameter stopped at its bound ([`MAX_BETA`], [`MAX_GAIN`], [`MAX_EFFORT`]): the data
    /// never contradicts it.
    pub at_bound: bool,
}

/// Log-likelihood, gradient and Hessian in θ = (β, γ, β_p): the features are
/// x = (−cost, heading, −start), each multiplied by its parameter in the logit.
fn newton_terms(
    model: PredictorModel,
    p: Params,
    reaches: &[&Reach],
) -> (f64, [f64; 3], [[f64; 3]; 3]) {
    let heading = model == PredictorModel::Heading;
    let (mut ll, mut g, mut h) = (0.0, [0.0; 3], [[0.0; 3]; 3]);
    let mut probs = vec![];
    let features = |s: &ReachSample, k: usize| {
        [
            -s.cost()[k],
            if heading { s.heading()[k] } else { 0.0 },
            -s.start()[k],
        ]
    };
    for r in reaches {
        for s in &r.samples {
            probs.resize(s.goals(), 0.0);
            ll += belief(model, p, s, r.goal, &mut probs);
            // The features' mean and second moments under the belief.
            let (mut m, mut xx) = ([0.0; 3], [[0.0; 3]; 3]);
            for (k, q) in probs.iter().enumerate() {
                if *q == 0.0 {
                    continue;
                }
                let x = features(s, k);
                for i in 0..3 {
                    m[i] += q * x[i];
                    for j in 0..3 {
                        xx[i][j] += q * x[i] * x[j];
                    }
                }
            }
            let y = features(s, r.goal);
            for i in 0..3 {
                g[i] += y[i] - m[i];
                for j in 0..3 {
                    h[i][j] -= xx[i][j] - m[i] * m[j];
                }
            }
        }
    }
    (ll, g, h)
}

/// The Newton step `H·Δ = −g` over the free parameters (Gaussian elimination with partial
/// pivoting), `None` where the Hessian says nothing (a feature that never varies).
fn newton_step(g: [f64; 3], h: [[f64; 3]; 3], free: [bool; 3]) -> Option<[f64; 3]> {
    let idx: Vec<usize> = (0..3).filter(|&i| free[i]).collect();
    let n = idx.len();
    let mut a: Vec<Vec<f64>> = idx
        .iter()
        .map(|&i| {
            let mut row: Vec<f64> = idx.iter().map(|&j| h[i][j]).collect();
            row.push(-g[i]);
            row
        })
        .collect();
    let scale = idx.iter().map(|&i| h[i][i].abs()).fold(0.0, f64::max);
    for c in 0..n {
        let pivot = (c..n).max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))?;
        if a[pivot][c].abs() <= 1e-12 * scale.max(1e-300) {
            return None;
        }
        a.swap(c, pivot);
        let pivot_row = a[c].clone();
        for (r, row) in a.iter_mut().enumerate() {
            if r != c {
                let f = row[c] / pivot_row[c];
                for (x, p) in row.iter_mut().zip(&pivot_row).skip(c) {
                    *x -= f * p;
                }
            }
        }
    }
    let mut step = [0.0; 3];
    for (c, &i) in idx.iter().enumerate() {
        step[i] = a[c][n] / a[c][c];
    }
    // Uphill, as a concave log-likelihood's Newton step must be: else the Hessian is not
    // negative definite here.
    let rise: f64 = (0..3).map(|i| g[i] * step[i]).sum();
    (rise >= 0.0).then_some(step)
}

fn log_lik(model: PredictorModel, p: Params, reaches: &[&Reach]) -> f64 {
    let mut probs = vec![];
    let mut ll = 0.0;
    for r in reaches {
        for s in &r.samples {
            probs.resize(s.goals(), 0.0);
            ll += belief(model, p, s, r.goal, &mut probs);
        }
    }
    ll
}

fn clamp(p: Params) -> Params {
    Params {
        beta: p.beta.clamp(0.0, MAX_BETA),
        gain: p.gain.clamp(0.0, MAX_GAIN),
        effort: p.effort.clamp(0.0, MAX_EFFORT),
    }
}

/// Maximum-likelihood β (γ for the heading model, β_p with the effort prior) on `reaches`, from
/// `start`.
pub fn fit(spec: Spec, start: Params, reaches: &[Reach]) -> Fit {
    fit_refs(spec, start, &reaches.iter().collect::<Vec<_>>())
}

fn fit_refs(spec: Spec, start: Params, reaches: &[&Reach]) -> Fit {
    let model = spec.model;
    let free = spec.free();
    let samples: usize = reaches.iter().map(|r| r.samples.len()).sum();
    let mut p = clamp(Params {
        beta: start.beta,
        gain: if free[1] { start.gain } else { 0.0 },
        // From a small β_p, not 0: at its bound the gradient alone would have to move it.
        effort: if free[2] { start.effort.max(1.0) } else { 0.0 },
    });
    let mut iterations = 0;
    for _ in 0..100 {
        iterations += 1;
        let (ll, g, h) = newton_terms(model, p, reaches);
        // A parameter held at a bound by its gradient is fixed for this step (an active set), so
        // the others find their best with it there rather than the step being clamped.
        let value = [p.beta, p.gain, p.effort];
        let top = [MAX_BETA, MAX_GAIN, MAX_EFFORT];
        let moving: [bool; 3] = [0, 1, 2].map(|i| {
            free[i] && !(value[i] <= 0.0 && g[i] < 0.0) && !(value[i] >= top[i] && g[i] > 0.0)
        });
        let g = [0, 1, 2].map(|i| if moving[i] { g[i] } else { 0.0 });
        // The Newton step; where the Hessian says nothing, a small step along the gradient.
        let step = newton_step(g, h, moving).unwrap_or(g.map(|x| x * 1e-3));
        let mut scale = 1.0;
        let (next, gained) = loop {
            let q = clamp(Params {
                beta: p.beta + scale * step[0],
                gain: p.gain + scale * step[1],
                effort: p.effort + scale * step[2],
            });
            let lq = log_lik(model, q, reaches);
            if lq >= ll - 1e-12 * ll.abs() || scale < 1e-6 {
                break (q, lq - ll);
            }
            scale *= 0.5;
        };
        let moved = (next.beta - p.beta).abs()
            + (next.gain - p.gain).abs()
            + (next.effort - p.effort).abs();
        p = next;
        // Converged: the parameters stopped moving, or the likelihood stopped rising.
        if moved <= 1e-7 * (1.0 + p.beta + p.gain + p.effort)
            || gained.abs() <= 1e-10 * ll.abs().max(1.0)
        {
            break;
        }
    }
    Fit {
        params: p,
        log_lik: log_lik(model, p, reaches) / samples.max(1) as f64,
        iterations,
        at_bound: p.beta >= MAX_BETA || p.gain >= MAX_GAIN || p.effort >= MAX_EFFORT,
    }
}

/// What K-fold cross-validation found: the held-out scores over all folds, and each fold's fit.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossValidation {
    pub held_out: Scores,
    pub fits: Vec<Fit>,
}

/// Fit on K − 1 folds of `reaches` and score the one left out, K times. Reaches go to folds in an
/// order shuffled by `seed`. `fit_params = false` scores `start` as it is on every fold (the
/// scene's own values, for comparison).
pub fn cross_validate(
    spec: Spec,
    start: Params,
    reaches: &[Reach],
    folds: usize,
    seed: u64,
    fit_params: bool,
) -> CrossValidation {
    let folds = folds.clamp(1, reaches.len().max(1));
    let mut order: Vec<usize> = (0..reaches.len()).collect();
    let mut rng = Rng::new(seed);
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i + 1));
    }
    let mut fold_of = vec![0; reaches.len()];
    for (k, &i) in order.iter().enumerate() {
        fold_of[i] = k % folds;
    }
    let mut held_out = Totals::default();
    let mut fits = vec![];
    for f in 0..folds {
        let split = |held: bool| -> Vec<&Reach> {
            reaches
                .iter()
                .zip(&fold_of)
                .filter(|&(_, &k)| (k == f) == held)
                .map(|(r, _)| r)
                .collect()
        };
        let (train, test) = (split(false), split(true));
        // One fold: score in sample (there is nothing else to fit on).
        let train = if train.is_empty() {
            test.clone()
        } else {
            train
        };
        let model = spec.model;
        let fit = if fit_params {
            fit_refs(spec, start, &train)
        } else {
            Fit {
                params: start,
                log_lik: log_lik(model, start, &train)
                    / train.iter().map(|r| r.samples.len()).sum::<usize>().max(1) as f64,
                iterations: 0,
                at_bound: false,
            }
        };
        held_out.add(totals(model, fit.params, &test));
        fits.push(fit);
    }
    CrossValidation {
        held_out: held_out.scores(),
        fits,
    }
}

/// One model tried by calibration: which, with what, and how it did held out.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    pub model: PredictorModel,
    /// The effort prior fitted with it.
    pub effort: bool,
    /// The heading filter, for the heading model.
    pub tau: Option<f64>,
    /// Fitted per fold (false: the scene's values, as they are).
    pub fitted: bool,
    pub cv: CrossValidation,
}

impl Candidate {
    /// What it is, for people: `heading + prior, tau 0.2 s`, `paper (the scene's values)`.
    pub fn label(&self) -> String {
        let name = match self.effort {
            true => format!("{} + prior", self.model.name()),
            false => self.model.name().to_owned(),
        };
        match (self.fitted, self.tau) {
            (false, _) => format!("{name} (the scene's values)"),
            (true, Some(tau)) => format!("{name}, tau {tau} s"),
            (true, None) => name,
        }
    }

    /// The fitted values, averaged over the folds.
    pub fn mean_params(&self) -> Params {
        let n = self.cv.fits.len().max(1) as f64;
        let mean = |f: fn(&Fit) -> f64| self.cv.fits.iter().map(f).sum::<f64>() / n;
        Params {
            beta: mean(|f| f.params.beta),
            gain: mean(|f| f.params.gain),
            effort: mean(|f| f.params.effort),
        }
    }

    fn mean_accuracy(&self) -> f64 {
        self.cv.held_out.accuracy.iter().sum::<f64>() / 3.0
    }
}

/// The model chosen, and why.
#[derive(Debug)]
pub struct Choice<'a> {
    pub chosen: &'a Candidate,
    pub why: String,
    /// The fitted models left out for losing late accuracy against the paper's, and by how much.
    pub rejected: Vec<String>,
}

/// Calibration's choice. Of the fitted models, those that lose no held-out accuracy against the
/// paper's model (fitted, no effort prior) at 50 % and 75 % of the reach (late in a reach the
/// paper's model is right more often than not, and a robot acts on what it is sure of then); of
/// those, the best mean accuracy at 25, 50 and 75 %, then the best held-out likelihood. The
/// paper's model is always one of them, so a model is chosen whenever it was tried; `None` if not.
pub fn choose(candidates: &[Candidate]) -> Option<Choice<'_>> {
    let paper = candidates
        .iter()
        .find(|r| r.fitted && r.model == PredictorModel::Paper && !r.effort)?;
    let late =
        |r: &Candidate| [1, 2].map(|i| r.cv.held_out.accuracy[i] - paper.cv.held_out.accuracy[i]);
    let mut rejected = vec![];
    let mut kept = vec![];
    for r in candidates.iter().filter(|r| r.fitted) {
        let [at50, at75] = late(r);
        if at50 < 0.0 || at75 < 0.0 {
            rejected.push(format!(
                "{} ({:+.1} points at 50 %, {:+.1} at 75 %)",
                r.label(),
                100.0 * at50,
                100.0 * at75
            ));
        } else {
            kept.push(r);
        }
    }
    let best = kept
        .into_iter()
        .max_by(|a, b| {
            a.mean_accuracy()
                .total_cmp(&b.mean_accuracy())
                .then(a.cv.held_out.log_lik.total_cmp(&b.cv.held_out.log_lik))
        })
        .unwrap_or(paper);
    let a = best.cv.held_out.accuracy;
    let mut why = format!(
        "the best mean held-out accuracy ({:.1} / {:.1} / {:.1} % at 25 / 50 / 75 %, log-likelihood {:.4}) of the models that lose nothing at 50 and 75 % against the paper's",
        100.0 * a[0],
        100.0 * a[1],
        100.0 * a[2],
        best.cv.held_out.log_lik
    );
    if !rejected.is_empty() {
        why += &format!("; left out for losing late: {}", rejected.join(", "));
    }
    Some(Choice {
        chosen: best,
        why,
        rejected,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn candidate(
        model: PredictorModel,
        effort: bool,
        accuracy: [f64; 3],
        log_lik: f64,
    ) -> Candidate {
        Candidate {
            model,
            effort,
            tau: (model == PredictorModel::Heading).then_some(0.2),
            fitted: true,
            cv: CrossValidation {
                held_out: Scores {
                    accuracy,
                    log_lik,
                    ..Scores::default()
                },
                fits: vec![],
            },
        }
    }

    /// The best mean accuracy wins only among the models that lose nothing late against the
    /// paper's; the scene's own values are never chosen; a tie in accuracy goes to likelihood.
    #[test]
    fn the_choice_takes_the_best_model_that_loses_nothing_late() {
        use PredictorModel::{Heading, Paper};
        let paper = candidate(Paper, false, [0.50, 0.70, 0.80], -1.0);
        // Far better early, one point worse at 75 %: out, whatever its mean.
        let early = candidate(Heading, false, [0.90, 0.75, 0.79], -0.5);
        // Better everywhere a little, tied in mean with the next: likelihood decides.
        let steady = candidate(Heading, true, [0.55, 0.72, 0.81], -0.9);
        let likelier = candidate(Paper, true, [0.56, 0.71, 0.81], -0.8);
        let mut own = candidate(Heading, false, [0.99, 0.99, 0.99], 0.0);
        own.fitted = false;
        let all = [own, paper.clone(), early, steady, likelier.clone()];
        let choice = choose(&all).unwrap();
        assert_eq!(choice.chosen, &likelier);
        assert_eq!(choice.rejected.len(), 1);
        assert!(
            choice.rejected[0]
                .starts_with("heading, tau 0.2 s (+5.0 points at 50 %, -1.0 at 75 %)"),
            "{:?}",
            choice.rejected
        );
        assert!(
            choice.why.contains("left out for losing late"),
            "{}",
            choice.why
        );
        // Every fitted model worse late than the paper's: the paper's.
        let worse = candidate(Heading, false, [0.9, 0.69, 0.9], 0.0);
        let both = [worse, paper.clone()];
        let choice = choose(&both).unwrap();
        assert_eq!(choice.chosen, &paper);
        // No paper's model tried: no choice.
        assert!(choose(&[likelier]).is_none());
    }

    fn v(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }

    fn goals() -> Vec<Vec3> {
        vec![v(0.6, -0.2, 0.0), v(0.6, 0.0, 0.0), v(0.6, 0.2, 0.0)]
    }

    /// A straight reach from (1, 0, 0) to goal `g`, bowed sideways by `bow`, then a rest there.
    fn reach(g: usize, bow: f64, t0: f64, at0: usize) -> Vec<LabelledSample> {
        let start = v(1.0, 0.0, 0.0);
        let end = goals()[g];
        (0..=40)
            .map(|k| {
                let s = f64::from(k) / 30.0;
                let tau = s.min(1.0);
                let p = start
                    + (end - start) * tau
                    + v(0.0, bow * (std::f64::consts::PI * tau).sin(), 0.0);
                LabelledSample {
                    at: at0 + k as usize,
                    sample: HandSample {
                        t: t0 + f64::from(k) * 0.03,
                        position: p,
                    },
                    label: Some(g),
                }
            })
            .collect()
    }

    #[test]
    fn a_reach_ends_at_its_arrival_and_fractions_run_to_one() {
        let cfg = PredictorConfig::default();
        let track = reach(2, 0.0, 0.0, 1);
        let rs = reaches(&cfg, &goals(), &track, &[]).unwrap();
        assert_eq!(rs.len(), 1);
        let r = &rs[0];
        assert_eq!((r.goal, r.at), (2, 1));
        // Arrival: the first sample within 6 cm of the goal, before the rest.
        assert!(
            r.samples.len() < 31 && r.samples.len() > 20,
            "{}",
            r.samples.len()
        );
        assert_eq!(r.samples[0].fraction, 0.0);
        assert_eq!(r.samples.last().unwrap().fraction, 1.0);
        let s = score(PredictorModel::Paper, Params::of(&cfg), &rs);
        assert_eq!(s.accuracy[2], 1.0);
    }

    #[test]
    fn bad_tracks_are_errors_that_say_where() {
        let cfg = PredictorConfig::default();
        let mut track = reach(1, 0.0, 0.0, 10);
        track.iter_mut().for_each(|s| s.label = None);
        assert_eq!(
            reaches(&cfg, &goals(), &track, &[]),
            Err(ReachError::NoLabels)
        );
        let mut track = reach(1, 0.0, 0.0, 10);
        for s in &mut track[2..] {
            s.label = Some(0);
        }
        // Goal 1's run has two samples: too short.
        let err = reaches(&cfg, &goals(), &track, &[]).unwrap_err();
        assert!(
            matches!(
                err,
                ReachError::TooShort {
                    at: 10,
                    goal: 1,
                    samples: 2
                }
            ),
            "{err}"
        );
        let err = reaches(&cfg, &goals(), &reach(1, 0.0, 0.0, 10), &[(-1.0, 1)]).unwrap_err();
        assert!(
            matches!(err, ReachError::Achieved { at: 10, goal: 1 }),
            "{err}"
        );
    }

    #[test]
    fn fitting_finds_the_maximum_and_the_heading_model_nests_the_papers() {
        let cfg = PredictorConfig::default();
        let mut reaches_all = vec![];
        for (k, g) in [0, 1, 2, 1, 0, 2, 2, 0, 1].into_iter().enumerate() {
            // Reaches bowed to alternate sides: the path early on points away from the goal.
            let bow = if k % 2 == 0 { 0.12 } else { -0.12 };
            let track = reach(g, bow, 0.0, 1);
            reaches_all.extend(reaches(&cfg, &goals(), &track, &[]).unwrap());
        }
        let paper = fit(
            Spec::new(PredictorModel::Paper, false),
            Params::of(&cfg),
            &reaches_all,
        );
        // The maximum: nudging β either way loses likelihood.
        for d in [-0.5, 0.5] {
            let q = Params {
                beta: paper.params.beta + d,
                ..paper.params
            };
            let s = score(PredictorModel::Paper, q, &reaches_all);
            assert!(
                s.log_lik <= paper.log_lik + 1e-12,
                "{d}: {} > {}",
                s.log_lik,
                paper.log_lik
            );
        }
        let heading = fit(
            Spec::new(PredictorModel::Heading, false),
            Params::of(&cfg),
            &reaches_all,
        );
        assert!(heading.log_lik > paper.log_lik, "{heading:?} vs {paper:?}");
        assert!(heading.params.gain > 0.0);
        let cv = cross_validate(
            Spec::new(PredictorModel::Heading, false),
            Params::of(&cfg),
            &reaches_all,
            3,
            7,
            true,
        );
        assert_eq!(cv.fits.len(), 3);
        assert_eq!(cv.held_out.reaches, reaches_all.len());
    }

    /// Two goals in line from the start, the nearer reached four times in five: path length and
    /// heading cannot tell them apart until the hand stops, the effort prior can, and fitting it
    /// finds β_p > 0 and a better likelihood. The log-likelihood is concave in (β, γ, β_p): every
    /// second difference along a line through the parameter space is ≤ 0.
    #[test]
    fn the_effort_prior_tells_goals_in_line_apart_and_keeps_the_fit_concave() {
        let goals = vec![v(0.6, 0.0, 0.0), v(0.2, 0.0, 0.0)];
        let start = v(1.0, 0.0, 0.0);
        let cfg = PredictorConfig::default();
        let mut all = vec![];
        for k in 0..20 {
            let g = usize::from(k % 5 == 4);
            let end = goals[g];
            let track: Vec<LabelledSample> = (0..=40)
                .map(|j| {
                    let tau = (f64::from(j) / 30.0).min(1.0);
                    let wobble = v(0.0, 0.003 * (f64::from(j + k) * 1.3).sin(), 0.0);
                    LabelledSample {
                        at: j as usize + 1,
                        sample: HandSample {
                            t: f64::from(j) * 0.03,
                            position: start + (end - start) * tau + wobble,
                        },
                        label: Some(g),
                    }
                })
                .collect();
            all.extend(reaches(&cfg, &goals, &track, &[]).unwrap());
        }
        let start_params = Params::of(&cfg);
        let plain = fit(Spec::new(PredictorModel::Paper, false), start_params, &all);
        let prior = fit(Spec::new(PredictorModel::Paper, true), start_params, &all);
        assert_eq!(plain.params.effort, 0.0);
        assert!(prior.params.effort > 0.5, "{prior:?}");
        assert!(
            prior.log_lik > plain.log_lik + 0.05,
            "{prior:?} vs {plain:?}"
        );
        let early = |p: Params| score(PredictorModel::Paper, p, &all).accuracy[0];
        assert!(early(prior.params) >= 0.8, "{}", early(prior.params));
        assert!(early(prior.params) > early(plain.params));
        // Concave: along lines through the fit, in every direction of (β, γ, β_p).
        let refs: Vec<&Reach> = all.iter().collect();
        let at = |p: Params| log_lik(PredictorModel::Heading, p, &refs);
        for dir in [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.6, -0.5, 0.8],
        ] {
            for centre in [
                prior.params,
                Params {
                    beta: 5.0,
                    gain: 2.0,
                    effort: 3.0,
                },
            ] {
                let h = 0.5;
                let moved = |x: f64| Params {
                    beta: centre.beta + x * dir[0],
                    gain: centre.gain + x * dir[1],
                    effort: centre.effort + x * dir[2],
                };
                let second = at(moved(h)) - 2.0 * at(moved(0.0)) + at(moved(-h));
                assert!(second <= 1e-9, "{dir:?} at {centre:?}: {second}");
            }
        }
    }
}
