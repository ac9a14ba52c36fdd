//! Where a live stream's samples fall on the caller's clock, from the times its callbacks
//! arrive.
//!
//! A callback can only arrive after its last sample was captured, so each arrival bounds the
//! stream's start from above: `arrival - frames so far / rate`. The earliest bound over the
//! stream's first [`ANCHOR_WINDOW_S`] is its start ([`Anchor`]); a callback that the scheduler
//! delays only raises its own bound, so load cannot make the start late. After that,
//! [`SampleClock`] counts frames from the start and checks the count against the earliest bound
//! of every [`DRIFT_WINDOW_S`]: a sound card whose crystal runs slow or fast, or a sound server
//! that skips samples, moves the count by silence or by dropped samples.
//!
//! Two easier readings are wrong through PulseAudio's ALSA plugin (RESULTS.md, "The live
//! path", has the measurements): the clock read when the stream is built is early by the time
//! the server takes to deliver the first samples, and cpal's callback-to-capture gap reports
//! buffering in the stream's first second that the callbacks' own pace shows is not there.

/// How much audio the stream's start is judged over: enough callbacks that one arrives on time.
pub(crate) const ANCHOR_WINDOW_S: f64 = 0.5;

/// How much audio each drift check spans: long, so that a stretch of late callbacks (a loaded
/// machine) leaves at least one on-time arrival in it.
pub(crate) const DRIFT_WINDOW_S: f64 = 10.0;

/// How far the count may be from the earliest arrival of a drift window before it is moved.
/// More than a callback period and its scheduling jitter, so an on-time stream never moves.
pub(crate) const DRIFT_TOLERANCE_S: f64 = 0.04;

/// The stream's start, judged over its first [`ANCHOR_WINDOW_S`] of callbacks.
pub(crate) struct Anchor {
    rate: f64,
    frames: u64,
    earliest: f64,
}

impl Anchor {
    /// An anchor for a stream of `rate` frames per second.
    pub(crate) fn new(rate: u32) -> Self {
        Self {
            rate: f64::from(rate),
            frames: 0,
            earliest: f64::INFINITY,
        }
    }

    /// The start the callbacks seen so far allow (`None` before the first).
    pub(crate) fn earliest(&self) -> Option<f64> {
        self.earliest.is_finite().then_some(self.earliest)
    }

    /// Counts one callback (`lost` frames that never reached the capture thread, then `frames`
    /// delivered, arriving at `arrived_at`); the stream's start once the window is full.
    pub(crate) fn observe(&mut self, lost: usize, frames: usize, arrived_at: f64) -> Option<f64> {
        self.frames += (lost + frames) as u64;
        let bound = arrived_at - self.frames as f64 / self.rate;
        self.earliest = self.earliest.min(bound);
        (self.frames as f64 >= ANCHOR_WINDOW_S * self.rate).then_some(self.earliest)
    }
}

/// How to put a callback's frames on the count.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Alignment {
    /// Push this many frames of silence before them.
    Pad(usize),
    /// Leave out this many of their first frames.
    Drop(usize),
}

/// The stream's frame count from its start, kept on the callbacks' arrival times.
pub(crate) struct SampleClock {
    rate: f64,
    start: f64,
    /// Frames pushed so far, silence included.
    frames: i64,
    /// Frames still to insert (positive) or leave out (negative) to follow the device.
    owed: i64,
    /// The earliest `arrival - count time` in the current drift window.
    window_earliest: f64,
    window_frames: i64,
}

impl SampleClock {
    /// A count for a stream of `rate` frames per second whose first frame is at `start`.
    pub(crate) fn new(rate: u32, start: f64) -> Self {
        Self {
            rate: f64::from(rate),
            start,
            frames: 0,
            owed: 0,
            window_earliest: f64::INFINITY,
            window_frames: 0,
        }
    }

