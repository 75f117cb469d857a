//! The simulated participant.
//!
//! A person at the far side of the table ties a ribbon around every box, in an order of their own:
//!
//! - **Reaches** are minimum-jerk (Flash and Hogan), their durations by Fitts's law,
//!   `T = a + b·log2(1 + D/W)`, with the participant's own `b`: farther reaches start faster and
//!   reach a higher average speed, as people's do (not `T = D / v`). A change
//!   of mind mid-reach adds a second minimum-jerk submovement toward the new box on top of the first
//!   (Flash and Henis), so the hand path stays smooth.
//! - **Choosing the next box** follows a habit drawn per participant (left to right, right to left,
//!   nearest first, or no pattern). A box the robot is at is skipped with the participant's
//!   `avoid_prob`; otherwise they go there and wait.
//! - **Tying** takes the participant's own time per box, with the hand moving a little around the
//!   box. If the tool comes within `flinch_radius` of the hand, they pull back to a stand-off after their
//!   reaction time and wait; the time already spent on the bow is kept.
//! - **Waiting** (hands still, at the stand-off, until the robot leaves the box) is the idle time of
//!   the paper.
//! - Each participant gets a little faster from one trial to the next (`learning`), which is why the
//!   study counterbalances the order of the algorithms.
//!
//! How they treat the robot (`occupy_radius`, `flinch_radius`, `tool_clearance`, `avoid_prob`) is
//! their population's. Their configuration (where they sit, the populations they are drawn from) is the scene's:
//! [`hrc_scene::people`].

use hrc_core::Vec3;
use hrc_core::rng::Rng;
use hrc_scene::people::{HumanConfig, Population, REACH_REFERENCE};
use serde::{Deserialize, Serialize};

/// The order in which a participant likes to take the boxes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Habit {
    Ascending,
    Descending,
    Nearest,
    Unordered,
}

/// One participant's traits, drawn from the population with the study's seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Participant {
    pub id: usize,
    /// The population drawn from.
    pub population: String,
    pub reach_speed: f64,
    /// Fitts's law for this participant's reaches, `T = a + b·log2(1 + D/W)`: `a`, s, and `W`, m
    /// (`b` follows from `reach_speed`: [`Self::reach_time`]).
    pub reach_intercept: f64,
    pub reach_width: f64,
    pub tie_time: f64,
    pub tie_spread: f64,
    pub reaction: f64,
    pub switch_prob: f64,
    pub avoid_prob: f64,
    pub learning: f64,
    pub habit: Habit,
    /// How close the tool must be to a box for this person to see the robot at it, m (0: never).
    pub occupy_radius: f64,
    /// How close the tool must come to the tying hand for this person to pull back, m (0: never).
    pub flinch_radius: f64,
    /// How widely this person's reaches bow around the tool, m (0: straight through).
    pub tool_clearance: f64,
}

impl Participant {
    /// How long this participant's reach of `distance` takes on average, s (Fitts's law), with
    /// the slope `b` that makes a reach of [`REACH_REFERENCE`] take `REACH_REFERENCE / reach_speed`.
    pub fn reach_time(&self, distance: f64) -> f64 {
        let (a, width) = (self.reach_intercept, self.reach_width);
        let bits = (1.0 + REACH_REFERENCE / width).log2();
        let slope = ((REACH_REFERENCE / self.reach_speed - a) / bits).max(0.0);
        a + slope * (1.0 + distance / width).log2()
    }

    /// Participant `id`, from one of the scene's populations (by share), traits drawn from its ranges.
    /// With one population nothing is drawn to choose it, so its participants stay those of a scene
    /// that names none.
    pub fn draw(id: usize, people: &HumanConfig, rng: &mut Rng) -> Self {
        let pop = match &people.populations[..] {
            [only] => only.clone(),
            _ => people.population_at(rng.uniform()),
        };
        Self::draw_from(id, &pop, rng)
    }

