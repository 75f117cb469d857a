//! Labelled hand tracks for calibration (`hrc predictor calibrate`): a folder of track files
//! (CSV, JSON Lines, each sample's `goal` its label) and recordings (each person one track, the
//! goal they reached for from the truth, closing goals as they are tied), every label a goal of
//! the scene.

use crate::Recording;
use hrc_core::calibrate::LabelledSample;
use hrc_core::predict::HandSample;
use hrc_msgs::CellId;
use hrc_scene::Scene;
use hrc_world::track::TrackError;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// One labelled track, ready for the predictor.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Where it came from: the file, `file.mcap#h1` for a recording's person.
    pub origin: String,
    pub samples: Vec<LabelledSample>,
    /// Goals achieved during the track (a recording's ties), with their times.
    pub closes: Vec<(f64, usize)>,
}

#[derive(Debug, Error)]
pub enum TracksError {
    #[error("cannot read the tracks directory {}", path.display())]
    Dir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: no tracks (.csv, .jsonl or .mcap files)", path.display())]
    Empty { path: PathBuf },
    #[error("{origin}:{at}: the label {name:?} is not a goal of the scene ({goals})")]
    Label {
        origin: String,
        at: usize,
        name: String,
        goals: String,
    },
    #[error(transparent)]
    Track(#[from] TrackError),
    #[error("reading {origin}")]
    Recording {
        origin: String,
        #[source]
        source: crate::ReadError,
    },
    #[error("{origin}: {what}")]
    Unusable { origin: String, what: String },
}

/// Every labelled track under `dir`, in name order.
pub fn read_dir(dir: &Path, scene: &Scene) -> Result<Vec<Track>, TracksError> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| TracksError::Dir {
            path: dir.to_owned(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| ["csv", "jsonl", "ndjson", "mcap"].contains(&e))
        })
        // `hrc study --record DIR` writes its manifest beside the recordings.
        .filter(|p| p.file_name().is_none_or(|n| n != "manifest.csv"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(TracksError::Empty {
            path: dir.to_owned(),
        });
    }
    let goal = |origin: &str, at: usize, name: &str| -> Result<usize, TracksError> {
        scene.goal_index(name).ok_or_else(|| TracksError::Label {
            origin: origin.to_owned(),
            at,
            name: name.to_owned(),
            goals: scene
                .goals
                .iter()
                .map(|g| g.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })
    };
    let mut tracks = vec![];
    for path in paths {
        let origin = path.display().to_string();
        if path.extension().is_some_and(|e| e == "mcap") {
            tracks.extend(recording_tracks(&path, &origin, &goal)?);
            continue;
        }
        let rows = hrc_world::track::load_labelled(&path)?;
        let samples = rows
            .into_iter()
            .map(|(s, label)| {
                Ok(LabelledSample {
                    at: s.line,
                    sample: s.sample,
                    label: label.map(|n| goal(&origin, s.line, &n)).transpose()?,
                })
            })
            .collect::<Result<Vec<_>, TracksError>>()?;
        tracks.push(Track {
            origin,
            samples,
            closes: vec![],
        });
    }
    Ok(tracks)
}

/// A recording's people, one track each (`file.mcap#h1`, sample numbers from 1), closing goals as
/// they are tied.
fn recording_tracks(
    path: &Path,
    origin: &str,
    goal: &dyn Fn(&str, usize, &str) -> Result<usize, TracksError>,
) -> Result<Vec<Track>, TracksError> {
    let unusable = |what: String| TracksError::Unusable {
        origin: origin.to_owned(),
        what,
    };
    let rec = Recording::open(path).map_err(|source| TracksError::Recording {
        origin: origin.to_owned(),
        source,
    })?;
    let cell: CellId = rec
        .meta("cell")
        .ok_or_else(|| unusable("no hrc metadata naming its cell".into()))?
        .parse()
        .map_err(|e| unusable(format!("the cell in its metadata: {e}")))?;
    let labels = crate::labels::labelled_tracks(&rec, &cell);
    if labels.tracks.is_empty() {
        return Err(unusable(format!("no hand samples of {cell}")));
    }
    let closes = labels
        .ties
        .iter()
        .map(|(t, g)| Ok((*t, goal(origin, 0, g.as_str())?)))
        .collect::<Result<Vec<_>, TracksError>>()?;
    labels
        .tracks
        .into_iter()
        .map(|track| {
            let origin = format!("{origin}#{}", track.human);
            let samples = track
                .samples
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    Ok(LabelledSample {
                        at: i + 1,
                        sample: HandSample {
                            t: s.t,
                            position: s.position,
                        },
                        label: s
                            .goal
                            .as_ref()
                            .map(|g| goal(&origin, i + 1, g.as_str()))
                            .transpose()?,
                    })
                })
                .collect::<Result<Vec<_>, TracksError>>()?;
            Ok(Track {
                origin,
                samples,
                closes: closes.clone(),
            })
        })
        .collect()
}
