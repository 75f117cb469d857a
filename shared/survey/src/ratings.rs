//! Ratings: one row per participant and trial, the raw answers before reverse coding.
//!
//! ```text
//! participant,algorithm,collision,q1,q2,q3,q4,q5,q6,q7,q8
//! p01,hindsight,false,6,2,6,3,5,2,6,1
//! ```
//!
//! The columns may come in any order, and others (a date, a trial number) are ignored. Fields may
//! be quoted (`"p 01"`). `collision` is `true` or `false`; an answer is an integer on the
//! questionnaire's scale; a participant rates each algorithm at most once.

use crate::questionnaire::Questionnaire;
use hrc_core::policy::PolicyKind;
use serde::Serialize;

/// One survey: who, after which algorithm, whether the trial had a collision, and the raw answers
/// in the questionnaire's item order.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rating {
    pub participant: String,
    pub algorithm: PolicyKind,
    pub collision: bool,
    pub answers: Vec<i64>,
}

/// What is wrong with a ratings file, and where (1-based lines, the header being line 1).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RatingsError {
    #[error("the file is empty: it needs a header line")]
    Empty,
    #[error(
        "line 1: no column {0:?} (the header names participant, algorithm, collision and each item)"
    )]
    MissingColumn(String),
    #[error("line 1: column {0:?} appears twice")]
    DuplicateColumn(String),
    #[error("line {line}: {fields} fields, the header has {header}")]
    Width {
        line: usize,
        fields: usize,
        header: usize,
    },
    #[error("line {line}, field {field}: {why}")]
    Field {
        line: usize,
        field: String,
        why: String,
    },
    #[error("line {line}: participant {participant:?} already rated {algorithm} on line {first}")]
    Twice {
        line: usize,
        first: usize,
        participant: String,
        algorithm: PolicyKind,
    },
    #[error("no ratings: the file has a header and nothing else")]
    NoRows,
}

/// Split one CSV line into fields: commas, and double quotes around a field (`""` inside for one).
fn fields(line: &str) -> Result<Vec<String>, String> {
    let mut out = vec![];
    let mut chars = line.chars().peekable();
    loop {
        let mut field = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            loop {
                match chars.next() {
                    Some('"') if chars.peek() == Some(&'"') => {
                        chars.next();
                        field.push('"');
                    }
                    Some('"') => break,
                    Some(c) => field.push(c),
                    None => return Err("a quoted field is not closed".into()),
                }
            }
            match chars.next() {
                None => {
                    out.push(field);
                    return Ok(out);
                }
                Some(',') => out.push(field),
                Some(c) => return Err(format!("{c:?} after a closing quote")),
            }
        } else {
            loop {
                match chars.next() {
                    None => {
                        out.push(field.trim().to_owned());
                        return Ok(out);
                    }
                    Some(',') => break,
                    Some(c) => field.push(c),
                }
            }
            out.push(field.trim().to_owned());
        }
    }
}

