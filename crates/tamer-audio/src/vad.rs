//! Cutting a 16 kHz stream into utterances by energy: an adaptive noise floor, an onset threshold
//! above it, a minimum speech duration, a hangover and a pre-roll.
//!
//! ## Why energy and not a trained VAD
//! The teacher speaks short phrases in a quiet room; what matters is reporting the *onset* at once
//! (the study engine pauses the simulation there) and never turning silence or steady noise into
//! an utterance. An energy detector whose threshold rides on a measured noise floor does both, has
//! no model to ship, and every decision can be checked by hand.
//!
//! ## How a frame is judged
//! Each frame (default 20 ms) is high-passed (first-order DC blocker, about 80 Hz, so hum and a DC
//! offset don't count) and its energy taken in dBFS. Outside speech the noise floor follows the
//! frame energy down at once and up at most `floor_rise_db_per_s`. A frame *starts* speech when its
//! energy is `onset_db` above the floor and above `min_level_dbfs`; speech *continues* while frames
//! are `continue_db` above the floor (hysteresis keeps soft word endings). The same hysteresis runs
//! backwards from the starting frame: the frames just before it (within the pre-roll) that were
//! already `continue_db` above the floor belong to the speech, so a soft first sound (the nasal
//! of "no" in noise) moves the onset back rather than late.
//!
//! ## Noise
//! Steady noise that is there from the start sets the floor and never triggers. Noise that
//! switches on is indistinguishable from a word's first 100 ms, and the onset must be reported at
//! once, so it does start an utterance; but once it has stayed above the continue threshold for
//! `steady_s` without a dip (speech dips between syllables), it becomes the new floor and the
//! utterance closes after the hangover: one short utterance, which the transcriber finds wordless.
//!
//! ## Events
//! Once `min_speech_s` of speech frames has accumulated, [`VadEvent::SpeechStarted`] is emitted,
//! carrying the onset (start of the first speech frame) and the time it became known; shorter
//! bursts (clicks, a knock) are dropped without any event. After `hangover_s` without speech, or
//! at `max_utterance_s`, [`VadEvent::Utterance`] follows with the samples. Every `SpeechStarted`
//! is followed by exactly one `Utterance` with the same onset.
//!
//! In between, `pause_s` without speech emits [`VadEvent::Paused`] with the utterance as it
//! stands. If no speech follows before the close, the closing
//! utterance names that pause ([`Utterance::pause`]), and what the speech path heard is the
//! audio up to it ([`Utterance::heard_samples`]): a transcript begun at the pause stands for
//! the utterance, so Whisper runs during the hangover instead of after it. Speech after a
//! reported pause emits [`VadEvent::Resumed`], which [`crate::TurnTaker`] uses to start a new
//! turn where the speech path ended one at that pause.

use std::collections::VecDeque;

use crate::SAMPLE_RATE;
use crate::level::amplitude_db;

