//! Whisper tiny.en through whisper.cpp (whisper-rs): 16 kHz mono f32 in, English text out.
//!
//! The model is loaded once and kept warm with one decoding state, so each utterance pays only
//! for the encoder and the decoder. Settings, and why:
//! - greedy decoding, English, no timestamps, one segment, with Whisper's own temperature
//!   fallback: whisper.cpp marks a decode as failed when its tokens' entropy falls below 2.4
//!   (a phrase said over and over, the loop short noisy clips fall into) or its mean
//!   log-probability below -1 on a clip that is not silent, and re-decodes it at temperature
//!   0.2, 0.4, ... (the encoder is not rerun). Most utterances pass at temperature 0;
//! - `audio_ctx` ([`AudioContext`]): the encoder normally runs on 30 s (1500 frames) however
//!   short the clip. A fixed, smaller context is several times faster; sizing it to the clip
//!   makes the decoder loop, and audio past `audio_ctx / 50` s is dropped, so the default is a
//!   fixed 384 (7.68 s) for every utterance that fits with half a second to spare, 512 for
//!   one that fits that, else the full context;
//! - [`FEEDBACK_PROMPT`] as the initial prompt (the words are feedback to a robot);
//! - guards against runaway decoding: a sentence decoded twice back to back ends the decode
//!   there (the loop tiny.en falls into on short clips, "Perfect. Perfect. ...", which
//!   [`spoken_words`] would keep once anyway); at most `40 + 8 x seconds` text tokens and a
//!   wall-clock limit ([`TranscriberConfig::max_decode`]), either ending in
//!   [`SpeechError::Runaway`].
use std::ffi::c_void;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tamer_models::ModelsDir;
use whisper_rs::whisper_rs_sys::{whisper_context, whisper_state, whisper_token_data};
use whisper_rs::{
    FullParams, SamplingStrategy, WhisperContext, WhisperContextParameters, WhisperState,
};

use crate::{SpeechError, whisper_log};

/// Sample rate the transcriber takes.
pub const SAMPLE_RATE: usize = 16_000;
/// Encoder frames per second of audio (Whisper's 20 ms per frame after the stride-2 conv).
pub const FRAMES_PER_SECOND: f64 = 50.0;
/// The encoder's full context, 30 s.
pub const FULL_AUDIO_CTX: u32 = 1500;
/// whisper.cpp skips input shorter than this; shorter clips are padded with silence.
const MIN_SAMPLES: usize = SAMPLE_RATE + SAMPLE_RATE / 20;

/// Whisper's initial prompt: the setting the words come from. It steers tiny.en towards
/// short spoken feedback; on the committed synthetic phrases it turned "uh, full" into
/// "awful" and "Stop, I'm strong" into "Stop, that's wrong" (17 of 18 word-exact instead
/// of 15), and on the recorded human read speech it cost one dropped word in 92.
pub const FEEDBACK_PROMPT: &str = "Spoken feedback to a robot that is learning a task.";

/// How much of the encoder's context to run (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AudioContext {
    /// Always 1500 frames (30 s): the reference, 3-4x slower.
    Full,
    /// This many frames when the utterance fits with 0.5 s to spare, else
    /// [`LONG_UTTERANCE_AUDIO_CTX`] where that fits, else the full context.
    Fixed(u32),
}

/// The context of an utterance too long for a smaller fixed one, before the full 30 s: the
/// full context is 3-4x slower, and on quiet noise it writes fluent sentences that no
/// hallucination test catches.
pub const LONG_UTTERANCE_AUDIO_CTX: u32 = 512;

impl AudioContext {
    /// The default: a fixed 384 frames. Smaller contexts lose words (RESULTS.md); below 512
    /// the decoder also loops on short clips unless the repeated-sentence guard stops it.
    pub const DEFAULT: Self = Self::Fixed(384);

    /// The frames to run for an utterance of `seconds`.
    pub fn frames_for(self, seconds: f64) -> u32 {
        match self {
            Self::Full => FULL_AUDIO_CTX,
            Self::Fixed(frames) => {
                let fits = |frames: u32| (seconds + 0.5) * FRAMES_PER_SECOND <= frames as f64;
                let frames = frames.min(FULL_AUDIO_CTX);
                if fits(frames) {
                    frames
                } else if frames < LONG_UTTERANCE_AUDIO_CTX && fits(LONG_UTTERANCE_AUDIO_CTX) {
                    LONG_UTTERANCE_AUDIO_CTX
                } else {
                    FULL_AUDIO_CTX
                }
            }
        }
    }
}

