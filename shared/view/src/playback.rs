//! A recording played into a [`Model`]: a cursor over its samples in time order, played at a chosen
//! speed, paused, or moved to any time. Pure: the caller says how much wall time passed.
//!
//! Seeking forward folds the samples in between; seeking back folds from the start again into a
//! fresh model, so what the page shows at a time is exactly what a live view would have shown then
//! (trails, history and rates included). Every seek starts a new [`Playback::epoch`], so pages
//! reload their history.

use crate::model::{Model, ViewConfig};
use serde::Serialize;

/// What a recording holds, in the order it was recorded.
#[derive(Clone, Debug)]
pub enum Item {
    Sample { key: String, data: Vec<u8> },
    Liveliness { key: String, alive: bool },
}

/// An item at its time since the recording began, s.
#[derive(Clone, Debug)]
pub struct Timed {
    pub t: f64,
    pub item: Item,
}

/// The fastest and slowest play.
pub const SPEEDS: std::ops::RangeInclusive<f64> = 0.05..=50.0;

pub struct Playback {
    items: Vec<Timed>,
    config: ViewConfig,
    model: Model,
    /// Items before it are in the model.
    cursor: usize,
    t: f64,
    playing: bool,
    speed: f64,
    epoch: u64,
}

/// Where playback is, for the page.
#[derive(Clone, Debug, Serialize)]
pub struct Status {
    pub t: f64,
    pub duration: f64,
    pub playing: bool,
    pub speed: f64,
    pub samples: usize,
    pub cursor: usize,
}

impl Playback {
    /// `items` in recording order (sorted by time here, stably, in case a writer interleaved).
    pub fn new(config: ViewConfig, mut items: Vec<Timed>) -> Self {
        items.sort_by(|a, b| a.t.total_cmp(&b.t));
        let model = Model::new(config.clone());
        let mut p = Self {
            items,
            config,
            model,
            cursor: 0,
            t: 0.0,
            playing: false,
            speed: 1.0,
            epoch: 0,
        };
        p.fold_to(0.0);
        p
    }

    pub fn duration(&self) -> f64 {
        self.items.last().map_or(0.0, |i| i.t)
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn t(&self) -> f64 {
        self.t
    }

    /// Bumped by every seek.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    pub fn status(&self) -> Status {
        Status {
            t: self.t,
            duration: self.duration(),
            playing: self.playing,
            speed: self.speed,
            samples: self.items.len(),
            cursor: self.cursor,
        }
    }

    /// Play from here at `speed` (clamped to [`SPEEDS`]); from the start if at the end.
    pub fn play(&mut self, speed: f64) {
        if !speed.is_finite() {
            return;
        }
        self.speed = speed.clamp(*SPEEDS.start(), *SPEEDS.end());
        if self.t >= self.duration() {
            self.seek(0.0);
        }
        self.playing = true;
    }

    pub fn pause(&mut self) {
        self.playing = false;
    }

    /// Move to `t` (clamped to the recording).
    pub fn seek(&mut self, t: f64) {
        let t = if t.is_finite() { t } else { 0.0 };
        let t = t.clamp(0.0, self.duration());
        if t < self.t {
            self.model = Model::new(self.config.clone());
            self.cursor = 0;
        }
        self.fold_to(t);
        self.epoch += 1;
    }

    /// `wall` seconds passed: while playing, move on by `wall × speed`, pausing at the end.
    pub fn advance(&mut self, wall: f64) {
        if !self.playing || wall.is_nan() || wall <= 0.0 {
            return;
        }
        let t = (self.t + wall * self.speed).min(self.duration());
        self.fold_to(t);
        if t >= self.duration() {
            self.playing = false;
        }
    }

    fn fold_to(&mut self, t: f64) {
        while let Some(next) = self.items.get(self.cursor) {
            if next.t > t {
                break;
            }
            match &next.item {
                // Refused samples are counted by the model, as a live view counts them.
                Item::Sample { key, data } => {
                    let _ = self.model.ingest(key, data, next.t);
                }
                Item::Liveliness { key, alive } => self.model.liveliness(key, *alive, next.t),
            }
            self.cursor += 1;
        }
        self.t = t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hrc_msgs::Envelope;
    use hrc_msgs::msg::HandSample;

    fn hand_at(t: f64, x: f64) -> Timed {
        let env = Envelope {
            seq: (t * 100.0) as u64,
            stamp: t,
            body: HandSample {
                position: [x, 0.0, -0.2],
                confidence: 1.0,
            },
        };
        Timed {
            t,
            item: Item::Sample {
                key: "hrc/cell1/human/h1/hand".into(),
                data: hrc_msgs::encode(&env).unwrap(),
            },
        }
    }

    fn playback() -> Playback {
        let items = (0..=100)
            .map(|i| hand_at(f64::from(i) * 0.1, f64::from(i) * 0.01))
            .collect();
        let config = ViewConfig::new("cell1".parse().unwrap(), &hrc_scene::Scene::default());
        Playback::new(config, items)
    }

    fn hand_x(p: &Playback) -> f64 {
        p.model().frame(p.t()).hands[0].position[0]
    }

    #[test]
    fn seeking_moves_the_hand_both_ways_and_matches_playing_there() {
        let mut p = playback();
        assert_eq!(p.duration(), 10.0);
        p.seek(5.0);
        assert!((hand_x(&p) - 0.5).abs() < 1e-12);
        p.seek(2.0);
        assert!((hand_x(&p) - 0.2).abs() < 1e-12);
        let seeked = serde_json::to_string(&p.model().frame(2.0)).unwrap();
        let mut q = playback();
        q.play(1.0);
        for _ in 0..8 {
            q.advance(0.25);
        }
        // Played there, the same frame as seeked there (the trail and rates included).
        assert_eq!(q.t(), 2.0);
        let played = serde_json::to_string(&q.model().frame(2.0)).unwrap();
        assert_eq!(seeked, played);
        assert_eq!(p.epoch(), 2);
    }

    #[test]
    fn play_stops_at_the_end_and_restarts_from_the_start() {
        let mut p = playback();
        p.play(1000.0);
        assert_eq!(p.status().speed, 50.0);
        p.advance(1.0);
        assert!(!p.status().playing);
        assert_eq!(p.t(), 10.0);
        p.play(1.0);
        assert_eq!(p.t(), 0.0);
        p.seek(f64::NAN);
        assert_eq!(p.t(), 0.0);
        p.seek(99.0);
        assert_eq!(p.t(), 10.0);
    }
}