/// Settings of the [`VoiceActivityDetector`]; `Default` is tuned on the committed fixtures.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct VadConfig {
    /// Analysis frame length in seconds.
    pub frame_s: f64,
    /// dB above the noise floor at which a frame starts speech.
    pub onset_db: f32,
    /// dB above the noise floor at which a frame keeps speech going (at most `onset_db`).
    pub continue_db: f32,
    /// Frames quieter than this (dBFS, RMS) are never speech: digital silence, dither, a muted mic.
    pub min_level_dbfs: f32,
    /// Speech must last this long (counting speech frames) before it is reported at all.
    pub min_speech_s: f64,
    /// Silence this long ends an utterance; pauses between words are shorter.
    pub hangover_s: f64,
    /// Silence this long reports a pause ([`VadEvent::Paused`]), where transcription starts
    /// ahead of the close: longer than the dips between syllables, so that they do not each
    /// start a transcription, and short enough that one begun here still ends before the
    /// hangover does.
    pub pause_s: f64,
    /// Audio kept before the onset frame, so a soft first phoneme reaches the transcriber.
    pub pre_roll_s: f64,
    /// An utterance is cut here (the next starts at once if the sound goes on), and the floor is
    /// re-measured as the quietest frame of the cut utterance. The default, 8 s, keeps the
    /// longest utterance's samples ([`VadConfig::max_samples_s`], 8.75 s) inside the 10.24 s that
    /// Whisper reads with `audio_ctx` 512.
    pub max_utterance_s: f64,
    /// A sound that stays `continue_db` above the floor for this long without a single dip is
    /// taken as new background (a fan switching on): the floor jumps to its quietest frame, so
    /// the utterance ends after the hangover. Speech dips between syllables well within a second.
    /// 0 turns this off.
    pub steady_s: f64,
    /// How fast the noise floor may rise outside speech (dB per second).
    pub floor_rise_db_per_s: f32,
    /// Whether the speech path may end a turn at a pause instead of waiting out the
    /// hangover, when the transcript begun there is a finished sentence
    /// ([`crate::TurnTaker`]): the value then comes `end_turn_silence_s`, or `pause_s` plus
    /// the transcription, after the end of speech, rather than `hangover_s` after it. Off,
    /// every utterance waits for the hangover, and speech that resumes within it always
    /// joins the same utterance.
    pub end_turn_at_pause: bool,
    /// Silence this long at least before a finished sentence ends its turn: longer than a
    /// speaker's pause at a comma ("no, wrong way"), so that a fast transcript does not cut
    /// the phrase in two, and shorter than the hangover, which waits for speakers drawing
    /// breath in an unfinished sentence.
    pub end_turn_silence_s: f64,
}

impl Default for VadConfig {
    fn default() -> Self {
        Self {
            frame_s: 0.02,
            onset_db: 12.0,
            continue_db: 6.0,
            min_level_dbfs: -55.0,
            min_speech_s: 0.1,
            hangover_s: 0.5,
            pause_s: 0.1,
            pre_roll_s: 0.25,
            max_utterance_s: 8.0,
            steady_s: 1.0,
            floor_rise_db_per_s: 3.0,
            end_turn_at_pause: true,
            end_turn_silence_s: 0.3,
        }
    }
}

impl VadConfig {
    /// The longest an utterance's samples can be: pre-roll + maximum length + hangover (seconds),
    /// for sizing the transcriber's window.
    pub fn max_samples_s(&self) -> f64 {
        self.pre_roll_s.max(0.0) + self.max_utterance_s + self.hangover_s
    }
}

/// One stretch of speech, 16 kHz mono, with its times on the caller's clock (seconds).
#[derive(Clone, PartialEq)]
pub struct Utterance {
    /// The audio from `start` until the utterance was closed (pre-roll and hangover included).
    pub samples: Vec<f32>,
    /// Time of `samples[0]`: the onset minus the pre-roll that was available.
    pub start: f64,
    /// When speech began: the start of the first speech frame (or the push-to-talk press).
    pub onset: f64,
    /// When speech ended: the end of the last speech frame (or the push-to-talk release).
    pub end: f64,
    /// When the detector knew the utterance was over (`end` plus the hangover).
    pub emitted_at: f64,
    /// The pause this utterance ended with, when the detector reported one
    /// ([`VadEvent::Paused`]) and no speech followed it; `None` for push-to-talk, whose
    /// release closes at once.
    pub pause: Option<Pause>,
}

/// Where the detector first heard the silence that ended an utterance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pause {
    /// When it was reported: `pause_s` after the last speech frame.
    pub at: f64,
    /// How many of the utterance's samples had been heard then.
    pub samples: usize,
}

/// The samples' count, not the samples: a failing assertion stays readable.
impl std::fmt::Debug for Utterance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Utterance")
            .field("samples", &format_args!("[{} samples]", self.samples.len()))
            .field("start", &self.start)
            .field("onset", &self.onset)
            .field("end", &self.end)
            .field("emitted_at", &self.emitted_at)
            .field("pause", &self.pause)
            .finish()
    }
}

impl Utterance {
    /// The audio the speech path transcribes: up to the pause that ended the utterance, or
    /// all of it when there was none. The same samples whether or not transcription began
    /// at the pause, so a speculative transcript and a late one agree.
    pub fn heard_samples(&self) -> &[f32] {
        let end = self.pause.map_or(self.samples.len(), |p| p.samples);
        &self.samples[..end.min(self.samples.len())]
    }

