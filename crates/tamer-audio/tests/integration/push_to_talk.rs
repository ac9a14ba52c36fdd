//! Push-to-talk through the whole pipeline, as the microphone runs it: 48 kHz stereo in blocks.

use tamer_audio::{
    CaptureEvent, CapturePipeline, PushToTalkConfig, SegmentMode, VadConfig, VadEvent,
};

/// 2 s of a 48 kHz stereo 500 Hz sine (amplitude 0.4) in 10 ms blocks, starting at 50 s.
/// The press (at 50.5 s) is handled after 0.6 s of audio has arrived, the release at 51.5 s
/// while audio is still coming: SpeechStarted at the press, then an utterance from 50.4 s
/// (pre-roll 0.1 s) to 51.5 s = 17 600 samples of the sine (RMS 0.4/sqrt(2) = 0.2828).
#[test]
fn press_and_release_make_one_utterance() {
    let rate = 48_000;
    let frames: Vec<f32> = (0..2 * rate)
        .flat_map(|i| {
            let v = 0.4 * (2.0 * std::f32::consts::PI * 500.0 * i as f32 / rate as f32).sin();
            [v, v]
        })
        .collect();
    let mode = SegmentMode::PushToTalk(PushToTalkConfig::default());
    let mut pipeline = CapturePipeline::new(48_000, 2, &mode, 50.0).unwrap();
    let mut events = Vec::new();
    for (i, block) in frames.chunks(960).enumerate() {
        pipeline.push(block, &mut events);
        if i == 59 {
            pipeline.press(50.5, &mut events);
        }
        if i == 150 {
            pipeline.release(51.5, &mut events);
        }
    }
    pipeline.finish(&mut events);
    let speech: Vec<VadEvent> = events
        .into_iter()
        .filter_map(CaptureEvent::into_speech)
        .collect();
    assert_eq!(speech.len(), 2, "{speech:?}");
    assert_eq!(
        speech[0],
        VadEvent::SpeechStarted {
            onset: 50.5,
            detected_at: 50.5
        }
    );
    let VadEvent::Utterance(u) = &speech[1] else {
        panic!("{:?}", speech[1])
    };
    assert_eq!((u.onset, u.end), (50.5, 51.5));
    assert!((u.start - 50.4).abs() < 1e-9);
    assert_eq!(u.samples.len(), 17_600);
    let rms = (u.samples.iter().map(|x| x * x).sum::<f32>() / u.samples.len() as f32).sqrt();
    assert!((rms - 0.282_84).abs() < 2e-3, "rms {rms}");
}

/// In detector mode presses are ignored: silence with presses gives no speech event.
#[test]
fn presses_do_nothing_in_detector_mode() {
    let mode = SegmentMode::Vad(VadConfig::default());
    let mut pipeline = CapturePipeline::new(16_000, 1, &mode, 0.0).unwrap();
    let mut events = Vec::new();
    pipeline.press(0.1, &mut events);
    pipeline.push(&[0.0; 16_000], &mut events);
    pipeline.release(0.9, &mut events);
    pipeline.finish(&mut events);
    assert!(events.iter().all(|e| matches!(e, CaptureEvent::Level(_))));
    assert_eq!(events.len(), 20);
}
