//! The live microphone. Without a sound card (this build machine, CI) opening it must fail with
//! a clear NoInputDevice error, never a panic; with one, it must deliver level readings. A
//! device picked by an id the audio system does not list is refused with the ids it does list.
//! (tests/integration/live_microphone.rs captures from a real sound server.)

use std::time::Duration;

use tamer_audio::{AudioError, CaptureEvent, MicConfig, Microphone};

#[test]
fn open_gives_a_clear_error_or_live_levels() {
    match Microphone::open(MicConfig::default()) {
        Err(err) => {
            assert!(matches!(err, AudioError::NoInputDevice { .. }), "{err:?}");
            let text = err.to_string();
            eprintln!("{text}");
            assert!(text.starts_with("no microphone: "), "{text}");
            assert!(
                text.contains("--list-microphones") && text.contains("WAV"),
                "{text}"
            );
        }
        Ok(mic) => {
            assert!(mic.device_sample_rate() > 0 && mic.device_channels() > 0);
            let first = mic.events().recv_timeout(Duration::from_secs(3)).unwrap();
            assert!(matches!(first, CaptureEvent::Level(_)), "{first:?}");
        }
    }
}

#[test]
fn a_device_that_is_not_listed_is_refused_naming_the_ones_that_are() {
    let listed = tamer_audio::input_devices().expect("the default host lists its devices");
    let wanted = "alsa:no-such-microphone";
    let err = Microphone::open(MicConfig::default().on_device(Some(wanted.into())))
        .err()
        .expect("an unlisted device does not open");
    assert!(matches!(err, AudioError::NoInputDevice { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains(&format!("no input device '{wanted}'")),
        "{text}"
    );
    for device in &listed {
        assert!(
            text.contains(&device.id),
            "{} missing from: {text}",
            device.id
        );
    }
    assert!(
        listed.iter().filter(|d| d.is_default).count() <= 1,
        "at most one default: {listed:?}"
    );
}