    /// When this utterance's feedback value is ready, if transcribing and scoring take
    /// `processing_s` and begin at the pause (or at the close, without one): never before the
    /// close, since speech may still resume until then.
    pub fn value_ready_at(&self, processing_s: f64) -> f64 {
        match self.pause {
            Some(pause) => self.emitted_at.max(pause.at + processing_s),
            None => self.emitted_at + processing_s,
        }
    }
}

/// What a detector reports, in time order.
#[derive(Clone, Debug, PartialEq)]
pub enum VadEvent {
    /// Speech has begun; sent as soon as it is confirmed, long before the utterance ends.
    SpeechStarted {
        /// When speech began (same as the following utterance's `onset`).
        onset: f64,
        /// When the detector became sure: `onset` plus about `min_speech_s`.
        detected_at: f64,
    },
    /// Speech stopped `pause_s` ago: the utterance so far (`emitted_at` is now, `pause` is
    /// this pause), for starting its transcription before the close. Superseded when speech
    /// resumes; each utterance has zero or more of these, all before its close.
    Paused(Utterance),
    /// Speech came back after a reported pause: that pause no longer ends the utterance.
    /// Where the speech path ended the turn at the pause ([`crate::TurnTaker`]), this is
    /// where the next turn begins.
    Resumed {
        /// The start of the first speech frame after the pause.
        onset: f64,
        /// The end of that frame, when the detector heard it.
        detected_at: f64,
    },
    /// A finished utterance.
    Utterance(Utterance),
}

impl VadEvent {
    /// The time at which the event could be known; events arrive in this order.
    pub fn emitted_at(&self) -> f64 {
        match self {
            VadEvent::SpeechStarted { detected_at, .. } | VadEvent::Resumed { detected_at, .. } => {
                *detected_at
            }
            VadEvent::Paused(u) | VadEvent::Utterance(u) => u.emitted_at,
        }
    }
}

/// The energy detector (see the module docs); fed 16 kHz samples, keeps time by counting them.
pub struct VoiceActivityDetector {
    config: VadConfig,
    frame_len: usize,
    start_time: f64,
    frames_done: u64,
    partial: Vec<f32>,
    dc_blocker: DcBlocker,
    floor_db: Option<f32>,
    history: VecDeque<f32>,
    history_len: usize,
    /// Energies (dBFS) of the latest frames outside speech inside the pre-roll, oldest first
    /// (emptied at each onset, so a lead-in never reaches into the previous utterance).
    history_db: VecDeque<f32>,
    active: Option<Active>,
}

/// Speech in progress (not yet reported while `confirmed` is false).
#[derive(Clone)]
struct Active {
    onset: f64,
    start: f64,
    samples: Vec<f32>,
    last_speech_end: f64,
    speech_s: f64,
    confirmed: bool,
    /// The pause reported since the last speech frame, if any.
    pause: Option<Pause>,
    min_db: f32,
    /// Energies of the latest frames, at most `steady_s` of them.
    recent_db: VecDeque<f32>,
}

/// Slack for comparing times built from sample counts.
const EPS: f64 = 1e-9;

impl VoiceActivityDetector {
    /// A detector whose first sample is at `start_time` on the caller's clock.
    pub fn new(config: VadConfig, start_time: f64) -> Self {
        let frame_len = ((config.frame_s * f64::from(SAMPLE_RATE)).round() as usize).max(1);
        let history_len = (config.pre_roll_s.max(0.0) * f64::from(SAMPLE_RATE)).round() as usize;
        Self {
            config,
            frame_len,
            start_time,
            frames_done: 0,
            partial: Vec::with_capacity(frame_len),
            dc_blocker: DcBlocker::default(),
            floor_db: None,
            history: VecDeque::with_capacity(history_len + frame_len),
            history_len,
            history_db: VecDeque::new(),
            active: None,
        }
    }

    /// The current noise-floor estimate in dBFS (`None` before the first frame).
    pub fn noise_floor_dbfs(&self) -> Option<f32> {
        self.floor_db
    }

