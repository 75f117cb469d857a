//! Human goal prediction (paper §III-A): MaxEnt inverse optimal control with the Laplace
//! approximation of Dragan and Srinivasa, with Euclidean path length as the cost and straight lines
//! as the optimal completions:
//!
//! `log P(g | ξ_{p0→p}) = log P(g) − β·[C(ξ_{p0→p}) + |p − g| − |p0 − g|] − log Z`
//!
//! Each sample costs O(goals): the path length is kept running and `|p0 − g|` is cached per segment.
//!
//! ## Beyond the paper: dwelling is evidence
//!
//! With path length alone, every goal that lies beyond `p` on the line from `p0` gets the same
//! `|p − g| − |p0 − g|`, and a hand that stops at the nearer of two boxes in a row never says which
//! one it stopped for. We add a goal-dependent cost: `κ` (metres of path per second) for every second
//! the hand spends farther than `at_goal_radius` from the goal. While the hand travels it is the same
//! for every goal and cancels; while it rests at a box the evidence for that box grows by `β·κ` nats
//! per second. `dwell_cost = 0` gives the paper's predictor exactly.
//!
//! ## Beyond the paper: where the hand is heading (`model = "heading"`)
//!
//! The path-length cost weighs the whole segment: early in a reach, when little path is behind the
//! hand, it barely separates neighbouring goals. The heading model adds the evidence of where the
//! hand is going *now*: with `v` the hand's velocity (a first-order filter of the samples, time
//! constant `heading_tau`) and `u_g` the unit vector from the hand to goal `g`,
//!
//! `log P(g | ξ) += γ · min(1, |v| / heading_speed) · (v̂ · u_g)`
//!
//! the log-density, up to a constant, of a von Mises–Fisher heading about the direction to the goal,
//! trusted in proportion to speed (a hand at rest has no heading). It is one term per goal per
//! sample, O(goals) like the rest; `heading_gain = 0` gives the paper's belief. `hrc calibrate`
//! fits γ with β ([`crate::calibrate`]).
//!
//! ## Reach segments: what `p0` is
//!
//! A person ties box after box, so one trajectory from the start of the trial would soon say
//! nothing. A **segment** starts when the hand *departs from rest*: it stayed inside a ball of
//! `rest_radius` around where it stopped for at least `rest_dwell` seconds and left the ball. The
//! new `p0` is the mean of the samples taken at rest (noise averages out), and the path so far is
//! the straight line from it. The first sample of a trial also starts a segment.
//!
//! With `early_onset` (ours, off by default) the segment begins as the hand leaves the ball: the
//! reach is scored from where it started moving, not from `depart_distance` later. Until the hand
//! is `depart_distance` away the new segment is provisional: it keeps the old segment's dwell
//! evidence (so a hand busy at a box still says that box), and if the hand comes back within half
//! the rest radius of `p0` the old segment is restored. At `depart_distance` it becomes the reach:
//! the dwell evidence starts again and [`GoalPredictor::segments_started`] counts it. It is off by
//! default because it lost where it was measured: every departure from a rest ball restarts the
//! segment, so a hand that dithers slowly (the noisy-rational walker of `hrc predictor tracks`)
//! loses its path evidence, and on the simulated people the paper's model fell 8.6 points at 50 %
//! of the reach with it (docs/calibration.md). With it off nothing starts before `depart_distance`.
//!
//! Stillness itself does not reset anything: while the person is tying at a box the belief stays on
//! that box, which is exactly what the robot must know. Nor does a hand that leaves its rest ball
//! without going anywhere (tying moves the hands; trackers are noisy): until it is `depart_distance`
//! away the old segment's evidence stands. Removing a goal (it was achieved) renormalises over the
//! rest without starting a segment; the person's next reach does that.
//!
//! ## Bad input
//!
//! Non-finite samples and samples not newer than the last one are rejected with a typed error and
//! leave the state untouched.

use crate::Vec3;
use crate::vexp;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Which evidence the predictor weighs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PredictorModel {
    /// The paper's: path length (and the dwell cost, when `dwell_cost > 0`).
    #[default]
    Paper,
    /// The paper's, plus the evidence of the hand's current heading.
    Heading,
}

impl PredictorModel {
    pub const ALL: [PredictorModel; 2] = [PredictorModel::Paper, PredictorModel::Heading];
    pub fn name(self) -> &'static str {
        match self {
            PredictorModel::Paper => "paper",
            PredictorModel::Heading => "heading",
        }
    }
}

