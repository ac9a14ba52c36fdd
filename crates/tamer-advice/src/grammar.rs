//! The grammar: transcript -> tokens -> corrected words -> action mentions -> the advice.
//!
//! 1. Lower-case words; punctuation and "but" become clause boundaries (`|`).
//! 2. A word Whisper often mishears is replaced by the one meant ("lift" -> "left"); an unknown
//!    word of five letters or more one edit from a single-word synonym is read as it
//!    ("forwrd" -> "forward"); so is an unknown word, or two neighbouring words one of which is
//!    unknown, that sounds like one (Double Metaphone: "idol" -> "idle", "for word" ->
//!    "forward").
//! 3. Phrases that judge rather than advise ("that's right", "stop that") are set aside.
//! 4. The longest synonyms are matched first; a mention with a negator shortly before it in
//!    its clause ("don't go left") is a prohibition and advises nothing.
//! 5. The last strong mention is the advice (a speaker who corrects themselves, "left, no,
//!    right", means the last); a weak one ("go") counts only when no strong one remains.
//! 6. The utterance also judges when any word is left that is neither advice nor filler.

use crate::AdviceVocabulary;
use crate::vocabulary::{Phrase, sound_code};

/// A clause boundary among the tokens.
const BOUNDARY: &str = "|";

/// How many words before a mention a negator still applies to it ("don't go to the left").
const NEGATION_REACH: usize = 4;

/// Advice an utterance gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Advice {
    /// The advised action (an index into the environment's actions).
    pub action: usize,
    /// Whether words remain besides the advice and filler: a verdict for the sentiment model
    /// too ("no, go left" judges and advises; "go left" only advises).
    pub judges: bool,
}

/// Lower-cased words of `text`, with `|` for clause boundaries.
pub(crate) fn tokens(text: &str) -> Vec<String> {
    let mut spaced = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        match c {
            '\u{2019}' | '\u{2018}' | '`' => spaced.push('\''),
            c if c.is_alphanumeric() || c == '\'' => spaced.extend(c.to_lowercase()),
            ',' | '.' | '!' | '?' | ';' | ':' | '\u{2026}' | '(' | ')' | '"' => {
                spaced.push_str(" | ")
            }
            _ => spaced.push(' '),
        }
    }
    spaced
        .split_whitespace()
        .map(|w| w.trim_matches('\''))
        .filter(|w| !w.is_empty())
        .map(|w| if w == "but" { BOUNDARY } else { w })
        .map(str::to_owned)
        .collect()
}

/// Optimal string alignment distance, capped: `true` when `a` and `b` are one edit apart
/// (a letter inserted, deleted, replaced, or two neighbours swapped).
fn one_edit_apart(a: &str, b: &str) -> bool {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    if a == b || a.len().abs_diff(b.len()) > 1 {
        return false;
    }
    let (n, m) = (a.len(), b.len());
    let mut d = vec![vec![0usize; m + 1]; n + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    d[0] = (0..=m).collect();
    for i in 1..=n {
        for j in 1..=m {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            d[i][j] = (d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1)
                .min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d[i][j] = d[i][j].min(d[i - 2][j - 2] + 1);
            }
        }
    }
    d[n][m] == 1
}

/// Whether `phrase` starts at `tokens[at]`.
fn matches_at(tokens: &[String], at: usize, phrase: &Phrase) -> bool {
    tokens.len() >= at + phrase.len() && tokens[at..at + phrase.len()] == phrase[..]
}

/// What each token turned out to be.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Role {
    /// Not yet read.
    Open,
    /// A clause boundary.
    Boundary,
    /// Part of a phrase that judges ("that's right").
    Verdict,
    /// Part of a mention of action `.0`.
    Mention(usize),
    /// A word without meaning here.
    Filler,
}

impl AdviceVocabulary {
    /// The advice in `text` (a transcript), if any; see the module doc for how.
    pub fn parse(&self, text: &str) -> Option<Advice> {
        let words = self.joined(
            tokens(text)
                .into_iter()
                .map(|w| self.corrected(w))
                .collect(),
        );
        let mut roles: Vec<Role> = words
            .iter()
            .map(|w| {
                if w == BOUNDARY {
                    Role::Boundary
                } else {
                    Role::Open
                }
            })
            .collect();
        self.mark(&words, &mut roles, &self.not_advice, |_| Role::Verdict);
        // (start, action, weak, negated) of each mention, in order.
        let mut mentions = Vec::new();
        let mut at = 0;
        while at < words.len() {
            let found = (roles[at] == Role::Open)
                .then(|| {
                    self.mentions.iter().find(|(p, _, _)| {
                        matches_at(&words, at, p)
                            && roles[at..at + p.len()].iter().all(|r| *r == Role::Open)
                    })
                })
                .flatten();
            match found {
                Some((p, action, weak)) => {
                    roles[at..at + p.len()].fill(Role::Mention(*action));
                    mentions.push((at, *action, *weak, self.negated(&words, at)));
                    at += p.len();
                }
                None => at += 1,
            }
        }
        self.mark(&words, &mut roles, &self.filler, |_| Role::Filler);
        let live = |weak: bool| {
            mentions
                .iter()
                .rev()
                .find(|(_, _, w, negated)| *w == weak && !negated)
                .map(|(_, action, _, _)| *action)
        };
        let advice = live(false).or_else(|| live(true));
        // A prohibition ("don't go left") is a verdict on what the agent does.
        let judges = roles
            .iter()
            .any(|r| matches!(r, Role::Open | Role::Verdict))
            || mentions.iter().any(|(_, _, _, negated)| *negated);
        advice.map(|action| Advice { action, judges })
    }