/// Transcriber settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TranscriberConfig {
    /// Threads for whisper.cpp (and the OpenBLAS products it calls). Two threads are
    /// faster on an idle machine but far slower when a core is busy, up to decodes stopped
    /// as runaways in a parallel test suite: ggml's workers wait for each other in a pure
    /// spin, which stalls when they outnumber the free cores. So the default is one;
    /// [`TranscriberConfig::for_spare_cores`] gives two where the machine has cores to
    /// spare. Two threads also need OpenBLAS's workers to sleep between products
    /// ([`crate::blas_threads`]). RESULTS.md has the timings.
    pub threads: usize,
    /// Encoder context policy.
    pub audio_ctx: AudioContext,
    /// Wall-clock limit for one utterance before decoding is stopped as a runaway:
    /// generous, so that a busy machine is not mistaken for a loop (the token cap
    /// stops repetition loops first).
    pub max_decode: Duration,
    /// Give Whisper [`FEEDBACK_PROMPT`] as its initial prompt.
    pub feedback_prompt: bool,
}

impl Default for TranscriberConfig {
    fn default() -> Self {
        Self {
            threads: 1,
            audio_ctx: AudioContext::DEFAULT,
            max_decode: Duration::from_secs(60),
            feedback_prompt: true,
        }
    }
}

impl TranscriberConfig {
    /// The default settings with two threads where the machine has four cores or more, so
    /// that two are likely free for whisper.cpp; one thread otherwise. For a process that
    /// called [`crate::blas_threads::restart_with_quiet_openblas`] (see
    /// [`TranscriberConfig::threads`]).
    pub fn for_spare_cores() -> Self {
        let cores = std::thread::available_parallelism().map_or(1, usize::from);
        Self {
            threads: if cores >= 4 { 2 } else { 1 },
            ..Self::default()
        }
    }
}

/// The text of one utterance and what it cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transcript {
    /// What was said, trimmed (whisper.cpp's leading space removed).
    pub text: String,
    /// Text tokens decoded.
    pub tokens: usize,
    /// whisper.cpp's probability that the clip holds no speech.
    pub no_speech_prob: f32,
    /// Mean log-probability of the decoded text tokens (0 when none were decoded).
    #[serde(default)]
    pub mean_logprob: f32,
    /// Encoder frames run.
    pub audio_ctx: u32,
    /// Wall-clock seconds spent.
    pub seconds: f64,
}

impl Transcript {
    /// Whether the text holds words: not empty, not only a non-speech annotation such as
    /// `[BLANK_AUDIO]`, `(wind blowing)` or `*music*` that Whisper writes for noise, and not
    /// a [`Hallucination`].
    pub fn has_words(&self) -> bool {
        !self.heard_words().is_empty()
    }

    /// Why this text is not what anyone said, if it is not: see [`Hallucination`].
    pub fn hallucination(&self) -> Option<Hallucination> {
        self.hallucination_in(&spoken_words(&self.text))
    }

    /// The words to act on: [`spoken_words`] of the text, or nothing for a hallucination.
    pub fn heard_words(&self) -> String {
        let words = spoken_words(&self.text);
        if self.hallucination_in(&words).is_some() {
            return String::new();
        }
        words
    }

    /// [`Transcript::hallucination`] for the text's [`spoken_words`].
    fn hallucination_in(&self, words: &str) -> Option<Hallucination> {
        let said = word_list(words);
        if said.is_empty() {
            return None;
        }
        if self.no_speech_prob > NO_SPEECH_THRESHOLD && self.mean_logprob < LOGPROB_THRESHOLD {
            return Some(Hallucination::NoSpeech);
        }
        if echoes_prompt(&said) {
            return Some(Hallucination::PromptEcho);
        }
        if is_repetition_loop(&said) {
            return Some(Hallucination::Repetition);
        }
        if said.iter().all(|w| CONTENTLESS_WORDS.contains(&w.as_str())) {
            return Some(Hallucination::NoContent);
        }
        None
    }
}

