//! Labelled phrase sets (`text<TAB>action` files, `none` for no advice) and how well a
//! vocabulary reads them: what the advice targets are measured on.

use std::path::Path;

use crate::AdviceVocabulary;

/// One phrase of a labelled set.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledPhrase {
    /// What was said.
    pub text: String,
    /// The action it advises, by name, or `None` for no advice.
    pub action: Option<String>,
}

/// Reads a `text<TAB>action` file with a header line; errors name the file and line.
pub fn read_labelled(path: &Path) -> Result<Vec<LabelledPhrase>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: {e}; give a text<TAB>action file", path.display()))?;
    let mut phrases = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let Some((text, action)) = line.split_once('\t') else {
            return Err(format!(
                "{}:{}: expected text<TAB>action, got \"{line}\"",
                path.display(),
                n + 1
            ));
        };
        let action = action.trim();
        phrases.push(LabelledPhrase {
            text: text.to_owned(),
            action: (action != "none").then(|| action.to_owned()),
        });
    }
    Ok(phrases)
}

/// How a vocabulary read a labelled set.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Score {
    /// Phrases that advise an action, and how many of them were read as that action.
    pub advice: (usize, usize),
    /// Phrases that advise nothing, and how many of them were read as no advice.
    pub none: (usize, usize),
    /// Every phrase read wrongly: text, label, what the parse said.
    pub misses: Vec<(String, Option<String>, Option<String>)>,
}

impl Score {
    /// Share of the advice phrases understood (1 for a set without any).
    pub fn advice_accuracy(&self) -> f64 {
        share(self.advice)
    }

    /// Share of the phrases without advice that were read as none (1 for a set without any).
    pub fn none_accuracy(&self) -> f64 {
        share(self.none)
    }
}

fn share((total, right): (usize, usize)) -> f64 {
    if total == 0 {
        1.0
    } else {
        right as f64 / total as f64
    }
}

/// Parses every phrase of `set` with `vocabulary` and counts the agreements. A label that
/// names no action of the environment is an error.
pub fn score_labelled(
    vocabulary: &AdviceVocabulary,
    set: &[LabelledPhrase],
) -> Result<Score, String> {
    let mut score = Score::default();
    for phrase in set {
        if let Some(a) = &phrase.action
            && vocabulary.action_index(a).is_none()
        {
            return Err(format!(
                "\"{}\" is labelled {a}, which {} has no action called",
                phrase.text,
                vocabulary.env()
            ));
        }
        let got = vocabulary
            .parse(&phrase.text)
            .map(|a| vocabulary.action_name(a.action).to_owned());
        let counts = match phrase.action {
            Some(_) => &mut score.advice,
            None => &mut score.none,
        };
        counts.0 += 1;
        if got == phrase.action {
            counts.1 += 1;
        } else {
            score
                .misses
                .push((phrase.text.clone(), phrase.action.clone(), got));
        }
    }
    Ok(score)
}
