//! Hand-track files: what the replay perception source and `hrc predict` read.
//!
//! - **CSV** with a header naming at least `t,x,y,z` (seconds, metres, robot base frame), in any
//!   order; other columns are ignored. Blank lines and lines starting with `#` are skipped.
//! - **JSON Lines**, one object per line with at least `"t"`, `"x"`, `"y"`, `"z"`; other fields are
//!   ignored. Chosen by the extension `.jsonl` or `.ndjson`.
//!
//! Every bad row is an error that names its line; non-finite numbers are bad rows.
//!
//! A track may be **labelled**: a `goal` column (CSV) or field (JSON Lines) names, per row, the
//! goal the hand is reaching for (empty or absent: none). [`load`] ignores it; [`load_labelled`],
//! what `hrc calibrate` reads, returns it with each sample.

use hrc_core::Vec3;
use hrc_core::predict::HandSample;
use serde::Deserialize;
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum TrackError {
    #[error("cannot read track {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{origin}: the header must name the columns t, x, y and z; it lacks {missing:?}")]
    Header {
        origin: String,
        missing: Vec<&'static str>,
    },
    #[error("{origin}:{line}: {message}")]
    Row {
        origin: String,
        line: usize,
        message: String,
    },
    #[error("{origin}: no samples")]
    Empty { origin: String },
}

/// A hand sample and the line of the file it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackSample {
    pub line: usize,
    pub sample: HandSample,
}

/// Read a track file, choosing the format by extension.
pub fn load(path: &Path) -> Result<Vec<TrackSample>, TrackError> {
    load_labelled(path).map(unlabelled)
}

fn skip(line: &str) -> bool {
    let l = line.trim();
    l.is_empty() || l.starts_with('#')
}

fn sample(
    origin: &str,
    line: usize,
    t: f64,
    x: f64,
    y: f64,
    z: f64,
) -> Result<TrackSample, TrackError> {
    for (name, v) in [("t", t), ("x", x), ("y", y), ("z", z)] {
        if !v.is_finite() {
            return Err(TrackError::Row {
                origin: origin.to_owned(),
                line,
                message: format!("{name} is not a finite number ({v})"),
            });
        }
    }
    Ok(TrackSample {
        line,
        sample: HandSample {
            t,
            position: Vec3::new(x, y, z),
        },
    })
}

/// A sample and the goal its row names, if any.
pub type Labelled = (TrackSample, Option<String>);

/// Read a track file with its labels, choosing the format by extension.
pub fn load_labelled(path: &Path) -> Result<Vec<Labelled>, TrackError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| TrackError::Read {
        path: origin.clone(),
        source,
    })?;
    if is_jsonl(path) {
        parse_jsonl_labelled(&text, &origin)
    } else {
        parse_csv_labelled(&text, &origin)
    }
}

fn is_jsonl(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("jsonl") || e.eq_ignore_ascii_case("ndjson"))
}

fn unlabelled(rows: Vec<Labelled>) -> Vec<TrackSample> {
    rows.into_iter().map(|(s, _)| s).collect()
}

pub fn parse_csv(text: &str, origin: &str) -> Result<Vec<TrackSample>, TrackError> {
    parse_csv_labelled(text, origin).map(unlabelled)
}

pub fn parse_jsonl(text: &str, origin: &str) -> Result<Vec<TrackSample>, TrackError> {
    parse_jsonl_labelled(text, origin).map(unlabelled)
}

pub fn parse_csv_labelled(text: &str, origin: &str) -> Result<Vec<Labelled>, TrackError> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !skip(l));
    let Some((_, header)) = lines.next() else {
        return Err(TrackError::Empty {
            origin: origin.to_owned(),
        });
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |want: &str| names.iter().position(|n| n.eq_ignore_ascii_case(want));
    let cols = [col("t"), col("x"), col("y"), col("z")];
    let missing: Vec<&'static str> = ["t", "x", "y", "z"]
        .into_iter()
        .zip(cols)
        .filter(|(_, c)| c.is_none())
        .map(|(n, _)| n)
        .collect();
    if !missing.is_empty() {
        return Err(TrackError::Header {
            origin: origin.to_owned(),
            missing,
        });
    }
    let cols = cols.map(|c| c.unwrap_or(0));
    let goal = col("goal");
    let mut out = Vec::new();
    for (i, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let mut v = [0.0; 4];
        for (k, &c) in cols.iter().enumerate() {
            let field = fields.get(c).ok_or_else(|| TrackError::Row {
                origin: origin.to_owned(),
                line: i + 1,
                message: format!(
                    "{} fields, but column {:?} is field {}",
                    fields.len(),
                    names[c],
                    c + 1
                ),
            })?;
            v[k] = field.parse().map_err(|_| TrackError::Row {
                origin: origin.to_owned(),
                line: i + 1,
                message: format!("{:?} is not a number (column {:?})", field, names[c]),
            })?;
        }
        let label = goal
            .and_then(|c| fields.get(c))
            .filter(|g| !g.is_empty())
            .map(|g| (*g).to_owned());
        out.push((sample(origin, i + 1, v[0], v[1], v[2], v[3])?, label));
    }
    if out.is_empty() {
        return Err(TrackError::Empty {
            origin: origin.to_owned(),
        });
    }
    Ok(out)
}

