//! Ending a turn at a pause instead of after the hangover.
//!
//! The detector closes an utterance `hangover_s` (0.5 s) after the last speech, because a
//! speaker may only be drawing breath. But the speech path already transcribes the utterance
//! at each pause ([`VadEvent::Paused`], `pause_s` after the speech). When that transcript is
//! a finished sentence ("Good job.", "Go left!"), waiting longer tells nothing new: the
//! speech path may end the turn there, and its value reaches the learner `pause_s` plus the
//! transcription after the end of speech instead of the hangover after it.
//!
//! A turn never ends before `end_turn_silence_s` (0.3 s) of silence, longer than a speaker's
//! pause at a comma, so a fast transcript of "no" does not cut "no, wrong way" in two.
//!
//! [`TurnTaker`] sits between the detector and the speech path and rewrites the detector's
//! events accordingly. [`TurnTaker::end_turn`] closes the utterance as it stood at a pause
//! (at once, or once that silence has passed: [`TurnTaker::poll`]), unless speech has
//! resumed first; if speech then resumes before the detector's own close,
//! the rest is a new turn ([`VadEvent::SpeechStarted`] at its onset, its own pauses and its
//! own [`VadEvent::Utterance`]), and the detector's close of an utterance whose turn already
//! ended is dropped. Every `SpeechStarted` is still followed by exactly one `Utterance`.
//!
//! The live paths call [`TurnTaker::end_turn`] when the transcript comes back; the virtual
//! clock's paths use [`take_turns`], which calls it at the time the transcript would have
//! come back.

use crate::SAMPLE_RATE;
use crate::pipeline::CaptureEvent;
use crate::vad::{Pause, Utterance, VadEvent};

/// Rewrites the detector's events where turns end at pauses (see the module docs).
#[derive(Debug, Default)]
pub struct TurnTaker {
    /// The least silence before a turn ends at a pause; `None`: turns wait for the close.
    silence: Option<f64>,
    /// The latest pause of the detector's open utterance that speech has not superseded:
    /// the detector's onset and the pause on the detector's samples.
    pending: Option<(f64, Pause)>,
    /// A turn the speech path ended, waiting for its silence: when it closes, and its
    /// closing utterance.
    ready: Option<(f64, Utterance)>,
    /// Where the open utterance's current turn begins, once a turn of it has ended.
    split: Option<Split>,
}

/// A detector utterance whose first turn (or turns) ended at a pause.
#[derive(Debug)]
struct Split {
    /// The detector's onset for the utterance.
    detector_onset: f64,
    /// Where the current turn's samples begin, on the detector's samples.
    from: usize,
    /// The current turn's onset; `None` until speech resumes after the ended turn.
    onset: Option<f64>,
}

impl TurnTaker {
    /// A taker that ends turns when asked once `silence` seconds have passed since the
    /// speech ([`crate::SegmentMode::turn_end_silence`]); with `None` it passes every event
    /// through unchanged.
    pub fn new(silence: Option<f64>) -> Self {
        Self {
            silence,
            ..Self::default()
        }
    }

    /// Passes one detector event on, rewritten into turns, to `out`, after the close of a
    /// turn whose silence ended before it.
    pub fn push(&mut self, event: VadEvent, out: &mut Vec<VadEvent>) {
        out.extend(self.poll_before(event.emitted_at()));
        match event {
            VadEvent::SpeechStarted { .. } => {
                self.pending = None;
                self.ready = None;
                self.split = None;
                out.push(event);
            }
            VadEvent::Resumed { onset, detected_at } => {
                self.pending = None;
                self.ready = None;
                match &mut self.split {
                    Some(split) if split.onset.is_none() => {
                        split.onset = Some(onset);
                        out.push(VadEvent::SpeechStarted { onset, detected_at });
                    }
                    _ => out.push(event),
                }
            }
            VadEvent::Paused(u) => {
                if let Some(pause) = u.pause {
                    self.pending = Some((u.onset, pause));
                }
                if let Some(turn) = self.current_turn(u) {
                    out.push(VadEvent::Paused(turn));
                }
            }
            VadEvent::Utterance(u) => {
                self.pending = None;
                self.ready = None;
                let turn = self.current_turn(u);
                self.split = None;
                if let Some(turn) = turn {
                    out.push(VadEvent::Utterance(turn));
                }
            }
        }
    }