/// Tunables of the predictor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PredictorConfig {
    /// Which evidence: the paper's path length, or that and the hand's heading.
    pub model: PredictorModel,
    /// Rationality β, in 1/m: how sharply the belief follows efficiency. With goals 0.2 m apart,
    /// β = 25/m gives odds of e⁵ ≈ 150:1 once the hand is at a box.
    pub beta: f64,
    /// Radius of the ball the hand must stay in to count as at rest, metres.
    pub rest_radius: f64,
    /// How long the hand must stay at rest before leaving it starts a new segment, seconds.
    pub rest_dwell: f64,
    /// How far from its rest point the hand must get for the departure to count, metres
    /// (more than `rest_radius`).
    pub depart_distance: f64,
    /// κ: the cost, in metres of path per second, of time spent away from a goal (0: the paper's cost).
    pub dwell_cost: f64,
    /// Within this of a goal the hand is at it, for the dwell cost, metres.
    pub at_goal_radius: f64,
    /// Sample gaps longer than this count only this long toward the dwell cost, seconds.
    pub max_gap: f64,
    /// γ, heading model: nats of evidence for a goal dead ahead of a hand moving at `heading_speed`.
    pub heading_gain: f64,
    /// Heading model: from this speed up the heading counts in full; below it, in proportion, m/s.
    pub heading_speed: f64,
    /// Heading model: the time constant of the velocity filter, seconds (0: the last step alone).
    pub heading_tau: f64,
    /// Start a reach's segment as the hand leaves its rest ball, provisionally until it is
    /// `depart_distance` away (false, the default: only then).
    pub early_onset: bool,
    /// β_p, the effort prior, 1/m: each goal's prior is weighted by `exp(−β_p·|p0 − g|)` from
    /// where the reach started, so of two goals in line the nearer is likelier (0: none, the
    /// paper's).
    pub effort_prior: f64,
}

impl Default for PredictorConfig {
    fn default() -> Self {
        Self {
            beta: 25.0,
            rest_radius: 0.04,
            rest_dwell: 0.3,
            depart_distance: 0.08,
            dwell_cost: 0.2,
            at_goal_radius: 0.06,
            max_gap: 0.2,
            model: PredictorModel::Paper,
            heading_gain: 2.0,
            heading_speed: 0.25,
            heading_tau: 0.05,
            effort_prior: 0.0,
            early_onset: false,
        }
    }
}

/// One hand position from a tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandSample {
    /// Seconds on the cell's clock.
    pub t: f64,
    pub position: Vec3,
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum PredictError {
    #[error("hand sample has a non-finite {field} ({value})")]
    NonFinite { field: &'static str, value: f64 },
    #[error("hand sample at t = {t} s is not newer than the last one at t = {last} s")]
    NotNewer { t: f64, last: f64 },
    #[error("goal index {index} is outside the predictor's {len} goals")]
    UnknownGoal { index: usize, len: usize },
    #[error(
        "prior has {got} entries for {want} goals, or an entry that is negative or not finite, or sums to zero"
    )]
    BadPrior { got: usize, want: usize },
    #[error("the predictor's configuration is invalid: {0}")]
    BadConfig(&'static str),
}

/// A probability per goal, in the order the goals were given; achieved (inactive) goals hold 0.
#[derive(Debug, Default, PartialEq)]
pub struct Belief {
    probs: Vec<f64>,
}

/// `clone_from` reuses the buffer: control loops copy beliefs every tick without allocating.
impl Clone for Belief {
    fn clone(&self) -> Self {
        Self {
            probs: self.probs.clone(),
        }
    }
    fn clone_from(&mut self, source: &Self) {
        self.probs.clone_from(&source.probs);
    }
}

impl Belief {
    pub fn from_probs(probs: Vec<f64>) -> Self {
        Self { probs }
    }
    pub fn probs(&self) -> &[f64] {
        &self.probs
    }
    /// Take `probs` as the belief, reusing the buffer.
    pub fn set_probs(&mut self, probs: &[f64]) {
        self.probs.clear();
        self.probs.extend_from_slice(probs);
    }
    pub fn len(&self) -> usize {
        self.probs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.probs.is_empty()
    }
    /// The most likely goal and its probability, if any goal has mass.
    pub fn argmax(&self) -> Option<(usize, f64)> {
        self.probs
            .iter()
            .copied()
            .enumerate()
            .filter(|&(_, p)| p > 0.0)
            .fold(None, |best, (i, p)| match best {
                Some((_, bp)) if bp >= p => best,
                _ => Some((i, p)),
            })
    }
}

/// The terms of one sample's log-posterior, per goal ([`GoalPredictor::evidence`]).
#[derive(Clone, Copy, Debug)]
pub struct Evidence<'a> {
    /// The log-prior of open goals, `-∞` for achieved ones.
    pub log_prior: &'a [f64],
    /// What β multiplies, m.
    pub cost: &'a [f64],
    /// What γ multiplies (heading model), in [-1, 1].
    pub heading: &'a [f64],
    /// What −β_p multiplies: `|p0 − g|`, m.
    pub start: &'a [f64],
}

/// Where the current reach segment started and how far the hand has gone since.
#[derive(Clone, Copy, Debug)]
struct Segment {
    p0: Vec3,
    path: f64,
}

/// Where the hand came to rest, for departure detection.
#[derive(Clone, Copy, Debug)]
struct Rest {
    center: Vec3,
    since: f64,
    sum: Vec3,
    n: u32,
}

impl Rest {
    fn at(p: Vec3, t: f64) -> Self {
        Self {
            center: p,
            since: t,
            sum: p,
            n: 1,
        }
    }
    fn mean(&self) -> Vec3 {
        self.sum / f64::from(self.n)
    }
}