/// Text Whisper writes for audio that holds no words, dropped before scoring.
///
/// Whisper is a language model over audio: given silence or noise with no speech in it,
/// it still writes likely text. The first three tests are the ones OpenAI's reference
/// decoder and whisper.cpp apply, adapted to single short utterances; the fourth catches
/// what tiny.en writes for noise and silence with the feedback prompt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Hallucination {
    /// whisper.cpp's no-speech probability above 0.6 while the text's mean log-probability
    /// is below -1: the model itself thought the clip silent and was unsure of the words
    /// (OpenAI's `no_speech_threshold` and `logprob_threshold`). Tiny.en writes "you" for
    /// silence.
    NoSpeech,
    /// Four or more consecutive words of [`FEEDBACK_PROMPT`]: what Whisper writes for
    /// white noise given that prompt. No participant says "feedback to a robot".
    PromptEcho,
    /// Ten or more words of which one word makes up over half: the loop long silence
    /// decodes into ("you you you ..."). A speaker's own repeats ("left, left, left")
    /// are shorter than that.
    Repetition,
    /// Only words that carry no feedback and that tiny.en writes for silence and noise
    /// ("you", "The", "uh"): no verdict, no advice, so nothing a teacher said.
    NoContent,
}

impl Hallucination {
    /// What the log and the `transcribe` output say.
    pub fn describe(self) -> &'static str {
        match self {
            Self::NoSpeech => "Whisper found no speech",
            Self::PromptEcho => "Whisper echoed its prompt",
            Self::Repetition => "Whisper decoded a repetition loop",
            Self::NoContent => "only words Whisper writes for silence and noise",
        }
    }
}

/// [`Hallucination::NoContent`]'s words: articles, pronouns and hesitations, none of which
/// is a verdict or advice on its own.
const CONTENTLESS_WORDS: &[&str] = &[
    "the", "a", "an", "and", "of", "to", "in", "on", "it", "i", "you", "so", "uh", "um", "hmm",
    "mm", "ah", "er",
];

/// [`Hallucination::NoSpeech`]'s no-speech probability.
const NO_SPEECH_THRESHOLD: f32 = 0.6;
/// [`Hallucination::NoSpeech`]'s mean log-probability.
const LOGPROB_THRESHOLD: f32 = -1.0;
/// [`Hallucination::PromptEcho`]'s run of prompt words.
const PROMPT_ECHO_WORDS: usize = 4;
/// [`Hallucination::Repetition`]'s least number of words.
const REPETITION_MIN_WORDS: usize = 10;

/// Lower-case words without punctuation.
fn word_list(text: &str) -> Vec<String> {
    text.split_whitespace()
        .map(|w| {
            w.chars()
                .filter(|c| c.is_alphanumeric() || *c == '\'')
                .flat_map(char::to_lowercase)
                .collect::<String>()
        })
        .filter(|w| !w.is_empty())
        .collect()
}

/// Whether the words `said` hold [`PROMPT_ECHO_WORDS`] consecutive words of the prompt.
fn echoes_prompt(said: &[String]) -> bool {
    let prompt = word_list(FEEDBACK_PROMPT);
    said.windows(PROMPT_ECHO_WORDS)
        .any(|run| prompt.windows(PROMPT_ECHO_WORDS).any(|p| p == run))
}

/// Whether the words `said` are a [`Hallucination::Repetition`].
fn is_repetition_loop(said: &[String]) -> bool {
    if said.len() < REPETITION_MIN_WORDS {
        return false;
    }
    let mut counts: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
    for word in said {
        *counts.entry(word).or_default() += 1;
    }
    counts.values().any(|&n| 2 * n > said.len())
}

/// The text with Whisper's non-speech annotations (`[..]`, `(..)`, `*..*`) removed and
/// a sentence that Whisper repeated back to back kept once.
///
/// Whisper tiny.en often writes a short clip's only sentence two or three times
/// ("Perfect. Perfect."), a known hallucination on clips much shorter than its 30 s window;
/// a speaker who really repeats a word within one sentence ("good, good, good") is kept.
pub fn spoken_words(text: &str) -> String {
    collapse_repeated_sentences(&without_annotations(text))
}