/// Parse a ratings file against `questionnaire`. Nothing is returned unless every line is good.
pub fn parse_csv(text: &str, questionnaire: &Questionnaire) -> Result<Vec<Rating>, RatingsError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, head) = lines.next().ok_or(RatingsError::Empty)?;
    let header = fields(head).map_err(|why| RatingsError::Field {
        line: 1,
        field: "header".into(),
        why,
    })?;
    for (i, name) in header.iter().enumerate() {
        if header[..i].contains(name) {
            return Err(RatingsError::DuplicateColumn(name.clone()));
        }
    }
    let column = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| RatingsError::MissingColumn(name.to_owned()))
    };
    let (pc, ac, cc) = (
        column("participant")?,
        column("algorithm")?,
        column("collision")?,
    );
    let items = questionnaire
        .items
        .iter()
        .map(|i| column(&i.id))
        .collect::<Result<Vec<_>, _>>()?;
    let mut out: Vec<(usize, Rating)> = vec![];
    for (i, line) in lines {
        let line_no = i + 1;
        let row = fields(line).map_err(|why| RatingsError::Field {
            line: line_no,
            field: "(the line)".into(),
            why,
        })?;
        if row.len() != header.len() {
            return Err(RatingsError::Width {
                line: line_no,
                fields: row.len(),
                header: header.len(),
            });
        }
        let bad = |field: &str, why: String| RatingsError::Field {
            line: line_no,
            field: field.to_owned(),
            why,
        };
        let participant = row[pc].clone();
        if participant.is_empty() {
            return Err(bad("participant", "empty".into()));
        }
        let algorithm: PolicyKind = row[ac]
            .parse()
            .map_err(|e: hrc_core::policy::UnknownPolicy| bad("algorithm", e.to_string()))?;
        let collision = match row[cc].to_ascii_lowercase().as_str() {
            "true" => true,
            "false" => false,
            other => {
                return Err(bad(
                    "collision",
                    format!("{other:?}: expected true or false"),
                ));
            }
        };
        let answers = questionnaire
            .items
            .iter()
            .zip(&items)
            .map(|(item, &c)| {
                let raw = &row[c];
                let v: i64 = raw
                    .parse()
                    .map_err(|_| bad(&item.id, format!("{raw:?} is not a whole-number answer")))?;
                if !questionnaire.on_scale(v) {
                    let [lo, hi] = questionnaire.scale;
                    return Err(bad(
                        &item.id,
                        format!("{v} is outside the scale [{lo}, {hi}]"),
                    ));
                }
                Ok(v)
            })
            .collect::<Result<Vec<_>, _>>()?;
        if let Some((first, _)) = out
            .iter()
            .find(|(_, r)| r.participant == participant && r.algorithm == algorithm)
        {
            return Err(RatingsError::Twice {
                line: line_no,
                first: *first,
                participant,
                algorithm,
            });
        }
        out.push((
            line_no,
            Rating {
                participant,
                algorithm,
                collision,
                answers,
            },
        ));
    }
    if out.is_empty() {
        return Err(RatingsError::NoRows);
    }
    Ok(out.into_iter().map(|(_, r)| r).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "participant,algorithm,collision,q1,q2,q3,q4,q5,q6,q7,q8";

    fn parse(rows: &str) -> Result<Vec<Rating>, RatingsError> {
        parse_csv(&format!("{HEAD}\n{rows}"), &Questionnaire::paper())
    }

    #[test]
    fn good_rows_in_any_column_order_with_extras_and_quotes() {
        let text = "date,q8,q7,q6,q5,q4,q3,q2,q1,collision,algorithm,participant\n\
                    2026-12-01,1,2,3,4,5,6,7,7,true,hindsight,\"p, 1\"\n";
        let r = parse_csv(text, &Questionnaire::paper()).unwrap();
        assert_eq!(r[0].participant, "p, 1");
        assert_eq!(r[0].answers, [7, 7, 6, 5, 4, 3, 2, 1]);
        assert!(r[0].collision);
        assert_eq!(r[0].algorithm, PolicyKind::Hindsight);
    }

    #[test]
    fn every_bad_input_names_its_line_and_field() {
        let e = |rows: &str| parse(rows).unwrap_err().to_string();
        assert_eq!(
            e("p1,hindsight,false,1,2,3,4,5,6,7,9"),
            "line 2, field q8: 9 is outside the scale [1, 7]"
        );
        assert!(
            e("p1,pomdp,false,1,2,3,4,5,6,7,7").starts_with("line 2, field algorithm: unknown")
        );
        assert!(e("p1,control,maybe,1,2,3,4,5,6,7,7").starts_with("line 2, field collision"));
        assert!(e("p1,control,true,1,2,3,x,5,6,7,7").starts_with("line 2, field q4"));
        assert_eq!(
            e("p1,control,true,1,2,3"),
            "line 2: 6 fields, the header has 11"
        );
        assert_eq!(
            e("p1,control,true,1,2,3,4,5,6,7,7\n\np1,control,false,1,2,3,4,5,6,7,7"),
            "line 4: participant \"p1\" already rated control on line 2"
        );
        let no_q3 = parse_csv(
            "participant,algorithm,collision,q1,q2\n",
            &Questionnaire::paper(),
        );
        assert_eq!(no_q3, Err(RatingsError::MissingColumn("q3".into())));
        assert_eq!(parse(""), Err(RatingsError::NoRows));
        assert_eq!(
            parse_csv("", &Questionnaire::paper()),
            Err(RatingsError::Empty)
        );
    }
}