/// The belief over one human's goals, updated per hand sample.
#[derive(Clone, Debug)]
pub struct GoalPredictor {
    config: PredictorConfig,
    goals: Vec<Vec3>,
    /// The goals' coordinates as a structure of arrays, so the per-goal loops vectorise.
    gx: Vec<f64>,
    gy: Vec<f64>,
    gz: Vec<f64>,
    active: Vec<bool>,
    log_prior: Vec<f64>,
    /// The log-prior of active goals, −∞ for the others: the per-goal loop needs no branch.
    log_prior_active: Vec<f64>,
    /// `|p0 − g|` for the current segment.
    start_dist: Vec<f64>,
    /// Seconds of the current segment spent away from each goal.
    away: Vec<f64>,
    /// `|p − g|` for the last sample.
    dist: Vec<f64>,
    /// Unnormalised log-posterior scratch.
    log_post: Vec<f64>,
    /// Heading model: `min(1, |v| / heading_speed) · (v̂ · u_g)` for the last sample.
    heading: Vec<f64>,
    /// Heading model: the filtered hand velocity, m/s.
    velocity: Vec3,
    /// Seconds since the previous sample (capped), still to add to `away` where the hand is away.
    dt: f64,
    belief: Belief,
    segment: Option<Segment>,
    rest: Option<Rest>,
    /// Where the hand rested before it left its rest ball: the next segment's `p0` once the hand is
    /// `depart_distance` away from it.
    departing_from: Option<Vec3>,
    /// While a provisional segment runs (`early_onset`): the committed segment it replaced, to
    /// restore if the hand comes back.
    pending: Option<(Segment, Vec<f64>)>,
    last: Option<HandSample>,
    segments_started: u64,
}

impl GoalPredictor {
    /// A predictor over `goals` with a uniform prior.
    pub fn new(config: PredictorConfig, goals: Vec<Vec3>) -> Result<Self, PredictError> {
        let n = goals.len();
        Self::with_prior(config, goals, vec![1.0; n])
    }