    /// `word` as meant: a known mishearing replaced, a near miss or a sound-alike of a
    /// synonym corrected.
    fn corrected(&self, word: String) -> String {
        if let Some(meant) = self.misheard.get(&word) {
            return meant.clone();
        }
        if word == BOUNDARY || self.known_words.contains(&word) {
            return word;
        }
        let near = (word.chars().count() >= 5)
            .then(|| self.fuzzy_targets.iter().find(|t| one_edit_apart(&word, t)))
            .flatten();
        near.or_else(|| self.sounds_like(&word))
            .cloned()
            .unwrap_or(word)
    }

    /// The synonym `text` sounds like, if any.
    fn sounds_like(&self, text: &str) -> Option<&String> {
        let code = sound_code(text);
        self.sound_targets
            .iter()
            .find(|(c, _)| *c == code)
            .map(|(_, word)| word)
    }

    /// Two neighbouring words, one of them unknown, that together sound like a synonym
    /// become it ("on words" -> "onwards").
    fn joined(&self, words: Vec<String>) -> Vec<String> {
        let unknown = |w: &String| w != BOUNDARY && !self.known_words.contains(w);
        let mut out = Vec::with_capacity(words.len());
        let mut i = 0;
        while i < words.len() {
            if i + 1 < words.len()
                && ![&words[i], &words[i + 1]].contains(&&BOUNDARY.to_owned())
                && (unknown(&words[i]) || unknown(&words[i + 1]))
                && let Some(word) = self.sounds_like(&format!("{}{}", words[i], words[i + 1]))
            {
                out.push(word.clone());
                i += 2;
                continue;
            }
            out.push(words[i].clone());
            i += 1;
        }
        out
    }

    /// Marks every open occurrence of `phrases` (longest first) with `role`.
    fn mark(
        &self,
        words: &[String],
        roles: &mut [Role],
        phrases: &[Phrase],
        role: impl Fn(&Phrase) -> Role,
    ) {
        for p in phrases {
            for at in 0..words.len() {
                if matches_at(words, at, p)
                    && roles[at..at + p.len()].iter().all(|r| *r == Role::Open)
                {
                    roles[at..at + p.len()].fill(role(p));
                }
            }
        }
    }

    /// Whether a negator ends within [`NEGATION_REACH`] words before `at`, in its clause.
    fn negated(&self, words: &[String], at: usize) -> bool {
        let clause_start = words[..at]
            .iter()
            .rposition(|w| w == BOUNDARY)
            .map_or(0, |b| b + 1);
        let from = clause_start.max(at.saturating_sub(NEGATION_REACH));
        (from..at).any(|start| {
            self.negators
                .iter()
                .any(|n| start + n.len() <= at && matches_at(words, start, n))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tamer_env::EnvKind;

    fn advice(env: EnvKind, text: &str) -> Option<String> {
        let v = AdviceVocabulary::builtin(env);
        v.parse(text).map(|a| v.action_name(a.action).to_owned())
    }

    #[test]
    fn words_are_lower_cased_and_punctuation_ends_a_clause() {
        assert_eq!(
            tokens("No, go LEFT! Don\u{2019}t stop"),
            ["no", "|", "go", "left", "|", "don't", "stop"]
        );
        assert_eq!(tokens("left but right"), ["left", "|", "right"]);
    }

    #[test]
    fn one_edit_means_one_insertion_deletion_substitution_or_swap() {
        assert!(one_edit_apart("forwrd", "forward"));
        assert!(one_edit_apart("rihgt", "right"));
        assert!(one_edit_apart("reverce", "reverse"));
        assert!(!one_edit_apart("right", "right"));
        assert!(!one_edit_apart("forward", "for"));
    }

    #[test]
    fn the_issues_examples_are_understood() {
        let mc = EnvKind::MountainCar;
        for (text, action) in [
            ("go left!", "push_left"),
            ("left, left", "push_left"),
            ("to the left", "push_left"),
            ("more to the right", "push_right"),
            ("go lift", "push_left"),
            ("push write", "push_right"),
            ("go back", "push_left"),
            ("reverse", "push_left"),
            ("go", "push_right"),
            ("let it roll", "no_push"),
            ("do nothing", "no_push"),
            ("left, no, right", "push_right"),
            ("go right, not left", "push_right"),
            ("idol", "no_push"),
            ("go for word", "push_right"),
            ("on words!", "push_right"),
        ] {
            assert_eq!(advice(mc, text).as_deref(), Some(action), "{text}");
        }
        for text in [
            "good job",
            "perfect, exactly right",
            "keep going",
            "wrong way",
            "don't go left",
            "that's right",
        ] {
            assert_eq!(advice(mc, text), None, "{text}");
        }
        let reach = EnvKind::Reach;
        for (text, action) in [
            ("forward", "move_x_pos"),
            ("towards me", "move_x_neg"),
            ("up a bit", "move_z_pos"),
            ("a little lower", "move_z_neg"),
            ("stop there", "hold"),
            ("more to the left", "move_y_pos"),
        ] {
            assert_eq!(advice(reach, text).as_deref(), Some(action), "{text}");
        }
        assert_eq!(advice(reach, "terrible, stop that"), None);
    }

    #[test]
    fn an_utterance_judges_when_words_remain_beside_the_advice() {
        let v = AdviceVocabulary::builtin(EnvKind::MountainCar);
        let judges = |text| v.parse(text).unwrap().judges;
        assert!(!judges("go left"));
        assert!(!judges("a bit more to the left please"));
        assert!(judges("no, go left"));
        assert!(judges("good, now right"));
        assert!(judges("don't go left, go right"));
        assert_eq!(v.parse("great job"), None);
    }
}
