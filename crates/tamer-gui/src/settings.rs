//! What the study window remembers on this machine between sessions: the microphone the
//! experimenter picked on the start screen. It is machine set-up, not study data, so it lives
//! in the user's config folder (`TAMER_LAB_CONFIG_DIR` overrides it), never in a data folder
//! that is shared or exported.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The variable that moves the settings folder (tests, and labs that keep it elsewhere).
pub const CONFIG_DIR_VAR: &str = "TAMER_LAB_CONFIG_DIR";

/// The window's remembered choices.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MachineSettings {
    /// The picked input device's id ([`tamer_audio::InputDevice::id`]); `None`: the system's
    /// default input.
    #[serde(default)]
    pub microphone: Option<String>,
}

impl MachineSettings {
    /// `$TAMER_LAB_CONFIG_DIR/gui.json`, else `gui.json` in the user's config folder
    /// (`~/.config/tamer-lab` on Linux).
    pub fn default_path() -> PathBuf {
        std::env::var_os(CONFIG_DIR_VAR)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
            .or_else(|| dirs::config_dir().map(|d| d.join("tamer-lab")))
            .unwrap_or_else(|| std::env::temp_dir().join("tamer-lab"))
            .join("gui.json")
    }

    /// The settings in `path`; a missing file is the defaults. A file that does not parse
    /// is an error naming it, so the window can say so and go on with the defaults.
    pub fn load(path: &Path) -> Result<Self, String> {
        match std::fs::read_to_string(path) {
            Ok(text) => serde_json::from_str(&text).map_err(|e| {
                format!(
                    "the window's settings {} do not parse ({e}); delete the file to start \
                     from the defaults",
                    path.display()
                )
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Self::default()),
            Err(e) => Err(format!("cannot read {}: {e}", path.display())),
        }
    }

    /// Writes the settings to `path` (a temporary file renamed over it, so a crash leaves the
    /// old file or the new one).
    pub fn save(&self, path: &Path) -> Result<(), String> {
        let fail = |e: std::io::Error| format!("cannot save {}: {e}", path.display());
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(fail)?;
        }
        let text = serde_json::to_string_pretty(self).expect("settings serialise");
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text).map_err(fail)?;
        std::fs::rename(&tmp, path).map_err(fail)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_saved_choice_loads_back_and_a_missing_file_is_the_default() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/gui.json");
        assert_eq!(MachineSettings::load(&path), Ok(MachineSettings::default()));
        let picked = MachineSettings {
            microphone: Some("alsa:pulse".into()),
        };
        picked.save(&path).unwrap();
        assert_eq!(MachineSettings::load(&path), Ok(picked));
    }

    #[test]
    fn a_broken_file_is_named_with_the_fix() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gui.json");
        std::fs::write(&path, "{\"microphone\": 3").unwrap();
        let err = MachineSettings::load(&path).unwrap_err();
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(err.contains("delete the file"), "{err}");
    }
}