/// Splits after `.`, `!` and `?` and drops each sentence equal (ignoring case and
/// punctuation) to the one before it.
fn collapse_repeated_sentences(text: &str) -> String {
    let key = |sentence: &str| -> String {
        sentence
            .chars()
            .filter(|c| c.is_alphanumeric() || c.is_whitespace())
            .flat_map(char::to_lowercase)
            .collect::<String>()
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut kept: Vec<&str> = Vec::new();
    let mut previous = String::new();
    for sentence in text.split_inclusive(['.', '!', '?']) {
        let sentence = sentence.trim();
        let this = key(sentence);
        if sentence.is_empty() || (!this.is_empty() && this == previous) {
            continue;
        }
        previous = this;
        kept.push(sentence);
    }
    kept.join(" ")
}

/// The text without Whisper's non-speech annotations, whitespace normalised.
fn without_annotations(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut closing: Option<char> = None;
    for c in text.chars() {
        match closing {
            Some(close) if c == close => closing = None,
            Some(_) => {}
            None => match c {
                '[' => closing = Some(']'),
                '(' => closing = Some(')'),
                '*' => closing = Some('*'),
                _ => out.push(c),
            },
        }
    }
    if out.chars().any(char::is_alphanumeric) {
        out.split_whitespace().collect::<Vec<_>>().join(" ")
    } else {
        String::new()
    }
}

/// A loaded Whisper model with its decoding state, ready for utterances.
pub struct Transcriber {
    // Declared before `_context` so the state is freed first.
    state: WhisperState,
    _context: WhisperContext,
    config: TranscriberConfig,
    eot: i32,
    repeat_guard: RepeatGuard,
    path: PathBuf,
}

impl std::fmt::Debug for Transcriber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Transcriber")
            .field("path", &self.path)
            .field("config", &self.config)
            .finish()
    }
}

/// The wall-clock deadline the abort callback checks.
struct Deadline(Instant);

unsafe extern "C" fn past_deadline(user_data: *mut c_void) -> bool {
    // SAFETY: `user_data` points at the `Deadline` that lives on `transcribe`'s stack for the
    // whole `full` call that this callback is registered for.
    let deadline = unsafe { &*(user_data as *const Deadline) };
    Instant::now() >= deadline.0
}

/// What the logits filter needs to end a decode that repeats a sentence: which tokens end
/// a sentence, and the end-of-text token to force.
#[derive(Debug)]
struct RepeatGuard {
    /// Indexed by token id, the whole vocabulary: whether the token's text ends with `.`,
    /// `!` or `?`.
    ends_sentence: Vec<bool>,
    eot: i32,
}

impl RepeatGuard {
    fn new(context: &WhisperContext) -> Self {
        let eot = context.token_eot();
        let ends_sentence = (0..context.n_vocab())
            .map(|id| {
                id < eot
                    && context.token_to_bytes(id).is_ok_and(|bytes| {
                        matches!(bytes.trim_ascii_end().last(), Some(b'.' | b'!' | b'?'))
                    })
            })
            .collect();
        Self { ends_sentence, eot }
    }
}

/// Whether the decoded tokens `ids` end with a sentence said twice back to back: the last
/// `n` tokens equal the `n` before them, they end a sentence, and the first copy starts
/// one (at the start of the text or after a sentence's end). A speaker's "good, good" is
/// not a sentence repeated; "Left. Left." is, and [`spoken_words`] keeps it once.
fn ends_with_repeated_sentence(ids: &[i32], ends_sentence: impl Fn(i32) -> bool) -> bool {
    let total = ids.len();
    ids.last().is_some_and(|&last| ends_sentence(last))
        && (1..=total / 2).any(|n| {
            let first = total - 2 * n;
            (first == 0 || ends_sentence(ids[first - 1]))
                && ids[first..total - n] == ids[total - n..]
        })
}