#[derive(Deserialize)]
struct JsonSample {
    t: f64,
    x: f64,
    y: f64,
    z: f64,
    #[serde(default)]
    goal: Option<String>,
}

pub fn parse_jsonl_labelled(text: &str, origin: &str) -> Result<Vec<Labelled>, TrackError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !skip(l)) {
        let s: JsonSample = serde_json::from_str(line).map_err(|e| TrackError::Row {
            origin: origin.to_owned(),
            line: i + 1,
            message: e.to_string(),
        })?;
        let label = s.goal.filter(|g| !g.is_empty());
        out.push((sample(origin, i + 1, s.t, s.x, s.y, s.z)?, label));
    }
    if out.is_empty() {
        return Err(TrackError::Empty {
            origin: origin.to_owned(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_with_extra_columns_in_any_order() {
        let text = "# recorded 2026-12-13\nconfidence,z,t,x,y\n0.9,-0.3,0.0,1.0,0.0\n\n0.8,-0.29,0.033,0.98,0.01\n";
        let s = parse_csv(text, "a.csv").unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!((s[1].line, s[1].sample.t), (5, 0.033));
        assert_eq!(s[1].sample.position, Vec3::new(0.98, 0.01, -0.29));
    }

    #[test]
    fn bad_rows_name_their_line() {
        let err = parse_csv("t,x,y,z\n0,1,2,3\n0.1,1,oops,3\n", "a.csv")
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("a.csv:3:") && err.contains("oops"), "{err}");
        let err = parse_csv("t,x,y,z\n0,1,2\n", "a.csv")
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("a.csv:2:"), "{err}");
        let err = parse_csv("t,x,y,z\n0,1,NaN,3\n", "a.csv")
            .unwrap_err()
            .to_string();
        assert!(err.contains("a.csv:2:") && err.contains("finite"), "{err}");
        let err = parse_csv("time,x,y\n", "a.csv").unwrap_err().to_string();
        assert!(err.contains("[\"t\", \"z\"]"), "{err}");
        assert!(matches!(
            parse_csv("t,x,y,z\n", "a.csv"),
            Err(TrackError::Empty { .. })
        ));
    }

    #[test]
    fn labels_come_with_their_rows_and_plain_loading_ignores_them() {
        let text = "t,x,y,z,goal\n0,1,0,0,box2\n0.1,0.9,0,0,\n0.2,0.8,0,0,box3\n";
        let rows = parse_csv_labelled(text, "a.csv").unwrap();
        let labels: Vec<_> = rows.iter().map(|(s, l)| (s.line, l.as_deref())).collect();
        assert_eq!(labels, [(2, Some("box2")), (3, None), (4, Some("box3"))]);
        assert_eq!(parse_csv(text, "a.csv").unwrap().len(), 3);
        let rows = parse_jsonl_labelled(
            "{\"t\": 0, \"x\": 1, \"y\": 0, \"z\": 0, \"goal\": \"box1\"}\n",
            "a.jsonl",
        )
        .unwrap();
        assert_eq!(rows[0].1.as_deref(), Some("box1"));
    }

    #[test]
    fn json_lines() {
        let s = parse_jsonl("{\"t\": 0.0, \"x\": 1, \"y\": 0, \"z\": -0.3, \"confidence\": 1}\n{\"t\": 0.1, \"x\": 0.9, \"y\": 0, \"z\": -0.3}\n", "a.jsonl").unwrap();
        assert_eq!(s.len(), 2);
        let err = parse_jsonl("{\"t\": 0.0, \"x\": 1}\n", "a.jsonl")
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("a.jsonl:1:"), "{err}");
    }
}
