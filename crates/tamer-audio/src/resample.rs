//! Streaming conversion of mono audio from any sample rate to 16 kHz (rubato's FFT resampler).
//!
//! Used both by the live microphone path (blocks of whatever size the device delivers) and by WAV
//! loading (one long block), so recorded and live audio go through the same filter; playback
//! runs it the other way, from 16 kHz to the speaker's rate ([`StreamResampler::between`]). The
//! resampler's own delay is trimmed off, so output sample `k` corresponds exactly to input time
//! `k / 16000` s: the detector's onset times need no correction.

use audioadapter_buffers::direct::InterleavedSlice;
use rubato::{Fft, FixedSync, Indexing, Resampler};

use crate::{AudioError, INPUT_RATES, SAMPLE_RATE};

/// Input frames handed to rubato per call: about 21 ms at 48 kHz, short enough for live use.
const CHUNK: usize = 1024;

/// Converts a mono stream at `input_rate` to 16 kHz, block by block; a pass-through at 16 kHz.
pub(crate) struct StreamResampler {
    inner: Option<Inner>,
}

struct Inner {
    fft: Fft<f32>,
    ratio: f64,
    pending: Vec<f32>,
    out_buf: Vec<f32>,
    delay_left: usize,
    frames_in: u64,
    frames_out: u64,
}

impl StreamResampler {
    /// A resampler from `input_rate` Hz to 16 kHz.
    pub(crate) fn new(input_rate: u32) -> Result<Self, AudioError> {
        Self::between(input_rate, SAMPLE_RATE)
    }

    /// A resampler from `input_rate` Hz to `output_rate` Hz (each within [`INPUT_RATES`]).
    pub(crate) fn between(input_rate: u32, output_rate: u32) -> Result<Self, AudioError> {
        if input_rate == output_rate {
            return Ok(Self { inner: None });
        }
        let error = |rate: u32, reason: String| AudioError::Resample { rate, reason };
        for rate in [input_rate, output_rate] {
            if !INPUT_RATES.contains(&rate) {
                return Err(error(
                    rate,
                    format!(
                        "supported input rates are {} to {} Hz",
                        INPUT_RATES.start(),
                        INPUT_RATES.end()
                    ),
                ));
            }
        }
        let fft = Fft::<f32>::new(
            input_rate as usize,
            output_rate as usize,
            CHUNK,
            1,
            1,
            FixedSync::Input,
        )
        .map_err(|e| error(input_rate, e.to_string()))?;
        let out_buf = vec![0.0; fft.output_frames_max()];
        let delay_left = fft.output_delay();
        Ok(Self {
            inner: Some(Inner {
                fft,
                ratio: f64::from(output_rate) / f64::from(input_rate),
                pending: Vec::with_capacity(2 * CHUNK),
                out_buf,
                delay_left,
                frames_in: 0,
                frames_out: 0,
            }),
        })
    }

    /// Resamples `input` and appends every output sample that is ready to `out`.
    pub(crate) fn push(&mut self, input: &[f32], out: &mut Vec<f32>) {
        let Some(inner) = &mut self.inner else {
            out.extend_from_slice(input);
            return;
        };
        inner.frames_in += input.len() as u64;
        inner.pending.extend_from_slice(input);
        let mut used = 0;
        while inner.pending.len() - used >= inner.fft.input_frames_next() {
            let n = inner.fft.input_frames_next();
            used += n;
            inner.run(used - n, n, None, out);
        }
        inner.pending.drain(..used);
    }

    /// Flushes the tail: afterwards `out` has received exactly `ceil(n_in * output_rate /
    /// input_rate)` samples.
    pub(crate) fn finish(&mut self, out: &mut Vec<f32>) {
        let Some(inner) = &mut self.inner else {
            return;
        };
        let wanted = (inner.frames_in as f64 * inner.ratio).ceil() as u64;
        let tail = inner.pending.len();
        if tail > 0 {
            inner.run(0, tail, Some(tail), out);
            inner.pending.clear();
        }
        while inner.frames_out < wanted {
            inner.run(0, 0, Some(0), out);
        }
        let excess = (inner.frames_out - wanted) as usize;
        out.truncate(out.len() - excess);
        inner.frames_out = wanted;
    }
}