/// whisper.cpp's logits filter: once the text so far ends with a repeated sentence, only
/// the end of text may follow.
unsafe extern "C" fn end_repeated_sentence(
    _context: *mut whisper_context,
    _state: *mut whisper_state,
    tokens: *const whisper_token_data,
    n_tokens: std::os::raw::c_int,
    logits: *mut f32,
    user_data: *mut c_void,
) {
    // SAFETY: `user_data` points at the transcriber's `RepeatGuard`, which outlives the
    // `full` call; whisper.cpp passes its decoded tokens and one logit per vocabulary token
    // (it asserts that the logits number the vocabulary), which the guard's table numbers.
    let guard = unsafe { &*(user_data as *const RepeatGuard) };
    let tokens = match usize::try_from(n_tokens) {
        Ok(n) if n > 0 && !tokens.is_null() => unsafe { std::slice::from_raw_parts(tokens, n) },
        _ => return,
    };
    let ids: Vec<i32> = tokens.iter().map(|token| token.id).collect();
    let ends_sentence =
        |id: i32| usize::try_from(id).is_ok_and(|i| guard.ends_sentence.get(i) == Some(&true));
    if !ends_with_repeated_sentence(&ids, ends_sentence) {
        return;
    }
    let logits = unsafe { std::slice::from_raw_parts_mut(logits, guard.ends_sentence.len()) };
    for (id, logit) in logits.iter_mut().enumerate() {
        if id != guard.eot as usize {
            *logit = f32::NEG_INFINITY;
        }
    }
}

impl Transcriber {
    /// Loads the installed tiny.en model from the models dir, after checking it against the
    /// manifest's sha256 ([`tamer_models::manifest::check_file`]).
    pub fn installed(models: &ModelsDir, config: TranscriberConfig) -> Result<Self, SpeechError> {
        let path = models.whisper_ggml();
        tamer_models::manifest::check_file(models, &path).map_err(|d| {
            SpeechError::ModelDamaged {
                path: d.path,
                reason: d.reason,
            }
        })?;
        Self::load(&path, config)
    }

    /// Loads a whisper.cpp ggml model file.
    pub fn load(path: &Path, config: TranscriberConfig) -> Result<Self, SpeechError> {
        let path = path.to_path_buf();
        let mut magic = [0u8; 4];
        let header = match std::fs::File::open(&path) {
            Err(_) => return Err(SpeechError::ModelMissing { path }),
            Ok(mut file) => file
                .read_exact(&mut magic)
                .map(|()| u32::from_le_bytes(magic)),
        };
        if header.ok() != Some(tamer_models::whisper_ggml::GGML_MAGIC) {
            return Err(SpeechError::ModelLoad {
                path,
                reason: "it does not start with ggml's magic number".into(),
                log: String::new(),
            });
        }
        whisper_log::install();
        whisper_log::clear();
        let context = WhisperContext::new_with_params(&path, WhisperContextParameters::default())
            .map_err(|error| SpeechError::ModelLoad {
            path: path.clone(),
            reason: error.to_string(),
            log: whisper_log::take(),
        })?;
        let state = context
            .create_state()
            .map_err(|error| SpeechError::ModelLoad {
                path: path.clone(),
                reason: format!("creating the decoding state: {error}"),
                log: whisper_log::take(),
            })?;
        whisper_log::clear();
        let eot = context.token_eot();
        let repeat_guard = RepeatGuard::new(&context);
        Ok(Self {
            state,
            _context: context,
            config,
            eot,
            repeat_guard,
            path,
        })
    }

    /// The settings in use.
    pub fn config(&self) -> &TranscriberConfig {
        &self.config
    }

    /// Changes the settings for the following utterances (the model stays loaded).
    pub fn set_config(&mut self, config: TranscriberConfig) {
        self.config = config;
    }

