//! Which language a typed or transcribed text is in, so a text the English sentiment model
//! cannot read gets a warning instead of a silently meaningless score.
//!
//! The encoder and its head were trained on English; German "schlecht, falsch" ("bad,
//! wrong") scores positive. Language identification on two or three words needs a detector
//! built for short texts: lingua's n-gram models, limited to English and the six other
//! languages a European or American lab's participants most often fall back to.
use std::sync::OnceLock;

use lingua::{Language, LanguageDetector, LanguageDetectorBuilder};

/// The languages told apart (English and the ones a warning names).
const LANGUAGES: [Language; 7] = [
    Language::English,
    Language::German,
    Language::French,
    Language::Spanish,
    Language::Italian,
    Language::Portuguese,
    Language::Dutch,
];

/// How sure the detector must be of another language before the text is called not
/// English: below it, short English texts ("nope", "no no no") that share letters with
/// other languages stay unflagged.
const CONFIDENCE: f64 = 0.5;

fn detector() -> &'static LanguageDetector {
    static DETECTOR: OnceLock<LanguageDetector> = OnceLock::new();
    DETECTOR.get_or_init(|| LanguageDetectorBuilder::from_languages(&LANGUAGES).build())
}

/// The language `text` is most likely in when that is not English and the detector gives
/// it at least [`CONFIDENCE`]; None for English, for texts too short or mixed to tell,
/// and for single words (many are words of two languages: "Excellent.", "Halt.").
pub fn other_language(text: &str) -> Option<String> {
    let words = text
        .split(|c: char| !c.is_alphabetic())
        .filter(|w| !w.is_empty())
        .count();
    if words < 2 {
        return None;
    }
    let values = detector().compute_language_confidence_values(text);
    let (language, confidence) = values.first()?;
    (*language != Language::English && *confidence >= CONFIDENCE).then(|| language.to_string())
}