impl Inner {
    /// One rubato call on `pending[offset..offset + n]`; `partial` is set for the last, short
    /// chunk (rubato fills the rest with zeros).
    fn run(&mut self, offset: usize, n: usize, partial: Option<usize>, out: &mut Vec<f32>) {
        let input = &self.pending[offset..offset + n];
        let frames_out_max = self.out_buf.len();
        let adapter_in = InterleavedSlice::new(input, 1, n).expect("length matches frames");
        let mut adapter_out = InterleavedSlice::new_mut(&mut self.out_buf, 1, frames_out_max)
            .expect("length matches frames");
        let indexing = Indexing {
            input_offset: 0,
            output_offset: 0,
            partial_len: partial,
            active_channels_mask: None,
        };
        let (_, produced) = self
            .fft
            .process_into_buffer(&adapter_in, &mut adapter_out, Some(&indexing))
            .expect("buffers are sized from the resampler's own limits");
        let skip = self.delay_left.min(produced);
        self.delay_left -= skip;
        out.extend_from_slice(&self.out_buf[skip..produced]);
        self.frames_out += (produced - skip) as u64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(rate: u32, freq: f64, seconds: f64) -> Vec<f32> {
        let n = (f64::from(rate) * seconds) as usize;
        (0..n)
            .map(|i| {
                (0.5 * (2.0 * std::f64::consts::PI * freq * i as f64 / f64::from(rate)).sin())
                    as f32
            })
            .collect()
    }

    /// Pushing in odd-sized blocks gives the exact output length, keeps the amplitude
    /// (RMS 0.5/sqrt(2)) and the timing: output sample k is the 440 Hz sine at k/16000 s, up to
    /// the fraction of a sample that trimming a whole number of delay samples leaves (the best
    /// fitting lag must be under half an output sample, 31 us).
    #[test]
    fn streaming_44100_keeps_length_and_timing() {
        let input = sine(44_100, 440.0, 1.0);
        let mut r = StreamResampler::new(44_100).unwrap();
        let mut out = Vec::new();
        for block in input.chunks(441) {
            r.push(block, &mut out);
        }
        r.finish(&mut out);
        assert_eq!(out.len(), 16_000);
        // Away from the edges, where the filter sees zeros.
        let inner = &out[800..15_200];
        let max_err_at = |lag: f64| {
            inner
                .iter()
                .enumerate()
                .map(|(k, &a)| {
                    let t = (k + 800) as f64 / 16_000.0 - lag;
                    (f64::from(a) - 0.5 * (2.0 * std::f64::consts::PI * 440.0 * t).sin()).abs()
                })
                .fold(0.0f64, f64::max)
        };
        let (best_lag, best_err) = (-62..=62)
            .map(|us| (f64::from(us) * 1e-6, max_err_at(f64::from(us) * 1e-6)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert!(best_lag.abs() < 31.25e-6, "lag {best_lag}");
        assert!(best_err < 0.003, "max error {best_err} at lag {best_lag}");
        let rms = (inner.iter().map(|x| x * x).sum::<f32>() / inner.len() as f32).sqrt();
        assert!((rms - 0.353_553).abs() < 1e-3, "rms {rms}");
    }

    #[test]
    fn sixteen_khz_passes_through() {
        let input = sine(16_000, 300.0, 0.1);
        let mut r = StreamResampler::new(16_000).unwrap();
        let mut out = Vec::new();
        r.push(&input, &mut out);
        r.finish(&mut out);
        assert_eq!(out, input);
    }

    #[test]
    fn zero_rate_is_an_error() {
        assert!(matches!(
            StreamResampler::new(0),
            Err(AudioError::Resample { rate: 0, .. })
        ));
    }

    /// A rate far from 16 kHz would size the filter by its ratio (2 GHz: gigabytes); such
    /// rates are refused before rubato allocates anything.
    #[test]
    fn rates_beyond_the_supported_range_are_errors() {
        for rate in [999, 768_001, u32::MAX / 2, u32::MAX] {
            assert!(
                matches!(StreamResampler::new(rate), Err(AudioError::Resample { rate: r, .. }) if r == rate),
                "{rate}"
            );
        }
        for rate in [1_000, 8_000, 768_000] {
            assert!(StreamResampler::new(rate).is_ok(), "{rate}");
        }
    }
}