    /// Where one callback's frames go (see [`Anchor::observe`] for the arguments); counts them.
    pub(crate) fn align(&mut self, lost: usize, frames: usize, arrived_at: f64) -> Alignment {
        let frames = frames as i64;
        self.owed += lost as i64;
        let through = self.frames + self.owed + frames;
        let lateness = arrived_at - (self.start + through as f64 / self.rate);
        self.window_earliest = self.window_earliest.min(lateness);
        self.window_frames += frames;
        if self.window_frames as f64 >= DRIFT_WINDOW_S * self.rate {
            if self.window_earliest.abs() > DRIFT_TOLERANCE_S {
                self.owed += (self.window_earliest * self.rate).round() as i64;
            }
            self.window_earliest = f64::INFINITY;
            self.window_frames = 0;
        }
        // What a short callback cannot give up is left out of the next ones.
        let shift = self.owed.max(-frames);
        self.owed -= shift;
        self.frames += shift + frames;
        if shift >= 0 {
            Alignment::Pad(shift as usize)
        } else {
            Alignment::Drop(shift.unsigned_abs() as usize)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RATE: u32 = 48_000;
    const PERIOD: usize = 512;

    /// Arrival of callback `i` of a steady stream starting at `start`, `delay` after its last
    /// frame, the device's clock running at `speed` times the caller's.
    fn arrival(start: f64, i: usize, delay: f64, speed: f64) -> f64 {
        start + ((i + 1) * PERIOD) as f64 / f64::from(RATE) / speed + delay
    }

    fn anchor_of(arrivals: impl Iterator<Item = f64>) -> f64 {
        let mut anchor = Anchor::new(RATE);
        arrivals
            .filter_map(|t| anchor.observe(0, PERIOD, t))
            .next()
            .unwrap()
    }

    /// Callbacks 2 ms after their last frame, the first ten of them 0.3 s late (a stalled
    /// server): the start is 10.0 s plus the 2 ms, not moved by the late ones.
    #[test]
    fn the_anchor_takes_the_earliest_bound() {
        let start = anchor_of((0..100).map(|i| {
            let late = if i < 10 { 0.3 } else { 0.0 };
            arrival(10.0, i, 0.002, 1.0) + late
        }));
        assert!((start - 10.002).abs() < 1e-9, "{start}");
    }

    /// Pushes `n` callbacks through a count started at 0; the total silence padded and frames
    /// dropped.
    fn run(clock: &mut SampleClock, n: usize, at: impl Fn(usize) -> f64) -> (usize, usize) {
        let (mut padded, mut dropped) = (0, 0);
        for i in 0..n {
            match clock.align(0, PERIOD, at(i)) {
                Alignment::Pad(k) => padded += k,
                Alignment::Drop(k) => dropped += k,
            }
        }
        (padded, dropped)
    }

    /// A minute on time with up to 30 ms of jitter, and a 5 s stretch in which every callback
    /// is 0.2 s late (a loaded machine): the count never moves.
    #[test]
    fn late_callbacks_do_not_move_the_count() {
        let mut clock = SampleClock::new(RATE, 0.0);
        let n = 60 * RATE as usize / PERIOD;
        let (padded, dropped) = run(&mut clock, n, |i| {
            let jitter = 0.03 * ((i * 7919) % 100) as f64 / 100.0;
            let loaded = if (2000..2470).contains(&i) { 0.2 } else { 0.0 };
            arrival(0.0, i, 0.001, 1.0) + jitter + loaded
        });
        assert_eq!((padded, dropped), (0, 0));
    }

    /// A minute from a device whose clock runs at `speed` times the caller's: the frames
    /// padded, the frames dropped, and how far the count then is from the caller's clock (s).
    fn a_minute_at(speed: f64) -> (usize, usize, f64) {
        let mut clock = SampleClock::new(RATE, 0.0);
        let n = 60 * RATE as usize / PERIOD;
        let (padded, dropped) = run(&mut clock, n, |i| arrival(0.0, i, 0.0, speed));
        let moved = (padded as f64 - dropped as f64) / f64::from(RATE);
        let off = 60.0 * (1.0 / speed - 1.0) - moved;
        (padded, dropped, off.abs())
    }

    /// A device 0.1% slow delivers 60 s of frames in 60.06 s: the count pads silence for the
    /// gap (about 2,880 frames), so it ends within the tolerance of the caller's clock.
    #[test]
    fn a_slow_device_is_padded() {
        let (padded, dropped, off) = a_minute_at(0.999);
        assert_eq!(dropped, 0);
        assert!(
            padded > 0 && off <= DRIFT_TOLERANCE_S + 0.011,
            "padded {padded}"
        );
    }

    /// A device 0.1% fast: the count drops frames instead.
    #[test]
    fn a_fast_device_loses_frames() {
        let (padded, dropped, off) = a_minute_at(1.001);
        assert_eq!(padded, 0);
        assert!(
            dropped > 0 && off <= DRIFT_TOLERANCE_S + 0.011,
            "dropped {dropped}"
        );
    }

    /// Frames lost before a callback are silence at once, whatever the drift check says.
    #[test]
    fn lost_frames_become_silence() {
        let mut clock = SampleClock::new(RATE, 0.0);
        assert_eq!(
            clock.align(0, PERIOD, arrival(0.0, 0, 0.0, 1.0)),
            Alignment::Pad(0)
        );
        assert_eq!(
            clock.align(PERIOD, PERIOD, arrival(0.0, 2, 0.0, 1.0)),
            Alignment::Pad(PERIOD)
        );
    }
}
