//! A recording's tracking quality: how often the tracker reported each hand, and where it went
//! quiet. The paper leaves trials with tracking errors out of its fluency measures; this is what
//! such a rule is applied to.

use crate::read::Recording;
use hrc_msgs::keys::Key;
use hrc_msgs::{CellId, Keys, Sample};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A gap counts as a dropout past this many of the hand's typical (median) periods…
pub const DROPOUT_PERIODS: f64 = 3.0;
/// …and never below this, s.
pub const DROPOUT_MIN_S: f64 = 0.1;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    /// Hand samples, every person.
    pub samples: u64,
    /// The slowest person's tracker rate (samples over their span), Hz; 0 with fewer than two.
    pub rate_hz: f64,
    /// Seconds lost to dropouts, every person: each gap past the bound, less one typical period.
    pub dropout_s: f64,
    /// How many times a hand was lost (dropouts), every person.
    pub hands_lost: u64,
    /// The longest gap, s.
    pub longest_gap_s: f64,
}

/// The tracking quality of `cell`'s hands in `rec`, from the samples' own stamps.
pub fn tracking(rec: &Recording, cell: &CellId) -> Tracking {
    let keys = Keys::new(cell);
    let mut stamps: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for m in &rec.messages {
        let Some(key @ Key::Hand(_)) = keys.parse(&m.key) else {
            continue;
        };
        if let Ok(Sample::Hand(h, e)) = Sample::decode(key, &m.data) {
            stamps.entry(h.to_string()).or_default().push(e.stamp);
        }
    }
    let mut out = Tracking {
        rate_hz: f64::INFINITY,
        ..Tracking::default()
    };
    for mut t in stamps.into_values() {
        t.sort_by(f64::total_cmp);
        out.samples += t.len() as u64;
        let gaps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        if gaps.is_empty() {
            out.rate_hz = 0.0;
            continue;
        }
        let span = t[t.len() - 1] - t[0];
        out.rate_hz = out.rate_hz.min(if span > 0.0 {
            gaps.len() as f64 / span
        } else {
            0.0
        });
        let mut sorted = gaps.clone();
        sorted.sort_by(f64::total_cmp);
        let typical = sorted[sorted.len() / 2];
        let bound = (DROPOUT_PERIODS * typical).max(DROPOUT_MIN_S);
        for g in gaps {
            out.longest_gap_s = out.longest_gap_s.max(g);
            if g > bound {
                out.hands_lost += 1;
                out.dropout_s += g - typical;
            }
        }
    }
    if !out.rate_hz.is_finite() {
        out.rate_hz = 0.0;
    }
    out
}
