//! # hrc-survey: the participant's questionnaire and the paper's subjective analysis (H3)
//!
//! | module | what |
//! |---|---|
//! | [`questionnaire`] | the items, the scale and which items are reverse-coded, from TOML; the paper's eight by default |
//! | [`ratings`] | one row per participant × trial (`participant, algorithm, collision, q1 … q8`), from CSV, every error naming its line and field |
//! | [`analysis`] | Cronbach's α, the linear mixed model `rating ~ algorithm * collision` with a random intercept per participant (REML), and the paper's Table I |
//!
//! The fixed effects are named as statsmodels' `MixedLM.from_formula("rating ~ C(algorithm,
//! Treatment('control')) * collision", groups="participant")` names its `fe_params`, so that a lab
//! can check one against the other.

pub mod analysis;
pub mod questionnaire;
pub mod ratings;

pub use analysis::{Report, analyze};
pub use questionnaire::Questionnaire;
pub use ratings::{Rating, parse_csv};