    /// Participant `id` of population `pop`.
    pub fn draw_from(id: usize, pop: &Population, rng: &mut Rng) -> Self {
        let mut pick = |r: [f64; 2]| rng.range(r[0], r[1]);
        let reach_speed = pick(pop.reach_speed);
        let tie_time = pick(pop.tie_time);
        let reaction = pick(pop.reaction);
        let switch_prob = pick(pop.switch_prob);
        let avoid_prob = pick(pop.avoid_prob);
        let learning = pick(pop.learning);
        let weights = pop.habits.weights();
        let mut u = rng.uniform() * weights.iter().sum::<f64>();
        let mut habit = Habit::Unordered;
        for (h, w) in [
            Habit::Ascending,
            Habit::Descending,
            Habit::Nearest,
            Habit::Unordered,
        ]
        .into_iter()
        .zip(weights)
        {
            if u < w {
                habit = h;
                break;
            }
            u -= w;
        }
        Self {
            id,
            population: pop.name.clone(),
            reach_speed,
            reach_intercept: pop.reach_intercept,
            reach_width: pop.reach_width,
            tie_time,
            tie_spread: pop.tie_spread,
            reaction,
            switch_prob,
            avoid_prob,
            learning,
            habit,
            occupy_radius: pop.occupy_radius,
            flinch_radius: pop.flinch_radius,
            tool_clearance: pop.tool_clearance,
        }
    }
}

/// What the person can see of the cell this tick.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    pub t: f64,
    /// The robot's tool.
    pub tool: Vec3,
    /// Box top centres.
    pub boxes: &'a [Vec3],
    /// Boxes with a bow already.
    pub tied: &'a [bool],
    /// Boxes another person is working at or heading for.
    pub claimed: &'a [bool],
    /// Boxes task precedence does not allow this person yet (empty: none).
    pub blocked: &'a [bool],
}

impl View<'_> {
    fn blocked(&self, b: usize) -> bool {
        self.blocked.get(b).copied().unwrap_or(false)
    }
    fn robot_at(&self, b: usize, radius: f64) -> bool {
        (self.tool - self.boxes[b]).norm() < radius
    }
}

/// A minimum-jerk submovement: `disp` over `dur` seconds from `t0`, bowed by `arc` at its middle.
#[derive(Clone, Copy, Debug)]
struct Sub {
    t0: f64,
    dur: f64,
    disp: Vec3,
    arc: Vec3,
}

/// A bump that starts and ends with zero value and slope and peaks at 1 midway.
fn bump(tau: f64) -> f64 {
    let tau = tau.clamp(0.0, 1.0);
    16.0 * tau * tau * (1.0 - tau) * (1.0 - tau)
}

fn min_jerk(tau: f64) -> f64 {
    let tau = tau.clamp(0.0, 1.0);
    tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
}

/// A hand motion: a start point plus superposed submovements.
#[derive(Clone, Debug)]
struct Motion {
    start: Vec3,
    subs: Vec<Sub>,
}

