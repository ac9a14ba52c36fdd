//! Where a session's numbers came from: the build, the learner each condition trained, the
//! models and the audio device, recorded in the log when a session starts or resumes and
//! carried into `sessions.csv`.
//!
//! A reviewer re-running an analysis, or a lab comparing its sessions across months, needs
//! to know which build ran, with which weights and through which microphone; the protocol's
//! hash and text are recorded beside it ([`crate::Event::SessionStarted`]).
use std::collections::BTreeMap;
use std::time::SystemTime;

use serde::{Deserialize, Serialize};
use tamer_learner::LearnerConfig;
use tamer_models::ModelsDir;
use tamer_models::manifest::Manifest;

use crate::Protocol;
use crate::markers::MarkerStream;

/// The program that ran a session: its version and, when built from a git checkout, the
/// commit. The binary knows its own commit (its build script reads it), so it passes this in.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Build {
    /// The tamer-lab version (Cargo's package version).
    pub version: String,
    /// The git commit HEAD was at when it was built (edits not yet committed are not
    /// seen); None when built outside a checkout.
    pub git_commit: Option<String>,
}

impl Build {
    /// This library's version, without a commit: what tests and embedders that do not
    /// know their build record.
    pub fn library() -> Self {
        Self {
            version: env!("CARGO_PKG_VERSION").to_owned(),
            git_commit: None,
        }
    }
}

/// The audio input a session listens on.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct AudioSource {
    /// The device's name as the sound system gives it, or what stands in for one (a
    /// headless script's recordings).
    pub device: String,
    /// The rate the device delivers, in Hz, before resampling to Whisper's 16 kHz.
    pub sample_rate: u32,
}

impl AudioSource {
    /// A headless session: recorded WAV files replayed on a virtual clock, resampled to
    /// 16 kHz as they are read.
    pub fn headless_script() -> Self {
        Self {
            device: "recordings replayed by a headless script".to_owned(),
            sample_rate: 16_000,
        }
    }
}

/// What a session ran with, recorded at its start (and again at each resume, since the
/// build or the microphone may have changed in between).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The program.
    pub build: Build,
    /// When it was recorded, ISO 8601 (RFC 3339) in UTC.
    pub started_at: String,
    /// Condition id, and `practice` when there is practice -> the learner configuration it
    /// trains (the protocol's section, or the preset), so a preset changed by a later
    /// release is still known.
    pub learner: BTreeMap<String, serde_json::Value>,
    /// Installed model file (relative to the models folder) -> its sha256 from the
    /// manifest; empty when no models are installed.
    pub models: BTreeMap<String, String>,
    /// The audio input; None when the session has none (keys only, or no microphone).
    pub audio: Option<AudioSource>,
    /// The marker stream the session sends to (Lab Streaming Layer), with its clock
    /// offset; None without one. Set by the session when a sink is attached.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub markers: Option<MarkerStream>,
}

impl Provenance {
    /// Collects what `protocol` runs with now. Reads the models' manifest (not the weights:
    /// the weights are checked against it when the speech models load).
    pub fn collect(
        build: Build,
        protocol: &Protocol,
        models: Option<&ModelsDir>,
        audio: Option<AudioSource>,
    ) -> Self {
        let to_value = |config: LearnerConfig| {
            serde_json::to_value(&config).unwrap_or(serde_json::Value::Null)
        };
        let learner = protocol
            .conditions
            .iter()
            .map(|spec| {
                let config = protocol.learner_for(spec.condition);
                (spec.condition.id().to_owned(), to_value(config))
            })
            .chain(
                (protocol.practice.iterations > 0)
                    .then(|| ("practice".to_owned(), to_value(protocol.practice_learner()))),
            )
            .collect();
        let models = models
            .and_then(|dir| Manifest::read(dir).ok())
            .map(|manifest| {
                manifest
                    .files
                    .into_iter()
                    .map(|(file, entry)| (file, entry.sha256))
                    .collect()
            })
            .unwrap_or_default();
        Self {
            build,
            started_at: iso8601_now(),
            learner,
            models,
            audio,
            markers: None,
        }
    }

    /// The models as one cell: `file=sha256` pairs joined by `;`.
    pub fn models_cell(&self) -> String {
        self.models
            .iter()
            .map(|(file, sha)| format!("{file}={sha}"))
            .collect::<Vec<_>>()
            .join(";")
    }
}

/// Now as ISO 8601 (RFC 3339) in UTC, to the millisecond.
pub fn iso8601_now() -> String {
    humantime::format_rfc3339_millis(SystemTime::now()).to_string()
}