    /// Ends the turn at the pause `paused` was reported with (an utterance this taker passed
    /// on as [`VadEvent::Paused`]), decided `now` on the detector's clock. Returns the turn's
    /// closing [`VadEvent::Utterance`] when its silence has passed; otherwise the close
    /// waits for [`TurnTaker::poll`] (or the next [`TurnTaker::push`]) and is dropped if
    /// speech resumes first. Nothing ends when speech has resumed or the utterance closed
    /// since the pause, or when ending turns is off.
    pub fn end_turn(&mut self, paused: &Utterance, now: f64) -> Option<VadEvent> {
        let silence = self.silence?;
        let pause = paused.pause?;
        let (_, detector_pause) = self.pending?;
        if detector_pause.at != pause.at {
            return None;
        }
        let mut closed = paused.clone();
        closed.samples.truncate(pause.samples);
        closed.emitted_at = now.max(pause.at).max(paused.end + silence);
        self.ready = Some((closed.emitted_at, closed));
        self.poll(now)
    }

    /// The close of a turn whose silence has passed by `now`, if one is waiting.
    pub fn poll(&mut self, now: f64) -> Option<VadEvent> {
        let due = self.ready.as_ref().is_some_and(|(at, _)| *at <= now);
        due.then(|| self.close_ready()).flatten()
    }

    /// [`TurnTaker::poll`] for an event at `time`: a turn due at the same time yields to
    /// the event, since speech resuming then would have been heard first.
    fn poll_before(&mut self, time: f64) -> Option<VadEvent> {
        let due = self.ready.as_ref().is_some_and(|(at, _)| *at < time);
        due.then(|| self.close_ready()).flatten()
    }

    fn close_ready(&mut self) -> Option<VadEvent> {
        let (_, closed) = self.ready.take()?;
        let (detector_onset, detector_pause) = self.pending.take()?;
        let from = self.split.as_ref().map_or(0, |s| s.from);
        self.split = Some(Split {
            detector_onset,
            from: from + closed.samples.len(),
            onset: None,
        });
        debug_assert_eq!(from + closed.samples.len(), detector_pause.samples);
        Some(VadEvent::Utterance(closed))
    }

    /// The part of a detector utterance that belongs to the current turn; `None` when its
    /// turn ended and no speech has come since.
    fn current_turn(&self, mut u: Utterance) -> Option<Utterance> {
        let Some(split) = self.split.as_ref().filter(|s| s.detector_onset == u.onset) else {
            return Some(u);
        };
        let onset = split.onset?;
        let from = split.from.min(u.samples.len());
        u.samples.drain(..from);
        u.start += from as f64 / f64::from(SAMPLE_RATE);
        u.onset = onset;
        u.pause = u.pause.map(|p| Pause {
            at: p.at,
            samples: p.samples.saturating_sub(from),
        });
        Some(u)
    }
}

/// What the speech path made of an utterance at a pause, for [`take_turns`].
#[derive(Debug, Clone, PartialEq)]
pub struct AtPause<J> {
    /// The value found (a transcript, a score): the close at this pause carries it
    /// ([`Turned::at_pause`]), so that nothing computes it again.
    pub value: J,
    /// Seconds after the pause that the value was ready and found to end the turn; `None`:
    /// the turn goes on.
    pub ends_turn_after: Option<f64>,
}

/// An event of [`take_turns`]: a capture event, and for the close of an utterance at a pause
/// that the speech path judged, the value it found there.
#[derive(Debug)]
pub struct Turned<J> {
    /// The event, rewritten into turns.
    pub event: CaptureEvent,
    /// For a [`VadEvent::Utterance`] whose samples end at a pause the judge returned a value
    /// for (the pause its turn ended at, or the detector's last pause before its close):
    /// that value.
    pub at_pause: Option<J>,
}