impl Motion {
    fn still(at: Vec3) -> Self {
        Self {
            start: at,
            subs: Vec::new(),
        }
    }
    fn at(&self, t: f64) -> Vec3 {
        self.subs.iter().fold(self.start, |p, s| {
            let tau = (t - s.t0) / s.dur;
            p + s.disp * min_jerk(tau) + s.arc * bump(tau)
        })
    }
    fn end(&self) -> Vec3 {
        self.subs.iter().fold(self.start, |p, s| p + s.disp)
    }
    fn finished(&self, t: f64) -> bool {
        self.subs.iter().all(|s| t >= s.t0 + s.dur)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Purpose {
    Tie,
    Wait,
    Rest,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum State {
    Reach {
        target: usize,
        purpose: Purpose,
        switch_at: Option<f64>,
        reconsidered: bool,
    },
    Tie {
        target: usize,
        threat_since: Option<f64>,
    },
    Wait {
        target: usize,
        since: f64,
        free_since: Option<f64>,
        reconsidered: bool,
    },
    Done,
}

/// Something the person finished.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HumanEvent {
    Tied { goal: usize },
    AllTied,
}

/// One simulated person.
#[derive(Clone, Debug)]
pub struct SimHuman {
    who: Participant,
    config: HumanConfig,
    rest: Vec3,
    rng: Rng,
    motion: Motion,
    state: State,
    /// Tying time left per box, once started.
    tie_left: Vec<Option<f64>>,
    tie_scale: f64,
    jitter_phase: f64,
    hand: Vec3,
    last_step: f64,
    /// Waiting with no box to go to because task precedence allows none of those left yet.
    waiting_on_order: bool,
}

impl SimHuman {
    /// Person `index` of the scene (their rest position), as participant `who`, on their `trial`-th
    /// trial (0-based, for learning), with their own random stream.
    pub fn new(
        config: &HumanConfig,
        index: usize,
        who: Participant,
        trial: usize,
        boxes: usize,
        mut rng: Rng,
    ) -> Self {
        let rest = Vec3::from(config.rest[index % config.rest.len()]);
        let tie_scale = (1.0 - who.learning).powi(trial as i32);
        let jitter_phase = rng.range(0.0, std::f64::consts::TAU);
        Self {
            who,
            config: config.clone(),
            rest,
            rng,
            motion: Motion::still(rest),
            state: State::Done,
            tie_left: vec![None; boxes],
            tie_scale,
            jitter_phase,
            hand: rest,
            last_step: 0.0,
            waiting_on_order: false,
        }
        .started()
    }

    fn started(mut self) -> Self {
        // The first decision is made at t = 0 in `step`.
        self.state = State::Wait {
            target: usize::MAX,
            since: 0.0,
            free_since: None,
            reconsidered: true,
        };
        self
    }

    /// The true hand position.
    pub fn hand(&self) -> Vec3 {
        self.hand
    }
    pub fn participant(&self) -> &Participant {
        &self.who
    }
    /// Hands still, waiting for a box (the paper's idle time), or for task precedence to allow one.
    pub fn is_idle(&self) -> bool {
        match self.state {
            State::Wait { target, .. } => target != usize::MAX || self.waiting_on_order,
            _ => false,
        }
    }
    /// The box the person is tying, while they tie.
    pub fn tying_box(&self) -> Option<usize> {
        match self.state {
            State::Tie { target, .. } => Some(target),
            _ => None,
        }
    }
    pub fn is_done(&self) -> bool {
        self.state == State::Done
            || matches!(
                self.state,
                State::Reach {
                    purpose: Purpose::Rest,
                    ..
                }
            )
    }
    /// The box the person is working at or heading for.
    pub fn claim(&self) -> Option<usize> {
        match self.state {
            State::Reach {
                target,
                purpose: Purpose::Tie | Purpose::Wait,
                ..
            }
            | State::Tie { target, .. } => Some(target),
            State::Wait { target, .. } if target != usize::MAX => Some(target),
            _ => None,
        }
    }

    /// Advance to `view.t`; returns what the person finished.
    pub fn step(&mut self, view: &View) -> Option<HumanEvent> {
        let t = view.t;
        let dt = (t - self.last_step).max(0.0);
        self.last_step = t;
        let mut event = None;
        self.state = match self.state {
            State::Wait {
                target: usize::MAX, ..
            } => self.choose_next(view),
            State::Reach {
                target,
                purpose,
                switch_at,
                reconsidered,
            } => self.reaching(view, target, purpose, switch_at, reconsidered),
            State::Wait {
                target,
                since,
                free_since,
                reconsidered,
            } => self.waiting(view, target, since, free_since, reconsidered),
            State::Tie {
                target,
                threat_since,
            } => {
                let (state, done) = self.tying(view, target, threat_since, dt);
                event = done;
                state
            }
            State::Done => State::Done,
        };
        self.hand = match self.state {
            State::Tie { target, .. } => {
                let w = std::f64::consts::TAU * 0.8 * t + self.jitter_phase;
                self.tie_point(view, target)
                    + Vec3::new(0.3 * w.cos(), w.sin(), 0.5 * (2.0 * w).sin())
                        * self.config.tie_jitter
            }
            _ => self.motion.at(t),
        };
        event
    }

    fn tie_point(&self, view: &View, b: usize) -> Vec3 {
        view.boxes[b] + Vec3::from(self.config.tie_offset)
    }
    fn standoff(&self, view: &View, b: usize) -> Vec3 {
        view.boxes[b] + Vec3::from(self.config.standoff_offset)
    }

    fn reach_duration(&mut self, distance: f64) -> f64 {
        let spread = self.rng.range(0.9, 1.1);
        (self.who.reach_time(distance) * spread).max(0.35)
    }

    /// Start a new motion from where the hand is now.
    fn move_to(&mut self, t: f64, to: Vec3, tool: Vec3) {
        let from = self.motion.at(t);
        let dur = self.reach_duration((to - from).norm());
        let arc = self.base_arc(to - from);
        self.motion = Motion {
            start: from,
            subs: vec![Sub {
                t0: t,
                dur,
                disp: to - from,
                arc,
            }],
        };
        self.clear_tool(t, tool);
    }

    /// Redirect the current motion smoothly by superposing a submovement; if the superposed path
    /// would still pass the tool too closely, re-plan from where the hand is instead.
    fn redirect(&mut self, t: f64, to: Vec3, tool: Vec3) {
        let disp = to - self.motion.end();
        let dur = self.reach_duration(disp.norm());
        let arc = self.base_arc(to - self.motion.at(t));
        self.motion.subs.push(Sub {
            t0: t,
            dur,
            disp,
            arc,
        });
        self.clear_tool(t, tool);
        if !self.clears(t, tool) {
            self.motion = Motion::still(self.motion.at(t));
            self.move_to(t, to, tool);
        }
    }

    /// A reach bows toward the body and up, by `reach_arc` for a reach of 0.2 m or more.
    fn base_arc(&self, disp: Vec3) -> Vec3 {
        Vec3::new(1.0, 0.0, 1.0).normalize() * self.config.reach_arc * (disp.norm() / 0.2).min(1.0)
    }

    /// The closest the planned motion comes to the tool from `t` on, and when.
    fn closest_to_tool(&self, t: f64, tool: Vec3) -> (f64, f64) {
        let end = self
            .motion
            .subs
            .iter()
            .map(|s| s.t0 + s.dur)
            .fold(t, f64::max);
        (0..=32)
            .map(|j| t + (end - t) * f64::from(j) / 32.0)
            .map(|ts| ((self.motion.at(ts) - tool).norm(), ts))
            .fold(
                (f64::INFINITY, t),
                |best, x| if x.0 < best.0 { x } else { best },
            )
    }

    /// The planned motion keeps clear of the tool, or ends next to it (at the person's own box,
    /// where bowing cannot help and the person waits or flinches instead).
    fn clears(&self, t: f64, tool: Vec3) -> bool {
        let clearance = self.who.tool_clearance;
        (self.motion.end() - tool).norm() < clearance
            || self.closest_to_tool(t, tool).0 >= clearance
    }

    /// People plan around the arm: bow the newest submovement out until the planned path passes the
    /// tool with `tool_clearance`.
    fn clear_tool(&mut self, t: f64, tool: Vec3) {
        let clearance = self.who.tool_clearance;
        let out = Vec3::new(1.0, 0.0, 1.0).normalize();
        for _ in 0..6 {
            if self.clears(t, tool) {
                return;
            }
            let (gap, at) = self.closest_to_tool(t, tool);
            let Some(last) = self.motion.subs.last_mut() else {
                return;
            };
            let tau = (at - last.t0) / last.dur;
            if !(0.05..0.95).contains(&tau) {
                return;
            }
            last.arc += out * ((clearance - gap) / bump(tau).max(0.25) + 0.01);
        }
    }

    /// Untied, unclaimed boxes in the participant's order of preference.
    fn preferences(&mut self, view: &View, except: Option<usize>) -> Vec<usize> {
        let mut open: Vec<usize> = (0..view.boxes.len())
            .filter(|&b| !view.tied[b] && !view.claimed[b] && !view.blocked(b) && Some(b) != except)
            .collect();
        match self.who.habit {
            Habit::Ascending => {}
            Habit::Descending => open.reverse(),
            Habit::Nearest => {
                let hand = self.motion.at(view.t);
                open.sort_by(|&a, &b| {
                    (view.boxes[a] - hand)
                        .norm()
                        .total_cmp(&(view.boxes[b] - hand).norm())
                });
            }
            Habit::Unordered => self.rng.shuffle(&mut open),
        }
        open
    }

    /// With the participant's `avoid_prob`, another open box the robot is not at, instead of `target`.
    fn avoid_robot(&mut self, view: &View, target: usize) -> Option<usize> {
        if !self.rng.chance(self.who.avoid_prob) {
            return None;
        }
        let radius = self.who.occupy_radius;
        self.preferences(view, Some(target))
            .into_iter()
            .find(|&b| !view.robot_at(b, radius))
    }

    fn reach_to_tie(target: usize) -> State {
        State::Reach {
            target,
            purpose: Purpose::Tie,
            switch_at: None,
            reconsidered: false,
        }
    }

    fn choose_next(&mut self, view: &View) -> State {
        let prefs = self.preferences(view, None);
        self.waiting_on_order = prefs.is_empty()
            && (0..view.boxes.len()).any(|b| !view.tied[b] && !view.claimed[b] && view.blocked(b));
        let Some(&first) = prefs.first() else {
            if view.tied.iter().all(|&x| x) {
                let rest = self.rest;
                self.move_to(view.t, rest, view.tool);
                return State::Reach {
                    target: usize::MAX,
                    purpose: Purpose::Rest,
                    switch_at: None,
                    reconsidered: true,
                };
            }
            // Everything left is someone else's for now: wait where we are.
            return State::Wait {
                target: usize::MAX,
                since: view.t,
                free_since: None,
                reconsidered: true,
            };
        };
        let mut target = first;
        if view.robot_at(first, self.who.occupy_radius)
            && self.rng.chance(self.who.avoid_prob)
            && let Some(&free) = prefs
                .iter()
                .find(|&&b| !view.robot_at(b, self.who.occupy_radius))
        {
            target = free;
        }
        let to = self.tie_point(view, target);
        self.move_to(view.t, to, view.tool);
        let dur = self.motion.subs[0].dur;
        let switch_at = (prefs.len() > 1 && self.rng.chance(self.who.switch_prob))
            .then(|| view.t + dur * self.rng.range(0.3, 0.6));
        State::Reach {
            target,
            purpose: Purpose::Tie,
            switch_at,
            reconsidered: false,
        }
    }

    fn reaching(
        &mut self,
        view: &View,
        target: usize,
        purpose: Purpose,
        switch_at: Option<f64>,
        reconsidered: bool,
    ) -> State {
        let t = view.t;
        if purpose == Purpose::Rest {
            return if self.motion.finished(t) {
                State::Done
            } else {
                State::Reach {
                    target,
                    purpose,
                    switch_at,
                    reconsidered,
                }
            };
        }
        // A change of mind midway.
        if let Some(at) = switch_at
            && t >= at
        {
            let prefs = self.preferences(view, Some(target));
            if let Some(&other) = prefs.first() {
                let to = self.tie_point(view, other);
                self.redirect(t, to, view.tool);
                return State::Reach {
                    target: other,
                    purpose: Purpose::Tie,
                    switch_at: None,
                    reconsidered: false,
                };
            }
        }
        if view.tied[target] {
            return self.choose_next(view);
        }
        // The robot went to our box: go elsewhere, or wait for it.
        if purpose == Purpose::Tie && !reconsidered && view.robot_at(target, self.who.occupy_radius)
        {
            if let Some(free) = self.avoid_robot(view, target) {
                let to = self.tie_point(view, free);
                self.redirect(t, to, view.tool);
                return Self::reach_to_tie(free);
            }
            let to = self.standoff(view, target);
            self.redirect(t, to, view.tool);
            return State::Reach {
                target,
                purpose: Purpose::Wait,
                switch_at: None,
                reconsidered: true,
            };
        }
        if !self.motion.finished(t) {
            return State::Reach {
                target,
                purpose,
                switch_at,
                reconsidered,
            };
        }
        match purpose {
            Purpose::Wait => State::Wait {
                target,
                since: t,
                free_since: None,
                reconsidered,
            },
            _ if view.robot_at(target, self.who.occupy_radius) => {
                let to = self.standoff(view, target);
                self.move_to(t, to, view.tool);
                State::Reach {
                    target,
                    purpose: Purpose::Wait,
                    switch_at: None,
                    reconsidered: true,
                }
            }
            _ => State::Tie {
                target,
                threat_since: None,
            },
        }
    }

    fn waiting(
        &mut self,
        view: &View,
        target: usize,
        since: f64,
        free_since: Option<f64>,
        reconsidered: bool,
    ) -> State {
        let t = view.t;
        if view.tied[target] {
            return self.choose_next(view);
        }
        if view.robot_at(target, self.who.occupy_radius) {
            // After a moment, someone who avoids the robot may take another box instead.
            if !reconsidered && t - since >= self.who.reaction {
                if let Some(free) = self.avoid_robot(view, target) {
                    let to = self.tie_point(view, free);
                    self.move_to(t, to, view.tool);
                    return Self::reach_to_tie(free);
                }
                return State::Wait {
                    target,
                    since,
                    free_since: None,
                    reconsidered: true,
                };
            }
            return State::Wait {
                target,
                since,
                free_since: None,
                reconsidered,
            };
        }
        let free_since = free_since.unwrap_or(t);
        if t - free_since >= self.who.reaction {
            let to = self.tie_point(view, target);
            self.move_to(t, to, view.tool);
            return State::Reach {
                target,
                purpose: Purpose::Tie,
                switch_at: None,
                reconsidered: false,
            };
        }
        State::Wait {
            target,
            since,
            free_since: Some(free_since),
            reconsidered,
        }
    }

    fn tying(
        &mut self,
        view: &View,
        target: usize,
        threat_since: Option<f64>,
        dt: f64,
    ) -> (State, Option<HumanEvent>) {
        let t = view.t;
        let hand = self.tie_point(view, target);
        if (view.tool - hand).norm() < self.who.flinch_radius {
            let since = threat_since.unwrap_or(t);
            if t - since >= self.who.reaction {
                // Pull back and wait for the robot to leave.
                self.motion = Motion::still(self.hand);
                let to = self.standoff(view, target);
                self.move_to(t, to, view.tool);
                return (
                    State::Reach {
                        target,
                        purpose: Purpose::Wait,
                        switch_at: None,
                        reconsidered: true,
                    },
                    None,
                );
            }
            return (
                State::Tie {
                    target,
                    threat_since: Some(since),
                },
                None,
            );
        }
        let left = match self.tie_left[target] {
            Some(left) => left,
            None => {
                let mean = self.who.tie_time * self.tie_scale;
                (mean * (1.0 + self.who.tie_spread * self.rng.normal())).max(0.3 * mean)
            }
        } - dt;
        if left > 0.0 {
            self.tie_left[target] = Some(left);
            return (
                State::Tie {
                    target,
                    threat_since: None,
                },
                None,
            );
        }
        self.tie_left[target] = Some(0.0);
        self.motion = Motion::still(self.hand);
        let mut tied = view.tied.to_vec();
        tied[target] = true;
        let next = self.choose_next(&View {
            tied: &tied,
            ..*view
        });
        let event = if tied.iter().all(|&x| x) {
            HumanEvent::AllTied
        } else {
            HumanEvent::Tied { goal: target }
        };
        (next, Some(event))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boxes() -> Vec<Vec3> {
        [-0.3, -0.1, 0.1, 0.3]
            .iter()
            .map(|&y| Vec3::new(0.6, y, -0.3))
            .collect()
    }

    fn person(seed: u64) -> SimHuman {
        let cfg = HumanConfig::default();
        let mut rng = Rng::new(seed);
        let who = Participant::draw(0, &cfg, &mut rng);
        SimHuman::new(&cfg, 0, who, 0, 4, rng)
    }

    /// Run one person alone with the robot parked far away; returns the tie events and times.
    fn run_alone(h: &mut SimHuman, tool: Vec3) -> Vec<(f64, usize)> {
        let boxes = boxes();
        let mut tied = vec![false; 4];
        let claimed = vec![false; 4];
        let mut events = Vec::new();
        let mut prev = h.hand();
        for k in 0..30_000 {
            let t = f64::from(k) * 0.01;
            let view = View {
                t,
                tool,
                boxes: &boxes,
                tied: &tied,
                claimed: &claimed,
                blocked: &[],
            };
            match h.step(&view) {
                Some(HumanEvent::Tied { goal }) => {
                    tied[goal] = true;
                    events.push((t, goal));
                }
                Some(HumanEvent::AllTied) => {
                    let goal = (0..4).find(|&b| !tied[b]).unwrap();
                    tied[goal] = true;
                    events.push((t, goal));
                }
                None => {}
            }
            // Hands never teleport: at most 3 m/s between ticks.
            assert!((h.hand() - prev).norm() < 0.03, "jump at t={t}");
            prev = h.hand();
            if h.state == State::Done {
                break;
            }
        }
        events
    }

    #[test]
    fn alone_a_person_ties_every_box_once_and_goes_back_to_rest() {
        for seed in 0..20 {
            let mut h = person(seed);
            let events = run_alone(&mut h, Vec3::new(0.0, 0.0, 1.0));
            let mut goals: Vec<usize> = events.iter().map(|e| e.1).collect();
            goals.sort_unstable();
            assert_eq!(goals, vec![0, 1, 2, 3], "seed {seed}");
            let took = events.last().unwrap().0;
            assert!((20.0..90.0).contains(&took), "seed {seed}: {took} s");
            assert!((h.hand() - Vec3::from(HumanConfig::default().rest[0])).norm() < 1e-9);
            assert!(!h.is_idle());
        }
    }

    #[test]
    fn a_robot_parked_on_a_box_makes_people_avoid_it_or_wait() {
        // The tool sits on box 0 for the whole run: nobody may tie box 0 while it is there.
        let boxes = boxes();
        for seed in 0..10 {
            let mut h = person(seed);
            let tied = vec![false; 4];
            let claimed = vec![false; 4];
            for k in 0..6000 {
                let view = View {
                    t: f64::from(k) * 0.01,
                    tool: boxes[0],
                    boxes: &boxes,
                    tied: &tied,
                    claimed: &claimed,
                    blocked: &[],
                };
                if let Some(HumanEvent::Tied { goal }) = h.step(&view) {
                    assert_ne!(goal, 0);
                }
                assert!(
                    (h.hand() - boxes[0]).norm() > 0.08,
                    "seed {seed}: hand at the robot"
                );
            }
        }
    }

    #[test]
    fn participants_are_drawn_from_the_populations_by_share() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/mixed.toml");
        let scene = hrc_scene::Scene::load(&path).unwrap();
        let careless = (0..400)
            .map(|i| {
                Participant::draw(
                    i,
                    &scene.human,
                    &mut Rng::derive(7, "participant", i as u64),
                )
            })
            .filter(|p| {
                assert!(p.population == "careless" || p.population == "cooperative");
                p.population == "careless"
            })
            .inspect(|p| assert_eq!((p.avoid_prob, p.flinch_radius), (0.0, 0.0)))
            .count();
        // A quarter share: 100 of 400 expected, binomial SD 8.7.
        assert!((70..=130).contains(&careless), "{careless} of 400 careless");
    }

    /// Fitts's law: a reach three times as far takes well under three times as long, so its
    /// average speed is higher; the reference reach takes `REACH_REFERENCE / reach_speed`.
    #[test]
    fn farther_reaches_are_faster_and_habits_follow_their_weights() {
        let pop = Population::default();
        let p = Participant::draw_from(0, &pop, &mut Rng::new(3));
        let (near, far) = (p.reach_time(0.2), p.reach_time(0.6));
        assert!(far < 2.0 * near, "{near} {far}");
        assert!(0.6 / far > 0.2 / near);
        assert!((p.reach_time(REACH_REFERENCE) - REACH_REFERENCE / p.reach_speed).abs() < 1e-12);
        let mut nobody_nearest = pop.clone();
        nobody_nearest.habits.nearest = 0.0;
        let drawn: Vec<Habit> = (0..200)
            .map(|i| Participant::draw_from(i, &nobody_nearest, &mut Rng::new(i as u64)).habit)
            .collect();
        assert!(!drawn.contains(&Habit::Nearest));
        for h in [Habit::Ascending, Habit::Descending, Habit::Unordered] {
            let n = drawn.iter().filter(|&&d| d == h).count();
            assert!((45..=90).contains(&n), "{h:?} {n}");
        }
    }

    #[test]
    fn same_seed_same_motion() {
        let mut a = person(3);
        let mut b = person(3);
        let tool = Vec3::new(0.0, 0.0, 1.0);
        assert_eq!(run_alone(&mut a, tool), run_alone(&mut b, tool));
    }
}
