//! The questionnaire: TOML, validated as it is read.

use serde::{Deserialize, Serialize};

const PAPER: &str = include_str!("paper.toml");

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Questionnaire {
    pub name: String,
    /// The lowest and highest answer, e.g. `[1, 7]`.
    pub scale: [i64; 2],
    /// What the ends of the scale mean.
    #[serde(default)]
    pub labels: Option<[String; 2]>,
    #[serde(rename = "item")]
    pub items: Vec<Item>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Item {
    /// The item's column in a ratings file, e.g. `q1`.
    pub id: String,
    pub text: String,
    /// Asked in the negative: its answer `x` counts as `low + high − x`.
    #[serde(default)]
    pub reverse: bool,
    /// What it measures (the paper's "safety" and "collaboration"); not used by the analysis.
    #[serde(default)]
    pub construct: Option<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum QuestionnaireError {
    #[error("{0}")]
    Toml(#[from] toml::de::Error),
    #[error(
        "scale [{0}, {1}]: the lowest answer must be below the highest, at most 100 apart, within ±1000"
    )]
    Scale(i64, i64),
    #[error("{0} items: Cronbach's α needs at least two")]
    TooFewItems(usize),
    #[error(
        "item {0:?}: an id is a column name (letters, digits, _; not participant, algorithm, collision or trial)"
    )]
    BadId(String),
    #[error("item {0:?} is listed twice")]
    Duplicate(String),
    #[error("item {0:?} has no text")]
    NoText(String),
}

impl Questionnaire {
    /// The paper's eight items (see `paper.toml`).
    pub fn paper() -> Self {
        Self::from_toml(PAPER).expect("the embedded questionnaire is valid")
    }

    /// The embedded default as TOML, for a lab to copy and word.
    pub fn paper_toml() -> &'static str {
        PAPER
    }

    pub fn from_toml(text: &str) -> Result<Self, QuestionnaireError> {
        let q: Self = toml::from_str(text)?;
        q.validate()?;
        Ok(q)
    }

    fn validate(&self) -> Result<(), QuestionnaireError> {
        let [lo, hi] = self.scale;
        if lo >= hi || hi - lo > 100 || lo < -1000 || hi > 1000 {
            return Err(QuestionnaireError::Scale(lo, hi));
        }
        if self.items.len() < 2 {
            return Err(QuestionnaireError::TooFewItems(self.items.len()));
        }
        for (i, item) in self.items.iter().enumerate() {
            let id = &item.id;
            let word = !id.is_empty()
                && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !["participant", "algorithm", "collision", "trial"].contains(&id.as_str());
            if !word {
                return Err(QuestionnaireError::BadId(id.clone()));
            }
            if self.items[..i].iter().any(|o| &o.id == id) {
                return Err(QuestionnaireError::Duplicate(id.clone()));
            }
            if item.text.trim().is_empty() {
                return Err(QuestionnaireError::NoText(id.clone()));
            }
        }
        Ok(())
    }

    /// The item columns asked in the negative.
    pub fn reverse_coded(&self) -> Vec<String> {
        self.items
            .iter()
            .filter(|i| i.reverse)
            .map(|i| i.id.clone())
            .collect()
    }

    /// Whether `answer` is on the scale.
    pub fn on_scale(&self, answer: i64) -> bool {
        (self.scale[0]..=self.scale[1]).contains(&answer)
    }

    /// Item `j`'s answer, reverse-coded if it asks in the negative.
    pub fn coded(&self, j: usize, answer: i64) -> f64 {
        let [lo, hi] = self.scale;
        (if self.items[j].reverse {
            lo + hi - answer
        } else {
            answer
        }) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_questionnaire_has_eight_items_four_reversed() {
        let q = Questionnaire::paper();
        assert_eq!(q.items.len(), 8);
        assert_eq!(q.scale, [1, 7]);
        assert_eq!(q.reverse_coded(), ["q2", "q4", "q6", "q8"]);
        assert_eq!(q.coded(1, 7), 1.0);
        assert_eq!(q.coded(0, 7), 7.0);
    }

    #[test]
    fn a_broken_questionnaire_says_what_is_wrong() {
        let err = |t: &str| Questionnaire::from_toml(t).unwrap_err().to_string();
        let two = "[[item]]\nid = \"a\"\ntext = \"x\"\n[[item]]\nid = \"b\"\ntext = \"y\"\n";
        assert!(err(&format!("name = \"n\"\nscale = [7, 1]\n{two}")).contains("scale [7, 1]"));
        assert!(
            err("name = \"n\"\nscale = [1, 7]\n[[item]]\nid = \"a\"\ntext = \"x\"\n")
                .contains("at least two")
        );
        let dup = two.replace("\"b\"", "\"a\"");
        assert!(err(&format!("name = \"n\"\nscale = [1, 7]\n{dup}")).contains("twice"));
        let bad = two.replace("\"b\"", "\"collision\"");
        assert!(err(&format!("name = \"n\"\nscale = [1, 7]\n{bad}")).contains("column name"));
        assert!(err(&format!("name = \"n\"\nscale = [1, 7]\nitems = 3\n{two}")).contains("items"));
    }
}