    /// A predictor with a prior (any positive weights; normalised here).
    pub fn with_prior(
        config: PredictorConfig,
        goals: Vec<Vec3>,
        prior: Vec<f64>,
    ) -> Result<Self, PredictError> {
        if !(config.beta.is_finite() && config.beta >= 0.0) {
            return Err(PredictError::BadConfig(
                "beta must be finite and non-negative",
            ));
        }
        if !(config.rest_radius.is_finite() && config.rest_radius > 0.0) {
            return Err(PredictError::BadConfig("rest_radius must be positive"));
        }
        if !(config.depart_distance.is_finite() && config.depart_distance >= config.rest_radius) {
            return Err(PredictError::BadConfig(
                "depart_distance must be at least rest_radius",
            ));
        }
        let non_negative = [
            config.rest_dwell,
            config.dwell_cost,
            config.at_goal_radius,
            config.max_gap,
            config.heading_gain,
            config.heading_speed,
            config.heading_tau,
            config.effort_prior,
        ];
        if !non_negative.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Err(PredictError::BadConfig(
                "rest_dwell, dwell_cost, at_goal_radius, max_gap, effort_prior and the heading's gain, speed and tau must be finite and non-negative",
            ));
        }
        if !(config.rest_dwell.is_finite() && config.rest_dwell >= 0.0) {
            return Err(PredictError::BadConfig("rest_dwell must be non-negative"));
        }
        let n = goals.len();
        let total: f64 = prior.iter().sum();
        if prior.len() != n
            || prior.iter().any(|p| !p.is_finite() || *p < 0.0)
            || (n > 0 && total <= 0.0)
        {
            return Err(PredictError::BadPrior {
                got: prior.len(),
                want: n,
            });
        }
        if let Some(g) = goals.iter().find(|g| !g.iter().all(|c| c.is_finite())) {
            return Err(PredictError::NonFinite {
                field: "goal position",
                value: g
                    .iter()
                    .copied()
                    .find(|c| !c.is_finite())
                    .unwrap_or(f64::NAN),
            });
        }
        let log_prior: Vec<f64> = prior.iter().map(|p| (p / total).ln()).collect();
        let mut me = Self {
            config,
            gx: goals.iter().map(|g| g.x).collect(),
            gy: goals.iter().map(|g| g.y).collect(),
            gz: goals.iter().map(|g| g.z).collect(),
            active: vec![true; n],
            log_prior_active: log_prior.clone(),
            log_prior,
            start_dist: vec![0.0; n],
            away: vec![0.0; n],
            dist: vec![0.0; n],
            log_post: vec![0.0; n],
            heading: vec![0.0; n],
            velocity: Vec3::zeros(),
            dt: 0.0,
            belief: Belief {
                probs: vec![0.0; n],
            },
            goals,
            segment: None,
            rest: None,
            departing_from: None,
            pending: None,
            last: None,
            segments_started: 0,
        };
        me.recompute();
        Ok(me)
    }

    pub fn config(&self) -> &PredictorConfig {
        &self.config
    }
    pub fn belief(&self) -> &Belief {
        &self.belief
    }
    pub fn goals(&self) -> &[Vec3] {
        &self.goals
    }
    pub fn is_active(&self, goal: usize) -> bool {
        self.active.get(goal).copied().unwrap_or(false)
    }
    /// The last accepted sample.
    pub fn last_sample(&self) -> Option<HandSample> {
        self.last
    }
    /// How many reach segments have started (the first sample starts one).
    pub fn segments_started(&self) -> u64 {
        self.segments_started
    }
    /// Where the current segment started, if any sample was seen.
    pub fn segment_start(&self) -> Option<Vec3> {
        self.segment.map(|s| s.p0)
    }

    /// Take one hand sample and return the updated belief.
    pub fn observe(&mut self, sample: HandSample) -> Result<&Belief, PredictError> {
        validate(&sample)?;
        let p = sample.position;
        match (self.last, self.segment, self.rest) {
            (Some(last), Some(mut seg), Some(mut rest)) => {
                if sample.t <= last.t {
                    return Err(PredictError::NotNewer {
                        t: sample.t,
                        last: last.t,
                    });
                }
                seg.path += (p - last.position).norm();
                self.measure(p);
                let step = sample.t - last.t;
                self.dt = step.min(self.config.max_gap);
                if self.config.model == PredictorModel::Heading {
                    self.track_heading(p, (p - last.position) / step, step);
                }
                let mut left_rest = None;
                if (p - rest.center).norm() <= self.config.rest_radius {
                    rest.sum += p;
                    rest.n += 1;
                } else {
                    if last.t - rest.since >= self.config.rest_dwell && rest.n > 1 {
                        self.departing_from = Some(rest.mean());
                        left_rest = self.departing_from;
                    }
                    rest = Rest::at(p, sample.t);
                }
                self.rest = Some(rest);
                self.segment = Some(seg);
                if let Some(p0) = left_rest
                    && self.config.early_onset
                {
                    self.begin_provisional(p0, (p - p0).norm());
                }
                if let Some(p0) = self.departing_from {
                    let from = (p - p0).norm();
                    if from > self.config.depart_distance {
                        self.departing_from = None;
                        match self.pending.take() {
                            // The provisional segment was the reach.
                            Some(_) => self.commit_segment(),
                            None => self.start_segment(p0, from),
                        }
                    } else if from <= 0.5 * self.config.rest_radius
                        && let Some((old, start_dist)) = self.pending.take()
                    {
                        // Back where it rested: not a reach.
                        self.segment = Some(old);
                        self.start_dist = start_dist;
                    }
                }
            }
            _ => {
                self.measure(p);
                self.start_segment(p, 0.0);
                self.rest = Some(Rest::at(p, sample.t));
            }
        }
        self.last = Some(sample);
        self.recompute();
        Ok(&self.belief)
    }

    /// Mark a goal achieved: it drops out and the belief renormalises over the rest.
    pub fn remove_goal(&mut self, goal: usize) -> Result<&Belief, PredictError> {
        self.set_active(goal, false)
    }

    /// Bring a goal back (or take it out); the belief renormalises.
    pub fn set_active(&mut self, goal: usize, active: bool) -> Result<&Belief, PredictError> {
        let len = self.goals.len();
        let slot = self
            .active
            .get_mut(goal)
            .ok_or(PredictError::UnknownGoal { index: goal, len })?;
        if *slot != active {
            *slot = active;
            self.log_prior_active[goal] = if active {
                self.log_prior[goal]
            } else {
                f64::NEG_INFINITY
            };
            self.recompute();
        }
        Ok(&self.belief)
    }

    /// The unnormalised log-posterior of every active goal (`-∞` for inactive ones), for tests and tools.
    pub fn log_posterior(&self) -> &[f64] {
        &self.log_post
    }

    fn measure(&mut self, p: Vec3) {
        vexp::distances(
            [p.x, p.y, p.z],
            &self.gx,
            &self.gy,
            &self.gz,
            &mut self.dist,
        );
    }

    /// Heading model: filter the velocity (a gap longer than `max_gap` restarts the filter) and
    /// take each goal's heading term. Branch-free over the goals' arrays, like the rest.
    fn track_heading(&mut self, p: Vec3, step_velocity: Vec3, step: f64) {
        let tau = self.config.heading_tau;
        let alpha = if step > self.config.max_gap || tau == 0.0 {
            1.0
        } else {
            1.0 - (-step / tau).exp()
        };
        self.velocity += (step_velocity - self.velocity) * alpha;
        let speed = self.velocity.norm();
        let weight = match self.config.heading_speed {
            s if s > 0.0 => (speed / s).min(1.0),
            _ => 1.0,
        };
        // The unit heading, scaled by how much it counts; a hand at rest has none.
        let u = if speed > 1e-9 {
            self.velocity * (weight / speed)
        } else {
            Vec3::zeros()
        };
        let lanes = self
            .heading
            .iter_mut()
            .zip(&self.dist)
            .zip(self.gx.iter().zip(&self.gy).zip(&self.gz));
        for ((h, &d), ((gx, gy), gz)) in lanes {
            let along = (gx - p.x) * u.x + (gy - p.y) * u.y + (gz - p.z) * u.z;
            *h = if d > 1e-9 { along / d } else { 0.0 };
        }
    }

    /// The evidence behind the belief, per goal:
    /// `log_post = log_prior − β·cost + γ·heading − β_p·start`, with
    /// `cost = path + |p − g| − |p0 − g| + κ·away` and `start = |p0 − g|` (what `hrc calibrate`
    /// fits β, γ and β_p on). `heading` is all zeros unless the model is the heading model. Before
    /// the first sample the cost and start are 0.
    pub fn evidence<'a>(&'a self, cost: &'a mut Vec<f64>) -> Evidence<'a> {
        cost.clear();
        match self.segment {
            Some(seg) if self.last.is_some() => cost.extend(
                self.dist
                    .iter()
                    .zip(&self.start_dist)
                    .zip(&self.away)
                    .map(|((d, s), a)| seg.path + d - s + self.config.dwell_cost * a),
            ),
            _ => cost.resize(self.goals.len(), 0.0),
        }
        Evidence {
            log_prior: &self.log_prior_active,
            cost,
            heading: &self.heading,
            start: &self.start_dist,
        }
    }

    fn start_segment(&mut self, p0: Vec3, path: f64) {
        let (x, y, z) = (&self.gx, &self.gy, &self.gz);
        vexp::distances([p0.x, p0.y, p0.z], x, y, z, &mut self.start_dist);
        self.segment = Some(Segment { p0, path });
        self.commit_segment();
    }

    /// The segment in place is a reach: its dwell evidence starts from nothing, and it counts.
    fn commit_segment(&mut self) {
        self.away.iter_mut().for_each(|a| *a = 0.0);
        self.dt = 0.0;
        self.segments_started += 1;
    }

    /// A segment from `p0` as the hand leaves its rest ball, keeping the dwell evidence; the
    /// committed one is kept to restore (one kept, however many provisional ones follow).
    fn begin_provisional(&mut self, p0: Vec3, path: f64) {
        if self.pending.is_none()
            && let Some(seg) = self.segment
        {
            self.pending = Some((seg, self.start_dist.clone()));
        }
        let (x, y, z) = (&self.gx, &self.gy, &self.gz);
        vexp::distances([p0.x, p0.y, p0.z], x, y, z, &mut self.start_dist);
        self.segment = Some(Segment { p0, path });
    }

    /// The belief from the segment so far. Every per-goal loop is branch-free over arrays (the
    /// distances of the last sample are the ones [`Self::measure`] took) and the exponential is
    /// [`vexp::exp`], so the compiler vectorises all of it. The time away from each goal grows by
    /// the last step's `dt` here, once, and only on a new sample.
    fn recompute(&mut self) {
        let max = match self.segment {
            Some(seg) if self.last.is_some() => vexp::log_posterior(
                &mut self.log_post,
                &self.log_prior_active,
                &self.dist,
                &self.start_dist,
                &mut self.away,
                vexp::Terms {
                    dt: std::mem::take(&mut self.dt),
                    radius: self.config.at_goal_radius,
                    path: seg.path,
                    beta: self.config.beta,
                    kappa: self.config.dwell_cost,
                    effort: self.config.effort_prior,
                },
            ),
            _ => {
                self.log_post.copy_from_slice(&self.log_prior_active);
                vexp::max(&self.log_post)
            }
        };
        let max = if self.config.model == PredictorModel::Heading && self.last.is_some() {
            let gain = self.config.heading_gain;
            for (lp, h) in self.log_post.iter_mut().zip(&self.heading) {
                *lp += gain * h;
            }
            vexp::max(&self.log_post)
        } else {
            max
        };
        // Normalise: exp(lp − max), then divide by the sum.
        if max == f64::NEG_INFINITY {
            self.belief.probs.iter_mut().for_each(|p| *p = 0.0);
            return;
        }
        let sum = vexp::exp_shifted_sum(&self.log_post, max, &mut self.belief.probs);
        vexp::scale(&mut self.belief.probs, 1.0 / sum);
    }
}

