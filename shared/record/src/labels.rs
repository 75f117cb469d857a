//! Labelled hand tracks from a recording, for `hrc calibrate`: each person's hand samples in the
//! order they were stamped, each labelled with the goal that person ties next (the box the hand is
//! on its way to, or working at), and every tie with its time (a tied box is closed for everyone,
//! as intent closes it). Samples after a person's last tie have no label.

use crate::Recording;
use crate::analyze::decoded;
use hrc_core::Vec3;
use hrc_msgs::msg::TaskEvent;
use hrc_msgs::{CellId, GoalId, HumanId, Keys};

/// One labelled sample: its stamp, the hand, and the goal tied next.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledSample {
    pub t: f64,
    pub position: Vec3,
    pub goal: Option<GoalId>,
}

/// One person's labelled track.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledTrack {
    pub human: HumanId,
    pub samples: Vec<LabelledSample>,
}

/// What a recording says about who reached for what.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Labels {
    /// One per person that sent a hand, in the order of their names.
    pub tracks: Vec<LabelledTrack>,
    /// Every tie: its time and goal, in time order.
    pub ties: Vec<(f64, GoalId)>,
}

/// The labelled tracks of `cell` in `rec`. Samples that are not newer than the person's previous
/// one (a sample sent twice) are left out.
pub fn labelled_tracks(rec: &Recording, cell: &CellId) -> Labels {
    let d = decoded(rec, &Keys::new(cell));
    let mut ties: Vec<(f64, HumanId, GoalId)> = d
        .events
        .iter()
        .filter_map(|(t, e)| match e {
            TaskEvent::Tied { human, goal } => Some((*t, human.clone(), goal.clone())),
            _ => None,
        })
        .collect();
    ties.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut humans: Vec<HumanId> = d.hands.iter().map(|h| h.1.clone()).collect();
    humans.sort();
    humans.dedup();
    let tracks = humans
        .into_iter()
        .map(|human| {
            let mut hands: Vec<(f64, Vec3)> = d
                .hands
                .iter()
                .filter(|h| h.1 == human)
                .map(|h| (h.0, h.2))
                .collect();
            hands.sort_by(|a, b| a.0.total_cmp(&b.0));
            hands.dedup_by(|b, a| b.0 <= a.0);
            let mine: Vec<&(f64, HumanId, GoalId)> =
                ties.iter().filter(|tie| tie.1 == human).collect();
            let mut next = 0;
            let samples = hands
                .into_iter()
                .map(|(t, position)| {
                    while next < mine.len() && mine[next].0 < t {
                        next += 1;
                    }
                    LabelledSample {
                        t,
                        position,
                        goal: mine.get(next).map(|tie| tie.2.clone()),
                    }
                })
                .collect();
            LabelledTrack { human, samples }
        })
        .collect();
    Labels {
        tracks,
        ties: ties.into_iter().map(|(t, _, g)| (t, g)).collect(),
    }
}