    /// Feeds 16 kHz mono samples; appends the events they complete to `events`.
    pub fn push(&mut self, samples: &[f32], events: &mut Vec<VadEvent>) {
        let mut rest = samples;
        while !rest.is_empty() {
            let take = (self.frame_len - self.partial.len()).min(rest.len());
            self.partial.extend_from_slice(&rest[..take]);
            rest = &rest[take..];
            if self.partial.len() == self.frame_len {
                let frame = std::mem::take(&mut self.partial);
                self.process_frame(&frame, events);
                self.partial = frame;
                self.partial.clear();
            }
        }
    }

    /// Ends the stream: an utterance still open is emitted with what was heard so far.
    pub fn finish(&mut self, events: &mut Vec<VadEvent>) {
        let now = self.time_of_frame(self.frames_done)
            + self.partial.len() as f64 / f64::from(SAMPLE_RATE);
        if let Some(mut active) = self.active.take()
            && active.confirmed
        {
            active.samples.extend_from_slice(&self.partial);
            events.push(VadEvent::Utterance(active.into_utterance(now)));
        }
        self.partial.clear();
    }

    fn time_of_frame(&self, index: u64) -> f64 {
        self.start_time + (index * self.frame_len as u64) as f64 / f64::from(SAMPLE_RATE)
    }

    fn process_frame(&mut self, frame: &[f32], events: &mut Vec<VadEvent>) {
        let c = &self.config;
        let frame_s = self.frame_len as f64 / f64::from(SAMPLE_RATE);
        let t0 = self.time_of_frame(self.frames_done);
        let t1 = t0 + frame_s;
        self.frames_done += 1;
        let energy = frame_energy_db(frame, &mut self.dc_blocker);
        let floor = *self.floor_db.get_or_insert(energy);
        let loud_enough = energy > c.min_level_dbfs;

        match &mut self.active {
            None => {
                if loud_enough && energy > floor + c.onset_db {
                    let mut samples: Vec<f32> = self.history.iter().copied().collect();
                    let start = t0 - samples.len() as f64 / f64::from(SAMPLE_RATE);
                    samples.extend_from_slice(frame);
                    let lead_in = self
                        .history_db
                        .iter()
                        .rev()
                        .take_while(|&&e| e > c.min_level_dbfs && e > floor + c.continue_db)
                        .count();
                    self.history_db.clear();
                    let mut active = Active {
                        onset: t0 - lead_in as f64 * frame_s,
                        start,
                        samples,
                        last_speech_end: t1,
                        speech_s: (lead_in + 1) as f64 * frame_s,
                        confirmed: false,
                        pause: None,
                        min_db: energy,
                        recent_db: VecDeque::from([energy]),
                    };
                    confirm(&mut active, c.min_speech_s, t1, events);
                    self.active = Some(active);
                } else {
                    let risen = floor + c.floor_rise_db_per_s * frame_s as f32;
                    self.floor_db = Some(energy.min(risen));
                    self.history_db.push_back(energy);
                    if self.history_db.len() > self.history_len / self.frame_len {
                        self.history_db.pop_front();
                    }
                }
            }
            Some(active) => {
                active.samples.extend_from_slice(frame);
                active.min_db = active.min_db.min(energy);
                active.recent_db.push_back(energy);
                let steady_frames = (c.steady_s / frame_s).round() as usize;
                if active.recent_db.len() > steady_frames {
                    active.recent_db.pop_front();
                }
                let mut floor = floor;
                if steady_frames > 0 && active.recent_db.len() == steady_frames {
                    let quietest = active
                        .recent_db
                        .iter()
                        .copied()
                        .fold(f32::INFINITY, f32::min);
                    if quietest > floor + c.continue_db {
                        floor = quietest;
                        self.floor_db = Some(quietest);
                    }
                }
                if loud_enough && energy > floor + c.continue_db {
                    if active.pause.take().is_some() {
                        events.push(VadEvent::Resumed {
                            onset: t0,
                            detected_at: t1,
                        });
                    }
                    active.last_speech_end = t1;
                    active.speech_s += frame_s;
                    confirm(active, c.min_speech_s, t1, events);
                } else if active.confirmed
                    && active.pause.is_none()
                    && t1 - active.last_speech_end >= c.pause_s - EPS
                {
                    active.pause = Some(Pause {
                        at: t1,
                        samples: active.samples.len(),
                    });
                    events.push(VadEvent::Paused(active.clone().into_utterance(t1)));
                }
                let silent_long = t1 - active.last_speech_end >= c.hangover_s - EPS;
                let too_long = active.confirmed && t1 - active.onset >= c.max_utterance_s - EPS;
                if silent_long || too_long {
                    let active = self.active.take().expect("matched Some");
                    if too_long && !silent_long {
                        // Ten seconds without a pause: its quietest frame is the best floor there is.
                        self.floor_db = Some(active.min_db);
                    }
                    if active.confirmed {
                        events.push(VadEvent::Utterance(active.into_utterance(t1)));
                    }
                }
            }
        }

        self.history.extend(frame.iter().copied());
        let excess = self.history.len().saturating_sub(self.history_len);
        self.history.drain(..excess);
    }
}