fn validate(s: &HandSample) -> Result<(), PredictError> {
    let fields = [
        ("t", s.t),
        ("x", s.position.x),
        ("y", s.position.y),
        ("z", s.position.z),
    ];
    match fields.into_iter().find(|(_, v)| !v.is_finite()) {
        Some((field, value)) => Err(PredictError::NonFinite { field, value }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }
    fn sample(t: f64, p: Vec3) -> HandSample {
        HandSample { t, position: p }
    }

    /// The paper's Fig. 3: the hand moves from p0 towards g1; g2 lies off to the side.
    #[test]
    fn fig3_hand_computed_case() {
        let g1 = v(1.0, 0.0, 0.0);
        let g2 = v(1.0, 1.0, 0.0);
        let cfg = PredictorConfig {
            beta: 2.0,
            dwell_cost: 0.0,
            ..Default::default()
        };
        let mut pr = GoalPredictor::new(cfg, vec![g1, g2]).unwrap();
        pr.observe(sample(0.0, v(0.0, 0.0, 0.0))).unwrap();
        let b = pr.observe(sample(0.1, v(0.5, 0.0, 0.0))).unwrap().clone();
        // By hand: C(ξ) = 0.5. g1: 0.5 + 0.5 − 1 = 0. g2: 0.5 + √(0.25 + 1) − √2.
        let c2: f64 = 0.5 + 1.25f64.sqrt() - 2f64.sqrt();
        let p1 = 1.0 / (1.0 + (-2.0 * c2).exp());
        assert!(
            (b.probs()[0] - p1).abs() < 1e-12,
            "{} vs {p1}",
            b.probs()[0]
        );
        assert!((b.probs()[1] - (1.0 - p1)).abs() < 1e-12);
        assert!(b.probs()[0] > b.probs()[1]);
    }

    #[test]
    fn moving_straight_at_a_goal_raises_it_monotonically() {
        let goals = vec![
            v(0.6, -0.3, -0.3),
            v(0.6, -0.1, -0.3),
            v(0.6, 0.1, -0.3),
            v(0.6, 0.3, -0.3),
        ];
        let start = v(1.05, 0.0, -0.25);
        for target in 0..goals.len() {
            let mut pr = GoalPredictor::new(PredictorConfig::default(), goals.clone()).unwrap();
            let mut prev = 0.0;
            for k in 0..=30 {
                let s = f64::from(k) / 30.0;
                let p = start + (goals[target] - start) * s;
                let b = pr.observe(sample(f64::from(k) / 30.0, p)).unwrap();
                let sum: f64 = b.probs().iter().sum();
                assert!((sum - 1.0).abs() < 1e-12);
                if k > 0 {
                    assert!(
                        b.probs()[target] >= prev - 1e-12,
                        "goal {target} fell at step {k}"
                    );
                }
                prev = b.probs()[target];
            }
            assert!(prev > 0.9, "goal {target} only {prev} at arrival");
        }
    }

    #[test]
    fn beta_scales_confidence_and_zero_beta_is_the_prior() {
        let goals = vec![v(1.0, 0.0, 0.0), v(1.0, 1.0, 0.0)];
        let run = |beta: f64| {
            let mut pr = GoalPredictor::new(
                PredictorConfig {
                    beta,
                    dwell_cost: 0.0,
                    ..Default::default()
                },
                goals.clone(),
            )
            .unwrap();
            pr.observe(sample(0.0, Vec3::zeros())).unwrap();
            pr.observe(sample(0.1, v(0.5, 0.0, 0.0))).unwrap().probs()[0]
        };
        assert_eq!(run(0.0), 0.5);
        let (lo, mid, hi) = (run(1.0), run(5.0), run(50.0));
        assert!(
            0.5 < lo && lo < mid && mid < hi && hi <= 1.0,
            "{lo} {mid} {hi}"
        );
        // log-odds are linear in β.
        let lodds = |p: f64| (p / (1.0 - p)).ln();
        assert!((lodds(mid) - 5.0 * lodds(lo)).abs() < 1e-9);
    }

    #[test]
    fn removing_a_goal_renormalises_over_the_rest() {
        let goals = vec![v(1.0, 0.0, 0.0), v(1.0, 0.5, 0.0), v(1.0, -0.5, 0.0)];
        let mut pr = GoalPredictor::new(PredictorConfig::default(), goals).unwrap();
        pr.observe(sample(0.0, Vec3::zeros())).unwrap();
        let before = pr.observe(sample(0.1, v(0.3, 0.1, 0.0))).unwrap().clone();
        let after = pr.remove_goal(0).unwrap().clone();
        assert_eq!(after.probs()[0], 0.0);
        let rest = before.probs()[1] + before.probs()[2];
        assert!((after.probs()[1] - before.probs()[1] / rest).abs() < 1e-12);
        assert!((after.probs().iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(matches!(
            pr.remove_goal(9),
            Err(PredictError::UnknownGoal { index: 9, len: 3 })
        ));
        pr.remove_goal(1).unwrap();
        pr.remove_goal(2).unwrap();
        assert!(pr.belief().probs().iter().all(|&p| p == 0.0));
        assert_eq!(pr.belief().argmax(), None);
    }

    #[test]
    fn non_finite_and_stale_samples_are_rejected_and_change_nothing() {
        let mut pr = GoalPredictor::new(
            PredictorConfig::default(),
            vec![v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)],
        )
        .unwrap();
        pr.observe(sample(1.0, Vec3::zeros())).unwrap();
        pr.observe(sample(1.1, v(0.2, 0.0, 0.0))).unwrap();
        let before = pr.belief().clone();
        let bad = [
            sample(f64::NAN, v(0.3, 0.0, 0.0)),
            sample(1.2, v(f64::NAN, 0.0, 0.0)),
            sample(1.2, v(0.0, f64::INFINITY, 0.0)),
            sample(1.2, v(0.0, 0.0, f64::NEG_INFINITY)),
        ];
        for s in bad {
            assert!(
                matches!(pr.observe(s), Err(PredictError::NonFinite { .. })),
                "{s:?}"
            );
        }
        assert_eq!(
            pr.observe(sample(1.1, v(0.0, 1.0, 0.0))),
            Err(PredictError::NotNewer { t: 1.1, last: 1.1 })
        );
        assert!(matches!(
            pr.observe(sample(0.5, v(0.0, 1.0, 0.0))),
            Err(PredictError::NotNewer { .. })
        ));
        assert_eq!(pr.belief(), &before);
        assert_eq!(pr.last_sample().unwrap().t, 1.1);
    }

    #[test]
    fn departure_from_rest_starts_a_new_segment_but_rest_does_not() {
        let goals = vec![v(0.6, -0.1, -0.3), v(0.6, 0.1, -0.3)];
        let mut pr = GoalPredictor::new(PredictorConfig::default(), goals.clone()).unwrap();
        let start = v(1.0, 0.0, -0.3);
        let mut t = 0.0;
        for k in 0..=30 {
            let p = start + (goals[0] - start) * (f64::from(k) / 30.0);
            pr.observe(sample(t, p)).unwrap();
            t += 1.0 / 30.0;
        }
        assert_eq!(pr.segments_started(), 1);
        // Tying at goal 0 for two seconds: still one segment, belief stays on goal 0.
        for k in 0..60 {
            let jitter = v(0.0, 0.005 * (f64::from(k)).sin(), 0.0);
            let b = pr.observe(sample(t, goals[0] + jitter)).unwrap();
            assert!(b.probs()[0] > 0.9);
            t += 1.0 / 30.0;
        }
        assert_eq!(pr.segments_started(), 1);
        // Departure towards goal 1: a new segment from the rest point; goal 1 takes over quickly.
        for k in 1..=10 {
            let p = goals[0] + (goals[1] - goals[0]) * (f64::from(k) / 10.0);
            pr.observe(sample(t, p)).unwrap();
            t += 1.0 / 30.0;
        }
        assert_eq!(pr.segments_started(), 2);
        assert!((pr.segment_start().unwrap() - goals[0]).norm() < 0.01);
        assert!(pr.belief().probs()[1] > 0.95);
    }

    /// With `early_onset` the reach's segment is in place as soon as the hand leaves its rest ball
    /// (4 cm), from where it rested; without it the old segment holds until the hand is 8 cm
    /// away. A hand that comes back puts the old segment back.
    #[test]
    fn a_reach_begins_when_the_hand_leaves_rest() {
        let goals = vec![v(0.6, -0.1, -0.3), v(0.6, 0.1, -0.3), v(0.6, 0.3, -0.3)];
        let rest = v(1.0, 0.0, -0.3);
        let run = |early_onset: bool, back: bool| {
            let cfg = PredictorConfig {
                early_onset,
                ..Default::default()
            };
            let mut pr = GoalPredictor::new(cfg, goals.clone()).unwrap();
            let mut t = 0.0;
            for k in 0..=30 {
                let p = rest + (goals[0] - rest) * (f64::from(k) / 30.0);
                pr.observe(sample(t, p)).unwrap();
                t += 1.0 / 30.0;
            }
            for _ in 0..30 {
                pr.observe(sample(t, goals[0])).unwrap();
                t += 1.0 / 30.0;
            }
            // 6 cm toward goal 1, then (maybe) back.
            let mut path: Vec<f64> = (1..=6).map(|k| 0.01 * f64::from(k)).collect();
            if back {
                path.extend([0.04, 0.02, 0.0, 0.0]);
            }
            for y in path {
                pr.observe(sample(t, goals[0] + v(0.0, y, 0.0))).unwrap();
                t += 1.0 / 30.0;
            }
            (pr.segment_start().unwrap(), pr.segments_started())
        };
        let (early, n) = run(true, false);
        assert!((early - goals[0]).norm() < 0.01, "{early}");
        // Provisional: counted only at 8 cm.
        assert_eq!(n, 1);
        let (late, _) = run(false, false);
        assert!((late - rest).norm() < 1e-9, "{late}");
        let (back, n) = run(true, true);
        assert!((back - rest).norm() < 1e-9, "{back}");
        assert_eq!(n, 1);
    }

    #[test]
    fn resting_at_the_nearer_of_two_collinear_goals_is_evidence_for_it() {
        // Boxes in a row: from box 0 to box 1, box 2 lies beyond on the same line.
        let goals = vec![v(0.6, -0.1, -0.3), v(0.6, 0.1, -0.3), v(0.6, 0.3, -0.3)];
        let run = |dwell_cost: f64| {
            let mut pr = GoalPredictor::new(
                PredictorConfig {
                    dwell_cost,
                    ..Default::default()
                },
                goals.clone(),
            )
            .unwrap();
            let mut t = 0.0;
            for k in 0..=20 {
                pr.observe(sample(
                    t,
                    goals[0] + (goals[1] - goals[0]) * (f64::from(k) / 20.0),
                ))
                .unwrap();
                t += 1.0 / 30.0;
            }
            let arrival = pr.belief().probs()[1];
            for _ in 0..30 {
                pr.observe(sample(t, goals[1])).unwrap();
                t += 1.0 / 30.0;
            }
            (arrival, pr.belief().probs()[1])
        };
        let (arrive_paper, after_paper) = run(0.0);
        assert!((arrive_paper - 0.5).abs() < 0.02, "{arrive_paper}");
        assert!(
            (after_paper - arrive_paper).abs() < 1e-12,
            "the paper's cost learns nothing from dwelling"
        );
        let (_, after) = run(0.2);
        // One second at the box: β·κ·1 s = 5 nats of evidence.
        assert!(after > 0.99, "{after}");
    }

    #[test]
    fn hands_busy_at_a_box_keep_the_belief_on_it() {
        // Tying moves the hand by a few centimetres; excursions out of the rest ball are not reaches.
        let goals = vec![v(0.6, -0.1, -0.3), v(0.6, 0.1, -0.3), v(0.6, 0.3, -0.3)];
        let mut pr = GoalPredictor::new(PredictorConfig::default(), goals.clone()).unwrap();
        let start = v(1.0, 0.0, -0.3);
        let mut t = 0.0;
        for k in 0..=30 {
            pr.observe(sample(
                t,
                start + (goals[2] - start) * (f64::from(k) / 30.0),
            ))
            .unwrap();
            t += 1.0 / 30.0;
        }
        for k in 0..900 {
            let w = f64::from(k) * 0.7;
            let wobble = v(
                0.01 * w.cos(),
                0.045 * (w * 0.3).sin(),
                0.01 * (w * 1.7).sin(),
            );
            let b = pr.observe(sample(t, goals[2] + wobble)).unwrap();
            assert!(b.probs()[2] > 0.8, "sample {k}: {:?}", b.probs());
            t += 1.0 / 30.0;
        }
        assert_eq!(pr.segments_started(), 1);
    }

    #[test]
    fn the_heading_model_with_no_gain_is_the_papers_to_the_bit() {
        let goals = vec![v(0.6, -0.1, -0.3), v(0.6, 0.1, -0.3), v(0.6, 0.3, -0.3)];
        let heading = PredictorConfig {
            model: PredictorModel::Heading,
            heading_gain: 0.0,
            ..Default::default()
        };
        let mut a = GoalPredictor::new(PredictorConfig::default(), goals.clone()).unwrap();
        let mut b = GoalPredictor::new(heading, goals).unwrap();
        for k in 0..40 {
            let s = f64::from(k) / 39.0;
            let p = sample(f64::from(k) / 30.0, v(1.0 - 0.4 * s, 0.15 * s * s, -0.25));
            assert_eq!(a.observe(p).unwrap().probs(), b.observe(p).unwrap().probs());
        }
    }

    #[test]
    fn the_heading_model_sees_a_turn_the_path_length_does_not_yet() {
        let a = v(0.6, -0.1, -0.3);
        let b = v(0.6, 0.1, -0.3);
        let heading = PredictorConfig {
            model: PredictorModel::Heading,
            ..Default::default()
        };
        let mut paper = GoalPredictor::new(PredictorConfig::default(), vec![a, b]).unwrap();
        let mut ours = GoalPredictor::new(heading, vec![a, b]).unwrap();
        // Toward a for 10 samples, then turning toward b for 4.
        let start = v(1.0, 0.0, -0.28);
        let bend = start + (a - start) * 0.4;
        let mut t = 0.0;
        let mut last = (Belief::default(), Belief::default());
        for k in 0..=14 {
            let p = if k <= 10 {
                start + (bend - start) * (f64::from(k) / 10.0)
            } else {
                bend + (b - bend) * (f64::from(k - 10) * 0.05)
            };
            t += 1.0 / 30.0;
            last.0 = paper.observe(sample(t, p)).unwrap().clone();
            last.1 = ours.observe(sample(t, p)).unwrap().clone();
        }
        assert_eq!(last.0.argmax().map(|g| g.0), Some(0), "{last:?}");
        assert_eq!(last.1.argmax().map(|g| g.0), Some(1), "{last:?}");
    }

    #[test]
    fn prior_is_used_and_bad_priors_rejected() {
        let goals = vec![v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)];
        let pr =
            GoalPredictor::with_prior(PredictorConfig::default(), goals.clone(), vec![3.0, 1.0])
                .unwrap();
        assert!((pr.belief().probs()[0] - 0.75).abs() < 1e-12);
        for bad in [
            vec![1.0],
            vec![-1.0, 2.0],
            vec![0.0, 0.0],
            vec![f64::NAN, 1.0],
        ] {
            assert!(
                GoalPredictor::with_prior(PredictorConfig::default(), goals.clone(), bad).is_err()
            );
        }
        let bad_cfg = PredictorConfig {
            beta: f64::NAN,
            ..Default::default()
        };
        assert!(matches!(
            GoalPredictor::new(bad_cfg, goals),
            Err(PredictError::BadConfig(_))
        ));
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #[test]
            fn probabilities_always_form_a_distribution(
                goals in prop::collection::vec((-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64), 1..12),
                path in prop::collection::vec((-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64), 1..40),
                beta in 0.0..200.0f64,
                removed in prop::collection::vec(any::<prop::sample::Index>(), 0..4),
            ) {
                let goals: Vec<Vec3> = goals.into_iter().map(|(x, y, z)| v(x, y, z)).collect();
                let n = goals.len();
                let mut pr = GoalPredictor::new(PredictorConfig { beta, ..Default::default() }, goals).unwrap();
                for ix in &removed {
                    let _ = pr.remove_goal(ix.index(n));
                }
                let active = (0..n).filter(|&i| pr.is_active(i)).count();
                for (k, (x, y, z)) in path.into_iter().enumerate() {
                    let b = pr.observe(sample(k as f64 * 0.033, v(x, y, z))).unwrap().clone();
                    let sum: f64 = b.probs().iter().sum();
                    prop_assert!(b.probs().iter().all(|p| p.is_finite() && *p >= 0.0));
                    if active > 0 {
                        prop_assert!((sum - 1.0).abs() < 1e-9, "sum {}", sum);
                    } else {
                        prop_assert_eq!(sum, 0.0);
                    }
                    for i in 0..n {
                        if !pr.is_active(i) { prop_assert_eq!(b.probs()[i], 0.0); }
                    }
                }
            }
        }
    }
}