    /// Transcribes one utterance of 16 kHz mono samples in [-1, 1].
    pub fn transcribe(&mut self, samples: &[f32]) -> Result<Transcript, SpeechError> {
        let started = Instant::now();
        let seconds = samples.len() as f64 / SAMPLE_RATE as f64;
        let mut padded;
        let audio = if samples.len() < MIN_SAMPLES {
            padded = samples.to_vec();
            padded.resize(MIN_SAMPLES, 0.0);
            &padded[..]
        } else {
            samples
        };
        let audio_ctx = self.config.audio_ctx.frames_for(seconds);
        let max_tokens = 40 + (8.0 * seconds).ceil() as usize;
        let deadline = Deadline(started + self.config.max_decode);

        let mut params = FullParams::new(SamplingStrategy::Greedy { best_of: 1 });
        // The language stays whisper.cpp's default, "en" (the only one tiny.en knows).
        params.set_n_threads(self.config.threads.max(1) as i32);
        params.set_translate(false);
        params.set_no_context(true);
        params.set_no_timestamps(true);
        params.set_single_segment(true);
        params.set_print_special(false);
        params.set_print_progress(false);
        params.set_print_realtime(false);
        params.set_print_timestamps(false);
        params.set_suppress_blank(true);
        params.set_suppress_nst(true);
        params.set_temperature(0.0);
        params.set_temperature_inc(0.2);
        params.set_entropy_thold(2.4);
        params.set_audio_ctx(audio_ctx as i32);
        if self.config.feedback_prompt {
            params.set_initial_prompt(FEEDBACK_PROMPT);
        }
        params.set_max_tokens(max_tokens as i32);
        // SAFETY: `past_deadline` only reads the `Deadline`, which outlives the `full` call.
        unsafe {
            params.set_abort_callback(Some(past_deadline));
            params.set_abort_callback_user_data(&deadline as *const Deadline as *mut c_void);
        }
        // SAFETY: `end_repeated_sentence` only reads the guard, owned by `self`, which
        // outlives the `full` call, and writes the logits whisper.cpp hands it.
        unsafe {
            params.set_filter_logits_callback(Some(end_repeated_sentence));
            params.set_filter_logits_callback_user_data(
                &self.repeat_guard as *const RepeatGuard as *mut c_void,
            );
        }

        whisper_log::clear();
        let outcome = self.state.full(params, audio);
        let elapsed_s = started.elapsed().as_secs_f64();
        let (text, tokens, no_speech_prob, mean_logprob) = self.collect();
        let runaway = |tokens, partial| SpeechError::Runaway {
            seconds,
            tokens,
            elapsed_s,
            partial,
        };
        if let Err(reason) = outcome {
            if Instant::now() >= deadline.0 {
                return Err(runaway(tokens, text));
            }
            return Err(SpeechError::Transcribe {
                reason,
                log: whisper_log::take(),
            });
        }
        if tokens >= max_tokens {
            return Err(runaway(tokens, text));
        }
        Ok(Transcript {
            text,
            tokens,
            no_speech_prob,
            mean_logprob,
            audio_ctx,
            seconds: elapsed_s,
        })
    }