impl Active {
    /// The utterance as heard so far, reported at `emitted_at`.
    fn into_utterance(self, emitted_at: f64) -> Utterance {
        Utterance {
            samples: self.samples,
            start: self.start,
            onset: self.onset,
            end: self.last_speech_end,
            emitted_at,
            pause: self.pause,
        }
    }
}

/// Reports speech once `min_speech_s` of it has been heard.
fn confirm(active: &mut Active, min_speech_s: f64, now: f64, events: &mut Vec<VadEvent>) {
    if !active.confirmed && active.speech_s >= min_speech_s - EPS {
        active.confirmed = true;
        events.push(VadEvent::SpeechStarted {
            onset: active.onset,
            detected_at: now,
        });
    }
}

/// First-order DC blocker y[n] = x[n] - x[n-1] + R y[n-1], R = 0.97 (corner about 78 Hz at 16 kHz).
#[derive(Default)]
struct DcBlocker {
    x1: f32,
    y1: f32,
}

impl DcBlocker {
    const R: f32 = 0.97;

    fn filter(&mut self, x: f32) -> f32 {
        let y = x - self.x1 + Self::R * self.y1;
        self.x1 = x;
        self.y1 = y;
        y
    }
}

/// RMS energy of the high-passed frame in dBFS (-120 for silence).
fn frame_energy_db(frame: &[f32], dc: &mut DcBlocker) -> f32 {
    let sum: f64 = frame
        .iter()
        .map(|&x| {
            let y = f64::from(dc.filter(x));
            y * y
        })
        .sum();
    amplitude_db((sum / frame.len() as f64).sqrt() as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tone(seconds: f64, amplitude: f32) -> Vec<f32> {
        let n = (seconds * 16_000.0).round() as usize;
        (0..n)
            .map(|i| amplitude * (2.0 * std::f32::consts::PI * 300.0 * i as f32 / 16_000.0).sin())
            .collect()
    }

    fn run(samples: &[f32], config: VadConfig, start: f64) -> Vec<VadEvent> {
        let mut vad = VoiceActivityDetector::new(config, start);
        let mut events = Vec::new();
        // Odd block sizes: framing must not depend on how samples arrive.
        for block in samples.chunks(777) {
            vad.push(block, &mut events);
        }
        vad.finish(&mut events);
        events
    }

    /// A soft start: after 1 s at -60 dBFS, 0.1 s of tone at -52 dBFS (8 dB above the floor:
    /// enough to continue speech, not to start it), then a loud tone from 6.1 s. The loud frame
    /// starts speech, and the five soft frames before it are taken back into it: onset 6.0 s.
    #[test]
    fn soft_lead_in_moves_the_onset_back() {
        let mut samples: Vec<f32> = (0..16_000)
            .map(|i| if i % 2 == 0 { 0.001 } else { -0.001 })
            .collect();
        samples.extend(tone(0.1, 0.0035));
        samples.extend(tone(0.5, 0.3));
        samples.extend(vec![0.0f32; 16_000]);
        let events = run(&samples, VadConfig::default(), 5.0);
        let VadEvent::SpeechStarted { onset, .. } = events[0] else {
            panic!("first event {:?}", events[0]);
        };
        assert!((onset - 6.0).abs() < 1e-9, "onset {onset}");
        let Some(VadEvent::Utterance(u)) = events.last() else {
            panic!("last event {:?}", events.last());
        };
        assert!((u.onset - 6.0).abs() < 1e-9 && u.start <= u.onset);
    }

    /// 1 s of quiet (-60 dBFS), 0.5 s of tone, 1 s of quiet, starting at 5.0 s: onset at exactly
    /// 6.0 s (frame-aligned), SpeechStarted at 6.1 s (min_speech 0.1 s). The tone stops abruptly
    /// at -0.035; the DC blocker's decay of that step (-42 dBFS over the next frame, above the
    /// -54 dB continue threshold) keeps one more frame: end 6.52 s, the utterance at 7.02 s
    /// (hangover 0.5 s), samples from 5.75 s (pre-roll 0.25 s) to 7.02 s = 20 320.
    #[test]
    fn tone_burst_gives_onset_end_and_preroll() {
        let mut s = vec![0.001f32; 16_000];
        for (i, x) in s.iter_mut().enumerate() {
            *x *= if i % 2 == 0 { 1.0 } else { -1.0 };
        }
        let mut samples = s.clone();
        samples.extend(tone(0.5, 0.3));
        samples.extend(&s);
        let events = run(&samples, VadConfig::default(), 5.0);
        assert_eq!(events.len(), 3, "{events:?}");
        let VadEvent::SpeechStarted { onset, detected_at } = events[0] else {
            panic!("first event {:?}", events[0]);
        };
        assert!((onset - 6.0).abs() < 1e-9);
        assert!((detected_at - 6.1).abs() < 1e-9);
        // 0.1 s (pause_s) after the last speech frame, at 6.62 s, the pause is reported with
        // the 0.87 s heard so far.
        let VadEvent::Paused(paused) = &events[1] else {
            panic!("second event {:?}", events[1]);
        };
        assert!((paused.emitted_at - 6.62).abs() < 1e-9);
        assert_eq!(paused.samples.len(), 13_920);
        let VadEvent::Utterance(u) = &events[2] else {
            panic!("third event {:?}", events[2]);
        };
        assert!((u.onset - 6.0).abs() < 1e-9);
        assert!((u.end - 6.52).abs() < 1e-9);
        assert!((u.emitted_at - 7.02).abs() < 1e-9);
        assert!((u.start - 5.75).abs() < 1e-9);
        assert_eq!(u.samples.len(), 20_320);
        assert_eq!(u.pause, paused.pause);
        assert_eq!(u.heard_samples(), &paused.samples[..]);
        // Work begun at the pause is ready by the close if it takes under 0.4 s.
        assert!((u.value_ready_at(0.3) - 7.02).abs() < 1e-9);
        assert!((u.value_ready_at(0.6) - 7.22).abs() < 1e-9);
    }

    /// Speech that resumes after a pause shorter than the hangover supersedes that pause: two
    /// 0.3 s tones 0.2 s apart report two pauses, and the utterance names the second, so
    /// what was heard is all of the speech.
    #[test]
    fn speech_resuming_supersedes_the_pause() {
        let quiet: Vec<f32> = (0..16_000)
            .map(|i| if i % 2 == 0 { 0.001 } else { -0.001 })
            .collect();
        let mut samples = quiet.clone();
        samples.extend(tone(0.3, 0.3));
        samples.extend(&quiet[..3_200]);
        samples.extend(tone(0.3, 0.3));
        samples.extend(&quiet);
        let events = run(&samples, VadConfig::default(), 0.0);
        let pauses: Vec<f64> = events
            .iter()
            .filter_map(|e| match e {
                VadEvent::Paused(p) => Some(p.emitted_at),
                _ => None,
            })
            .collect();
        assert_eq!(pauses.len(), 2, "{events:?}");
        assert!((pauses[0] - 1.42).abs() < 1e-9, "{pauses:?}");
        assert!((pauses[1] - 1.92).abs() < 1e-9, "{pauses:?}");
        let VadEvent::Utterance(u) = events.last().unwrap() else {
            panic!("last event {:?}", events.last());
        };
        let pause = u.pause.expect("the second pause ended it");
        assert!((pause.at - 1.92).abs() < 1e-9);
        assert!((u.end - 1.82).abs() < 1e-9);
        assert_eq!(
            pause.samples,
            ((1.92 - 0.75) * 16_000.0_f64).round() as usize
        );
        assert_eq!(u.heard_samples().len(), pause.samples);
    }

    /// A 60 ms click is shorter than min_speech_s (100 ms): no event at all.
    #[test]
    fn short_click_is_ignored() {
        let mut samples = vec![0.0f32; 8_000];
        samples.extend(tone(0.06, 0.5));
        samples.extend(vec![0.0f32; 16_000]);
        assert!(run(&samples, VadConfig::default(), 0.0).is_empty());
    }

    /// Someone who never pauses (a tone pulsed 200 ms on, 60 ms off, from 0.5 s to 20 s: dips,
    /// but shorter than the hangover) is cut every max_utterance_s (10 s here): one from 0.5 s
    /// emitted at 10.5 s, the next starting at once at 10.5 s and closed when the stream ends.
    #[test]
    fn endless_speech_is_cut_at_max_utterance() {
        let mut samples = vec![0.0f32; 8_000];
        let pulse = tone(0.2, 0.2);
        for _ in 0..75 {
            samples.extend(&pulse);
            samples.extend([0.0f32; 960]);
        }
        let config = VadConfig {
            max_utterance_s: 10.0,
            ..VadConfig::default()
        };
        assert_eq!(config.max_samples_s(), 10.75);
        let events = run(&samples, config, 0.0);
        let utterances: Vec<&Utterance> = events
            .iter()
            .filter_map(|e| match e {
                VadEvent::Utterance(u) => Some(u),
                _ => None,
            })
            .collect();
        assert_eq!(utterances.len(), 2, "{events:?}");
        assert!(
            utterances
                .iter()
                .all(|u| u.samples.len() as f64 <= 10.75 * 16_000.0)
        );
        assert!((utterances[0].onset - 0.5).abs() < 1e-9);
        assert!((utterances[0].emitted_at - 10.5).abs() < 1e-9);
        assert!((utterances[1].onset - 10.5).abs() < 1e-9);
        assert!((utterances[1].emitted_at - 20.0).abs() < 1e-9);
    }

    /// Steady noise switching on (white, -30 dBFS RMS, after 1 s at -70 dBFS) reads as speech at
    /// first, since the onset must be reported at once, but after `steady_s` (1 s) without a dip
    /// it becomes the floor: one utterance ending about 1 s after the onset (its last frame above
    /// the old threshold), then nothing for the remaining 8 s.
    #[test]
    fn noise_switching_on_becomes_background() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut noise = |rms: f32, n: usize| -> Vec<f32> {
            let a = rms * 3f32.sqrt();
            (0..n).map(|_| rng.random_range(-a..a)).collect()
        };
        let mut samples = noise(0.000_316, 16_000);
        samples.extend(noise(0.031_6, 9 * 16_000));
        let events = run(&samples, VadConfig::default(), 0.0);
        // Started, the pause where the noise became the floor, and the close.
        assert_eq!(events.len(), 3, "{events:?}");
        let VadEvent::Utterance(u) = &events[2] else {
            panic!("{events:?}")
        };
        assert!((u.onset - 1.0).abs() < 1e-9, "{u:?}");
        assert!(
            u.end - u.onset <= 1.02 && u.emitted_at - u.onset <= 1.52,
            "{:?}",
            (u.end, u.emitted_at)
        );
    }

    /// A DC offset step (a mic being plugged in) is not speech: the high-pass removes it.
    #[test]
    fn dc_offset_is_not_speech() {
        let mut samples = vec![0.0f32; 8_000];
        samples.extend(vec![0.3f32; 32_000]);
        assert!(run(&samples, VadConfig::default(), 0.0).is_empty());
    }
}
