//! The models directory and the paths inside it (the layout in SHARED-CONTRACTS.md).
use std::path::{Path, PathBuf};

/// Environment variable that overrides the default models directory.
pub const ENV_VAR: &str = "TAMER_LAB_MODELS_DIR";

/// What to tell a user whose models are missing or damaged.
pub const INSTALL_HINT: &str = "run `tamer-lab models install` to fetch and convert the models";

/// A models directory: resolved once, then asked for the path of each file.
///
/// Resolution order: the `--models-dir` flag, then `TAMER_LAB_MODELS_DIR`, then
/// `<user cache dir>/tamer-lab/models`, so tests, CI and users find the same files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelsDir {
    root: PathBuf,
}

impl ModelsDir {
    /// Resolves the directory from an optional flag, the environment and the cache dir.
    pub fn resolve(flag: Option<PathBuf>) -> Self {
        let root = flag
            .or_else(|| {
                std::env::var_os(ENV_VAR)
                    .filter(|value| !value.is_empty())
                    .map(PathBuf::from)
            })
            .unwrap_or_else(default_root);
        Self { root }
    }

    /// Uses exactly this directory (for tests and tools that were handed one).
    pub fn at(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// The directory itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The whisper.cpp model converted from the CTranslate2 tiny.en checkpoint.
    pub fn whisper_ggml(&self) -> PathBuf {
        self.root.join("whisper").join("ggml-tiny.en.bin")
    }

    /// The sentence encoder's directory: `config.json`, `model.safetensors`, `tokenizer.json`.
    pub fn encoder_dir(&self) -> PathBuf {
        self.root.join("encoder")
    }

    /// A lab's own sentiment model, used instead of the installed encoder and the shipped
    /// head when it holds a `head.json`: a checkpoint (`config.json`, `model.safetensors`,
    /// `tokenizer.json`; BERT, MiniLM or DistilBERT, such as the paper's) and the head
    /// `tamer-lab models train-sentiment --encoder-dir` trained on it. `models install`
    /// leaves this folder alone.
    pub fn lab_sentiment_dir(&self) -> PathBuf {
        self.root.join("sentiment")
    }

    /// The human-rated sentence files (`*_GroundTruth.txt`) the sentiment head trains on.
    pub fn ratings_dir(&self) -> PathBuf {
        self.root.join("ratings")
    }

    /// The manifest of sha256 sums of every installed file.
    pub fn manifest(&self) -> PathBuf {
        self.root.join("manifest.json")
    }
}

fn default_root() -> PathBuf {
    dirs::cache_dir()
        .unwrap_or_else(std::env::temp_dir)
        .join("tamer-lab")
        .join("models")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flag_wins_and_layout_follows_the_contract() {
        let dir = ModelsDir::resolve(Some(PathBuf::from("/tmp/m")));
        assert_eq!(dir.root(), Path::new("/tmp/m"));
        assert_eq!(
            dir.whisper_ggml(),
            PathBuf::from("/tmp/m/whisper/ggml-tiny.en.bin")
        );
        assert_eq!(dir.encoder_dir(), PathBuf::from("/tmp/m/encoder"));
        assert_eq!(dir.ratings_dir(), PathBuf::from("/tmp/m/ratings"));
        assert_eq!(dir.manifest(), PathBuf::from("/tmp/m/manifest.json"));
    }
}