    /// The decoded text, its number of text tokens, the no-speech probability and the text
    /// tokens' mean log-probability.
    fn collect(&self) -> (String, usize, f32, f32) {
        let mut text = String::new();
        let mut tokens = 0;
        let mut logprob_sum = 0.0_f32;
        let mut no_speech: f32 = 0.0;
        for segment in self.state.as_iter() {
            if let Ok(piece) = segment.to_str_lossy() {
                text.push_str(&piece);
            }
            no_speech = no_speech.max(segment.no_speech_probability());
            for token in (0..segment.n_tokens())
                .filter_map(|i| segment.get_token(i))
                .filter(|token| token.token_id() < self.eot)
            {
                tokens += 1;
                logprob_sum += token.token_data().plog;
            }
        }
        let mean_logprob = if tokens == 0 {
            0.0
        } else {
            logprob_sum / tokens as f32
        };
        (text.trim().to_string(), tokens, no_speech, mean_logprob)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transcript(text: &str, no_speech_prob: f32, mean_logprob: f32) -> Transcript {
        Transcript {
            text: text.into(),
            tokens: 1,
            no_speech_prob,
            mean_logprob,
            audio_ctx: 512,
            seconds: 0.1,
        }
    }

    #[test]
    fn a_sentence_said_twice_ends_the_decode_and_a_repeated_word_does_not() {
        // Token ids standing for text: 1 " Perfect", 2 ".", 3 " good", 4 ",", 5 " move".
        let ends = |id: i32| id == 2;
        assert!(ends_with_repeated_sentence(&[1, 2, 1, 2], ends));
        assert!(ends_with_repeated_sentence(&[3, 5, 2, 1, 2, 1, 2], ends));
        assert!(ends_with_repeated_sentence(&[3, 5, 2, 3, 5, 2], ends));
        // Not yet a whole sentence again, and a word repeated inside one sentence.
        assert!(!ends_with_repeated_sentence(&[1, 2, 1], ends));
        assert!(!ends_with_repeated_sentence(&[3, 4, 3, 4, 3, 2], ends));
        // The first copy must start a sentence: "good move. move." is not a repeat.
        assert!(!ends_with_repeated_sentence(&[3, 5, 2, 5, 2], ends));
        assert!(!ends_with_repeated_sentence(&[], ends));
        assert!(!ends_with_repeated_sentence(&[2], ends));
    }

    #[test]
    fn hallucinations_are_dropped_and_speech_is_kept() {
        let echo = transcript("Spoken feedback to a robot.", 0.1, -0.3);
        assert_eq!(echo.hallucination(), Some(Hallucination::PromptEcho));
        assert_eq!(echo.heard_words(), "");
        let loop_text = ["you"; 12].join(" ");
        assert_eq!(
            transcript(&loop_text, 0.1, -0.3).hallucination(),
            Some(Hallucination::Repetition)
        );
        assert_eq!(
            transcript("Okay.", 0.8, -1.4).hallucination(),
            Some(Hallucination::NoSpeech)
        );
        for filler in ["you", "The", "Uh, you."] {
            assert_eq!(
                transcript(filler, 0.0, -0.2).hallucination(),
                Some(Hallucination::NoContent),
                "{filler}"
            );
        }
        // Each test alone is not enough: a confident decode of a clip whisper.cpp thought
        // silent, a speaker's own repeats, a prompt word or three.
        for kept in [
            transcript("Good job.", 0.8, -0.4),
            transcript("Left, left, left, left, left.", 0.1, -0.3),
            transcript("Good robot, the robot is learning.", 0.1, -0.3),
            transcript("No, you went the wrong way.", 0.1, -0.3),
        ] {
            assert_eq!(kept.hallucination(), None, "{}", kept.text);
            assert_eq!(kept.heard_words(), spoken_words(&kept.text));
        }
    }

    #[test]
    fn fixed_context_covers_the_clip_or_falls_back_to_full() {
        // 384 frames = 7.68 s; a clip fits while (s + 0.5) * 50 <= 384, i.e. up to 7.18 s.
        assert_eq!(AudioContext::DEFAULT.frames_for(1.0), 384);
        assert_eq!(AudioContext::DEFAULT.frames_for(7.1), 384);
        // Longer, 512 frames up to 9.74 s, then the full 1500.
        assert_eq!(AudioContext::DEFAULT.frames_for(7.2), 512);
        assert_eq!(AudioContext::DEFAULT.frames_for(9.7), 512);
        assert_eq!(AudioContext::DEFAULT.frames_for(9.8), 1500);
        assert_eq!(AudioContext::Fixed(1000).frames_for(9.8), 1000);
        assert_eq!(AudioContext::Fixed(1000).frames_for(19.6), 1500);
        assert_eq!(AudioContext::Full.frames_for(1.0), 1500);
        assert_eq!(AudioContext::Fixed(4000).frames_for(1.0), 1500);
    }

    #[test]
    fn annotations_are_not_words() {
        assert_eq!(spoken_words(" Good job!"), "Good job!");
        assert_eq!(spoken_words("[BLANK_AUDIO]"), "");
        assert_eq!(spoken_words(" (wind blowing) "), "");
        assert_eq!(spoken_words("*music* "), "");
        assert_eq!(spoken_words("..."), "");
        assert_eq!(spoken_words("[Music] Go left."), "Go left.");
    }

    #[test]
    fn a_sentence_repeated_back_to_back_is_kept_once() {
        assert_eq!(spoken_words("Perfect. Perfect. Perfect."), "Perfect.");
        assert_eq!(spoken_words("Go right. go right!"), "Go right.");
        assert_eq!(spoken_words("Good, good, good."), "Good, good, good.");
        assert_eq!(
            spoken_words("No wrong way. Perfect. Go left."),
            "No wrong way. Perfect. Go left."
        );
        assert_eq!(
            spoken_words("Nice work. No. Nice work."),
            "Nice work. No. Nice work."
        );
        assert_eq!(spoken_words("Well done"), "Well done");
    }
}