/// The capture events of a recording with turns ended where `judge` says, on the virtual
/// clock: `judge` sees each pause's utterance as the speech path would (it transcribes at
/// every pause, whether or not turns may end) and returns what it found there, if anything
/// ([`AtPause`]). A turn ends when its value ends it, or once `silence` has passed since
/// the speech, unless speech resumed first; with `silence` `None`, turns wait for the close.
/// Each close carries the value judged at its pause. Events keep their time order.
pub fn take_turns<J: Clone>(
    events: impl IntoIterator<Item = CaptureEvent>,
    silence: Option<f64>,
    mut judge: impl FnMut(&Utterance) -> Option<AtPause<J>>,
) -> Vec<Turned<J>> {
    let mut taker = TurnTaker::new(silence);
    let mut out = Values::default();
    let mut turned = Vec::new();
    let mut decision: Option<(f64, Utterance)> = None;
    for event in events {
        let time = match &event {
            CaptureEvent::Speech(e) => e.emitted_at(),
            CaptureEvent::Level(l) => l.time,
            CaptureEvent::DeviceLost(_) => f64::INFINITY,
        };
        if let Some((at, paused)) = decision.take_if(|(at, _)| *at < time) {
            out.extend(taker.end_turn(&paused, at));
        }
        let CaptureEvent::Speech(speech) = event else {
            out.extend(taker.poll_before(time));
            out.events.push(Turned {
                event,
                at_pause: None,
            });
            continue;
        };
        taker.push(speech, &mut turned);
        for e in turned.drain(..) {
            if let VadEvent::Paused(paused) = &e
                && let Some(found) = judge(paused)
            {
                if let (Some(after), Some(_)) = (found.ends_turn_after, silence) {
                    decision = Some((paused.emitted_at + after.max(0.0), paused.clone()));
                }
                out.judged = (paused.pause).map(|p| (paused.onset, p.at, found.value));
            }
            out.extend(Some(e));
        }
    }
    if let Some((at, paused)) = decision {
        out.extend(taker.end_turn(&paused, at));
    }
    out.extend(taker.poll(f64::INFINITY));
    out.events
}

/// [`take_turns`]'s output as it grows, and the latest value judged at a pause.
struct Values<J> {
    events: Vec<Turned<J>>,
    /// The turn's onset, the pause's time and the value judged there.
    judged: Option<(f64, f64, J)>,
}

impl<J> Default for Values<J> {
    fn default() -> Self {
        Self {
            events: Vec::new(),
            judged: None,
        }
    }
}

