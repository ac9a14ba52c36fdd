//! An environment's advice vocabulary: the file format and its checks.

use std::collections::{BTreeMap, BTreeSet};
use tamer_env::EnvKind;

use crate::grammar::tokens;

/// What advises one action, as the file lists it.
#[derive(Clone, Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ActionWords {
    /// The environment's machine name of the action, e.g. `push_left`.
    action: String,
    /// What the action does, in words a participant understands.
    description: String,
    /// Words and phrases that advise it.
    synonyms: Vec<String>,
    /// Words that advise it only when nothing else in the utterance names an action.
    #[serde(default)]
    weak: Vec<String>,
}

/// `assets/advice/<env>.json`.
#[derive(Clone, Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct VocabularyFile {
    env: String,
    /// What the file is, for its readers.
    #[serde(rename = "about")]
    _about: serde::de::IgnoredAny,
    actions: Vec<ActionWords>,
    #[serde(default)]
    not_advice: Vec<String>,
    #[serde(default)]
    misheard: BTreeMap<String, String>,
    #[serde(default)]
    never_fuzzy: Vec<String>,
    #[serde(default)]
    negators: Vec<String>,
    #[serde(default)]
    filler: Vec<String>,
}

/// A phrase of the vocabulary, tokenised as transcripts are.
pub(crate) type Phrase = Vec<String>;

/// What an environment's actions are called in speech, ready to parse transcripts with.
#[derive(Clone, Debug)]
pub struct AdviceVocabulary {
    pub(crate) env: EnvKind,
    pub(crate) action_names: Vec<String>,
    pub(crate) descriptions: Vec<String>,
    /// (phrase, action, weak), longest phrases first.
    pub(crate) mentions: Vec<(Phrase, usize, bool)>,
    pub(crate) not_advice: Vec<Phrase>,
    pub(crate) misheard: BTreeMap<String, String>,
    /// Single-word synonyms a near miss may be corrected to.
    pub(crate) fuzzy_targets: Vec<String>,
    /// (Double Metaphone code, word) of single-word synonyms whose code is distinctive
    /// enough (three sounds or more) and belongs to one action only.
    pub(crate) sound_targets: Vec<(String, String)>,
    /// Words never corrected: every word of the vocabulary and `never_fuzzy`.
    pub(crate) known_words: BTreeSet<String>,
    pub(crate) negators: Vec<Phrase>,
    pub(crate) filler: Vec<Phrase>,
}

/// Why a vocabulary file was refused.
#[derive(Debug, thiserror::Error)]
pub enum VocabularyError {
    /// Not the file format.
    #[error("{origin}: {message}; compare it with assets/advice/mountain-car.json")]
    Format {
        /// The file.
        origin: String,
        /// What is wrong.
        message: String,
    },
}

impl AdviceVocabulary {
    /// The vocabulary shipped for `env` (`assets/advice/<env>.json`).
    pub fn builtin(env: EnvKind) -> Self {
        let text = match env {
            EnvKind::MountainCar => include_str!("../../../assets/advice/mountain-car.json"),
            EnvKind::Reach => include_str!("../../../assets/advice/reach.json"),
        };
        Self::from_json(text, &format!("assets/advice/{}.json", env.id()))
            .expect("the shipped advice vocabularies are valid")
    }

    /// Reads a vocabulary; `origin` names the file in errors. Its actions must be the
    /// environment's, in the environment's order, so that an advised action is an index
    /// into the learner's action table.
    pub fn from_json(text: &str, origin: &str) -> Result<Self, VocabularyError> {
        let error = |message: String| VocabularyError::Format {
            origin: origin.to_owned(),
            message,
        };
        let file: VocabularyFile = serde_json::from_str(text).map_err(|e| error(e.to_string()))?;
        let env: EnvKind = file
            .env
            .parse()
            .map_err(|e: tamer_env::EnvError| error(format!("env: {e}")))?;
        let expected: Vec<&str> = tamer_env::make_env(env)
            .spec()
            .actions
            .iter()
            .map(|a| a.name)
            .collect();
        let listed: Vec<&str> = file.actions.iter().map(|a| a.action.as_str()).collect();
        if listed != expected {
            return Err(error(format!(
                "actions are [{}]; {} needs exactly [{}], in that order",
                listed.join(", "),
                env.id(),
                expected.join(", ")
            )));
        }
        let phrase = |text: &str| -> Result<Phrase, VocabularyError> {
            let t: Phrase = tokens(text).into_iter().filter(|t| t != "|").collect();
            if t.is_empty() {
                return Err(error(format!("\"{text}\" holds no word")));
            }
            Ok(t)
        };
        let mut mentions = Vec::new();
        let mut seen: BTreeMap<Phrase, &str> = BTreeMap::new();
        for (index, words) in file.actions.iter().enumerate() {
            let all = words.synonyms.iter().map(|s| (s, false));
            for (text, weak) in all.chain(words.weak.iter().map(|s| (s, true))) {
                let p = phrase(text)?;
                if let Some(other) = seen.insert(p.clone(), &words.action) {
                    return Err(error(format!(
                        "\"{text}\" advises both {other} and {}",
                        words.action
                    )));
                }
                mentions.push((p, index, weak));
            }
        }
        mentions.sort_by_key(|(p, _, _)| std::cmp::Reverse(p.len()));
        let list = |items: &[String]| items.iter().map(|s| phrase(s)).collect::<Result<_, _>>();
        let fuzzy_targets = mentions
            .iter()
            .filter(|(p, _, _)| p.len() == 1 && p[0].chars().count() >= 5)
            .map(|(p, _, _)| p[0].clone())
            .collect();
        let sound_targets = sound_targets(&mentions);
        let not_advice: Vec<Phrase> = list(&file.not_advice)?;
        let negators: Vec<Phrase> = list(&file.negators)?;
        let filler: Vec<Phrase> = list(&file.filler)?;
        let mut known_words: BTreeSet<String> = file.never_fuzzy.iter().cloned().collect();
        for p in (mentions.iter().map(|(p, _, _)| p))
            .chain(&not_advice)
            .chain(&negators)
            .chain(&filler)
        {
            known_words.extend(p.iter().cloned());
        }
        let sorted = |mut v: Vec<Phrase>| {
            v.sort_by_key(|p| std::cmp::Reverse(p.len()));
            v
        };
        Ok(Self {
            env,
            action_names: expected.into_iter().map(str::to_owned).collect(),
            descriptions: file.actions.iter().map(|a| a.description.clone()).collect(),
            mentions,
            not_advice: sorted(not_advice),
            misheard: file.misheard,
            fuzzy_targets,
            sound_targets,
            known_words,
            negators: sorted(negators),
            filler: sorted(filler),
        })
    }

