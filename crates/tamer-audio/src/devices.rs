//! The audio host's devices, listed and found by cpal's persistent id, for both directions:
//! microphones ([`input_devices`]) and speakers ([`output_devices`]).

use cpal::traits::{DeviceTrait, HostTrait};

use crate::AudioError;

/// A device as a picker shows it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AudioDevice {
    /// cpal's persistent id (`host:device`, e.g. `alsa:pulse`): what a picker remembers and
    /// what [`crate::MicConfig::on_device`] and [`crate::Speaker::open`] take.
    pub id: String,
    /// The name to show.
    pub name: String,
    /// Whether it is the system's default for its direction.
    pub is_default: bool,
}

/// An input device (a microphone).
pub type InputDevice = AudioDevice;
/// An output device (a speaker).
pub type OutputDevice = AudioDevice;

/// Which way the sound goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Direction {
    Input,
    Output,
}

impl Direction {
    fn word(self) -> &'static str {
        match self {
            Direction::Input => "input",
            Direction::Output => "output",
        }
    }

    /// The error of this direction's missing device.
    pub(crate) fn missing(self, reason: impl std::fmt::Display) -> AudioError {
        let reason = reason.to_string().trim_end_matches('.').to_string();
        match self {
            Direction::Input => AudioError::NoInputDevice { reason },
            Direction::Output => AudioError::NoOutputDevice { reason },
        }
    }

    fn default_device(self, host: &cpal::Host) -> Option<cpal::Device> {
        match self {
            Direction::Input => host.default_input_device(),
            Direction::Output => host.default_output_device(),
        }
    }
}

/// The input devices of the default audio host, the default first.
///
/// Fails with [`AudioError::NoInputDevice`] when the host cannot list devices at all; an
/// empty list means there is no microphone.
pub fn input_devices() -> Result<Vec<InputDevice>, AudioError> {
    list(Direction::Input)
}

/// The output devices of the default audio host, the default first.
pub fn output_devices() -> Result<Vec<OutputDevice>, AudioError> {
    list(Direction::Output)
}

fn list(direction: Direction) -> Result<Vec<AudioDevice>, AudioError> {
    let host = cpal::default_host();
    let default = direction.default_device(&host).and_then(|d| d.id().ok());
    let devices = match direction {
        Direction::Input => host.input_devices(),
        Direction::Output => host.output_devices(),
    }
    .map_err(|e| direction.missing(format!("listing {} devices: {e}", direction.word())))?;
    let mut devices: Vec<AudioDevice> = devices
        .filter_map(|device| {
            let id = device.id().ok()?;
            Some(AudioDevice {
                is_default: default.as_ref() == Some(&id),
                id: id.to_string(),
                name: device.to_string(),
            })
        })
        .collect();
    devices.sort_by_key(|d| !d.is_default);
    Ok(devices)
}

/// The device `wanted` names (an [`AudioDevice::id`]), or the default one; an unknown id is
/// refused with the ids that are listed.
pub(crate) fn find(direction: Direction, wanted: Option<&str>) -> Result<cpal::Device, AudioError> {
    let host = cpal::default_host();
    let Some(wanted) = wanted else {
        return direction.default_device(&host).ok_or_else(|| {
            direction.missing(format!(
                "the audio system lists no {} device",
                direction.word()
            ))
        });
    };
    let found = wanted
        .parse::<cpal::DeviceId>()
        .ok()
        .and_then(|id| host.device_by_id(&id))
        .filter(|d| match direction {
            Direction::Input => d.supports_input(),
            Direction::Output => d.supports_output(),
        });
    found.ok_or_else(|| {
        let listed: Vec<String> = list(direction)
            .unwrap_or_default()
            .into_iter()
            .map(|d| d.id)
            .collect();
        direction.missing(format!(
            "no {} device '{wanted}' (the audio system lists: {})",
            direction.word(),
            if listed.is_empty() {
                "none".to_string()
            } else {
                listed.join(", ")
            }
        ))
    })
}