impl<J: Clone> Values<J> {
    /// Appends speech events; a close at the judged pause carries its value.
    fn extend(&mut self, events: impl IntoIterator<Item = VadEvent>) {
        for event in events {
            let at_pause = match (&event, &self.judged) {
                (VadEvent::Utterance(u), Some((onset, at, value)))
                    if u.onset == *onset && u.pause.is_some_and(|p| p.at == *at) =>
                {
                    Some(value.clone())
                }
                _ => None,
            };
            self.events.push(Turned {
                event: CaptureEvent::Speech(event),
                at_pause,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vad::{VadConfig, VoiceActivityDetector};

    /// The detector's default least silence before a turn ends.
    const SILENCE: Option<f64> = Some(0.3);

    fn tone(seconds: f64) -> Vec<f32> {
        let n = (seconds * 16_000.0).round() as usize;
        (0..n)
            .map(|i| 0.3 * (2.0 * std::f32::consts::PI * 300.0 * i as f32 / 16_000.0).sin())
            .collect()
    }

    fn quiet(seconds: f64) -> Vec<f32> {
        let n = (seconds * 16_000.0).round() as usize;
        (0..n)
            .map(|i| if i % 2 == 0 { 0.001 } else { -0.001 })
            .collect()
    }

    /// [`take_turns`]'s events where the judge finds a value at every pause and `ends` says
    /// after how long it ends the turn.
    fn turned(
        events: Vec<CaptureEvent>,
        silence: Option<f64>,
        ends: impl Fn(&Utterance) -> Option<f64>,
    ) -> Vec<CaptureEvent> {
        let judge = |u: &Utterance| {
            Some(AtPause {
                value: (),
                ends_turn_after: ends(u),
            })
        };
        (take_turns(events, silence, judge).into_iter())
            .map(|t| t.event)
            .collect()
    }

    /// Each close carries the value judged at its pause: with bursts 0.4 s apart and a
    /// 0.2 s transcript, the two turns carry their own pauses' values (judged at 1.42 s and
    /// 2.12 s, as above); where the first pause's transcript comes too late to end the turn
    /// and the second is not judged, the detector's one close carries nothing, since the
    /// value judged at 1.42 s is not of the samples it closes with.
    #[test]
    fn each_close_carries_the_value_judged_at_its_pause() {
        let values = |events: Vec<Turned<f64>>| -> Vec<Option<f64>> {
            (events.into_iter())
                .filter(|t| matches!(t.event, CaptureEvent::Speech(VadEvent::Utterance(_))))
                .map(|t| t.at_pause)
                .collect()
        };
        let judged_at = |u: &Utterance| u.pause.unwrap().at;
        let split = take_turns(two_bursts(0.4), SILENCE, |u| {
            Some(AtPause {
                value: judged_at(u),
                ends_turn_after: Some(0.2),
            })
        });
        let carried = values(split);
        assert_eq!(carried.len(), 2);
        assert!((carried[0].unwrap() - 1.42).abs() < 1e-9, "{carried:?}");
        assert!((carried[1].unwrap() - 2.12).abs() < 1e-9, "{carried:?}");
        let late = take_turns(two_bursts(0.4), SILENCE, |u| {
            (judged_at(u) < 1.5).then(|| AtPause {
                value: judged_at(u),
                ends_turn_after: Some(0.35),
            })
        });
        assert_eq!(values(late), [None]);
        // Not judged to end the turn: the detector's close carries its last pause's value.
        let waiting = take_turns(two_bursts(0.4), SILENCE, |u| {
            Some(AtPause {
                value: judged_at(u),
                ends_turn_after: None,
            })
        });
        let carried = values(waiting);
        assert!((carried[0].unwrap() - 2.12).abs() < 1e-9, "{carried:?}");
    }

    /// 1 s quiet, 0.3 s tone, `gap` s quiet, 0.3 s tone, 1 s quiet, through the detector.
    fn two_bursts(gap: f64) -> Vec<CaptureEvent> {
        let mut samples = quiet(1.0);
        samples.extend(tone(0.3));
        samples.extend(quiet(gap));
        samples.extend(tone(0.3));
        samples.extend(quiet(1.0));
        detect(&samples)
    }

    /// The default detector's events for `samples`, from time 0.
    fn detect(samples: &[f32]) -> Vec<CaptureEvent> {
        let mut vad = VoiceActivityDetector::new(VadConfig::default(), 0.0);
        let mut events = Vec::new();
        vad.push(samples, &mut events);
        vad.finish(&mut events);
        events.into_iter().map(CaptureEvent::Speech).collect()
    }

    fn speech(events: &[CaptureEvent]) -> Vec<&VadEvent> {
        (events.iter())
            .filter_map(|e| match e {
                CaptureEvent::Speech(s) => Some(s),
                _ => None,
            })
            .collect()
    }

    fn closes(events: &[CaptureEvent]) -> Vec<&Utterance> {
        (speech(events).into_iter())
            .filter_map(|e| match e {
                VadEvent::Utterance(u) => Some(u),
                _ => None,
            })
            .collect()
    }

    /// Two bursts 0.4 s apart: the detector makes one utterance of them (the gap is shorter
    /// than the 0.5 s hangover), pausing at 1.42 s and resuming at 1.70 s (heard at 1.72 s).
    /// A transcript that takes 0.2 s ends the first turn at 1.62 s, before the speech
    /// resumes: two turns, the first closed at 1.62 s with the 0.67 s heard up to its pause,
    /// the second starting at 1.70 s and closed 0.2 s after its own pause at 2.12 s. A
    /// transcript of the first pause that takes 0.35 s comes back after the speech resumed,
    /// and the detector's one utterance stands.
    #[test]
    fn a_turn_ends_at_a_pause_unless_speech_resumes_first() {
        let split = turned(two_bursts(0.4), SILENCE, |_| Some(0.2));
        let kinds: Vec<String> = (speech(&split).iter())
            .map(|e| {
                format!("{e:?}")
                    .split([' ', '('])
                    .next()
                    .unwrap()
                    .to_string()
            })
            .collect();
        assert_eq!(
            kinds,
            [
                "SpeechStarted",
                "Paused",
                "Utterance",
                "SpeechStarted",
                "Paused",
                "Utterance"
            ],
            "{split:?}"
        );
        let turns = closes(&split);
        assert!((turns[0].onset - 1.0).abs() < 1e-9, "{:?}", turns[0]);
        assert!((turns[0].emitted_at - 1.62).abs() < 1e-9, "{:?}", turns[0]);
        assert_eq!(turns[0].samples.len(), turns[0].pause.unwrap().samples);
        assert!((turns[0].samples.len() as f64 / 16_000.0 - 0.67).abs() < 1e-9);
        assert!((turns[1].onset - 1.7).abs() < 1e-9, "{:?}", turns[1]);
        assert!((turns[1].emitted_at - 2.32).abs() < 1e-9, "{:?}", turns[1]);
        // The second turn's samples are the detector's from the first pause to the second.
        let whole = closes(&two_bursts(0.4))[0].samples.clone();
        let from = turns[0].samples.len();
        assert_eq!(
            &turns[1].samples[..],
            &whole[from..from + turns[1].samples.len()]
        );
        assert!((turns[1].samples.len() as f64 / 16_000.0 - 0.7).abs() < 1e-9);
        assert!((turns[1].start - (turns[0].start + 0.67)).abs() < 1e-9);

        let late = turned(two_bursts(0.4), SILENCE, |u| {
            (u.pause.unwrap().at < 1.5).then_some(0.35)
        });
        assert_eq!(closes(&late).len(), 1);
        assert_eq!(closes(&late)[0].samples, whole);
        assert!((closes(&late)[0].emitted_at - 2.52).abs() < 1e-9);
    }

    /// A fast transcript (0.05 s) still waits for 0.3 s of silence: with bursts 0.4 s apart
    /// the first turn ends at 1.62 s, not 1.47 s; with bursts 0.25 s apart the speech resumes
    /// (heard at 1.57 s) before the silence is up, and the detector's one utterance stands.
    #[test]
    fn a_turn_waits_for_the_least_silence_however_fast_its_transcript() {
        let split = turned(two_bursts(0.4), SILENCE, |_| Some(0.05));
        let turns = closes(&split);
        assert_eq!(turns.len(), 2, "{split:?}");
        assert!((turns[0].emitted_at - 1.62).abs() < 1e-9, "{:?}", turns[0]);
        let comma = turned(two_bursts(0.25), SILENCE, |u| {
            (u.pause.unwrap().at < 1.5).then_some(0.05)
        });
        assert_eq!(closes(&comma).len(), 1, "{comma:?}");
        assert_eq!(
            closes(&comma)[0].samples,
            closes(&two_bursts(0.25))[0].samples
        );
    }

    /// One burst: its turn ends 0.2 s after the pause (1.62 s) instead of at the hangover
    /// (1.82 s), and the detector's own close of it is dropped. Unfinished transcripts
    /// (`None`) and ending turns switched off leave the events as the detector made them.
    #[test]
    fn a_finished_turn_closes_once_and_unfinished_ones_wait_for_the_hangover() {
        let mut samples = quiet(1.0);
        samples.extend(tone(0.3));
        samples.extend(quiet(1.0));
        let detector = detect(&samples);
        let as_made = format!("{detector:?}");
        let ended = turned(copy(&detector), SILENCE, |_| Some(0.2));
        assert_eq!(closes(&ended).len(), 1);
        assert!((closes(&ended)[0].emitted_at - 1.62).abs() < 1e-9);
        assert!((closes(&detector)[0].emitted_at - 1.82).abs() < 1e-9);
        let waiting = turned(copy(&detector), SILENCE, |_| None);
        assert_eq!(format!("{waiting:?}"), as_made);
        let off = turned(copy(&detector), None, |_| Some(0.2));
        assert_eq!(format!("{off:?}"), as_made);
    }

    /// A copy of the speech events (capture events do not clone: a lost device's error).
    fn copy(events: &[CaptureEvent]) -> Vec<CaptureEvent> {
        (speech(events).into_iter().cloned())
            .map(CaptureEvent::Speech)
            .collect()
    }
}