    /// The environment the vocabulary is for.
    pub fn env(&self) -> EnvKind {
        self.env
    }

    /// The machine name of action `index`, e.g. `push_left`.
    pub fn action_name(&self, index: usize) -> &str {
        &self.action_names[index]
    }

    /// What action `index` does, e.g. "Accelerate the car to the left".
    pub fn action_description(&self, index: usize) -> &str {
        &self.descriptions[index]
    }

    /// The index of the action called `name`, if the environment has it.
    pub fn action_index(&self, name: &str) -> Option<usize> {
        self.action_names.iter().position(|n| n == name)
    }
}

/// The synonyms a word that sounds like them is read as: single words whose Double
/// Metaphone code has at least three sounds (shorter codes collide with everyday words:
/// "right" is RT, like "rate" and "red") and is not shared with another action's word.
fn sound_targets(mentions: &[(Phrase, usize, bool)]) -> Vec<(String, String)> {
    let mut by_code: BTreeMap<String, (String, usize, bool)> = BTreeMap::new();
    for (p, action, _) in mentions {
        if p.len() != 1 {
            continue;
        }
        let code = sound_code(&p[0]);
        if code.len() < 3 {
            continue;
        }
        by_code
            .entry(code)
            .and_modify(|(_, a, unique)| *unique &= *a == *action)
            .or_insert((p[0].clone(), *action, true));
    }
    by_code
        .into_iter()
        .filter(|(_, (_, _, unique))| *unique)
        .map(|(code, (word, _, _))| (code, word))
        .collect()
}

/// The primary Double Metaphone code of a word, whole (the usual four-sound cut makes
/// "excellent" sound like "accelerate"): how it sounds, spelling aside.
pub(crate) fn sound_code(word: &str) -> String {
    static ENCODER: std::sync::LazyLock<rphonetic::DoubleMetaphone> =
        std::sync::LazyLock::new(|| rphonetic::DoubleMetaphone::new(None));
    ENCODER.double_metaphone(word).primary()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_shipped_vocabularies_load_with_the_environments_actions() {
        let mc = AdviceVocabulary::builtin(EnvKind::MountainCar);
        assert_eq!(mc.action_names, ["push_left", "no_push", "push_right"]);
        let reach = AdviceVocabulary::builtin(EnvKind::Reach);
        assert_eq!(reach.action_names.len(), 7);
        assert_eq!(reach.action_index("hold"), Some(6));
    }

    #[test]
    fn a_vocabulary_with_the_wrong_actions_or_a_phrase_for_two_actions_is_refused() {
        let text = r#"{"env": "mountain-car", "about": "", "actions": [
            {"action": "push_right", "description": "", "synonyms": ["right"]}]}"#;
        let err = AdviceVocabulary::from_json(text, "mine.json").unwrap_err();
        let message = err.to_string();
        assert!(message.contains("mine.json"), "{message}");
        assert!(
            message.contains("[push_left, no_push, push_right]"),
            "{message}"
        );
        let text = r#"{"env": "mountain-car", "about": "", "actions": [
            {"action": "push_left", "description": "", "synonyms": ["left"]},
            {"action": "no_push", "description": "", "synonyms": ["coast"]},
            {"action": "push_right", "description": "", "synonyms": ["Left!"]}]}"#;
        let message = AdviceVocabulary::from_json(text, "mine.json")
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("advises both push_left and push_right"),
            "{message}"
        );
    }
}
