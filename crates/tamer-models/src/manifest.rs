//! `manifest.json`: the sha256 of every installed file, and the check against it.
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::{INSTALL_HINT, ModelsDir};

/// One installed file: its size and sha256.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileEntry {
    pub bytes: u64,
    pub sha256: String,
}

/// What `models install` wrote, and from which packages.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    /// Bumped when the layout or the converter changes, so old installs are redone.
    pub format: u32,
    /// Package (`name==version`) -> sha256 of the file pip downloaded.
    pub packages: BTreeMap<String, String>,
    /// Path relative to the models dir (with `/`) -> entry.
    pub files: BTreeMap<String, FileEntry>,
}

/// The manifest format this build writes and accepts.
pub const MANIFEST_FORMAT: u32 = 1;

/// The state of one file listed in the manifest.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FileState {
    Ok,
    Missing,
    Mismatch { expected: String, found: String },
}

/// The outcome of checking a models dir against its manifest.
#[derive(Debug, Clone)]
pub struct Verification {
    pub manifest: Manifest,
    pub files: Vec<(String, FileState)>,
}

impl Verification {
    /// Whether every file is present with the recorded sha256.
    pub fn is_ok(&self) -> bool {
        self.files.iter().all(|(_, state)| *state == FileState::Ok)
    }
}

/// sha256 of a file, hex, read in 1 MiB blocks.
pub fn sha256_file(path: &Path) -> anyhow::Result<String> {
    let mut file =
        std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut hasher = Sha256::new();
    let mut buffer = vec![0u8; 1 << 20];
    loop {
        let n = file
            .read(&mut buffer)
            .with_context(|| format!("reading {}", path.display()))?;
        if n == 0 {
            break;
        }
        hasher.update(&buffer[..n]);
    }
    Ok(format!("{:x}", hasher.finalize()))
}

impl Manifest {
    /// Reads the manifest of a models dir, with the install hint when it is absent or unreadable.
    pub fn read(dir: &ModelsDir) -> anyhow::Result<Self> {
        let path = dir.manifest();
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("no models manifest at {}: {INSTALL_HINT}", path.display()))?;
        let manifest: Self = serde_json::from_str(&text).with_context(|| {
            format!("{} is not a valid manifest: {INSTALL_HINT}", path.display())
        })?;
        anyhow::ensure!(
            manifest.format == MANIFEST_FORMAT,
            "{} has format {}, this build needs {MANIFEST_FORMAT}: {INSTALL_HINT}",
            path.display(),
            manifest.format
        );
        Ok(manifest)
    }

    /// Writes the manifest (pretty JSON) atomically: to a temporary name, then renamed.
    pub fn write(&self, dir: &ModelsDir) -> anyhow::Result<()> {
        let path = dir.manifest();
        let partial = path.with_extension("json.partial");
        std::fs::write(&partial, serde_json::to_string_pretty(self)? + "\n")
            .with_context(|| format!("writing {}", partial.display()))?;
        std::fs::rename(&partial, &path).with_context(|| format!("writing {}", path.display()))
    }

    /// Adds a file (relative to the models dir) with its size and sha256.
    pub fn record(&mut self, dir: &ModelsDir, relative: &str) -> anyhow::Result<()> {
        let path = dir.root().join(relative);
        let bytes = std::fs::metadata(&path)
            .with_context(|| format!("reading {}", path.display()))?
            .len();
        let sha256 = sha256_file(&path)?;
        self.files
            .insert(relative.to_string(), FileEntry { bytes, sha256 });
        Ok(())
    }
}

/// What [`check_file`] last found a file to be: its size and modification time when its
/// sha256 was computed. Kept in `<models dir>/cache/verified.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
struct VerifiedFile {
    bytes: u64,
    modified_ns: u128,
    sha256: String,
}

fn verified_cache_path(dir: &ModelsDir) -> std::path::PathBuf {
    dir.root().join("cache").join("verified.json")
}

fn modified_ns(meta: &std::fs::Metadata) -> u128 {
    meta.modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos())
}

/// An installed file that does not match the manifest.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DamagedFile {
    /// The file.
    pub path: std::path::PathBuf,
    /// What differs, e.g. its sha256 from the manifest's.
    pub reason: String,
}

/// Checks one installed file (a path inside the models dir) against the manifest's size
/// and sha256.
///
/// A model that loads can still be damaged (a flipped block of Whisper's weights loads and
/// transcribes nothing), so sessions check before they start. Hashing Whisper takes a
/// noticeable moment, so a file whose size and modification time are those it had when it
/// last hashed correctly is taken as checked (`cache/verified.json`); any write to the
/// file changes its modification time and makes it hashed again. A file the manifest does
/// not list, or a models dir without a manifest (put together by hand), is not checked; a
/// missing file is left to the loader, which says so.
pub fn check_file(dir: &ModelsDir, path: &Path) -> Result<(), DamagedFile> {
    let Ok(inside) = path.strip_prefix(dir.root()) else {
        return Ok(());
    };
    let relative = inside
        .components()
        .map(|c| c.as_os_str().to_string_lossy())
        .collect::<Vec<_>>()
        .join("/");
    let Ok(manifest) = Manifest::read(dir) else {
        return Ok(());
    };
    let Some(entry) = manifest.files.get(&relative) else {
        return Ok(());
    };
    let Ok(meta) = std::fs::metadata(path) else {
        return Ok(());
    };
    let damaged = |reason: String| DamagedFile {
        path: path.to_path_buf(),
        reason,
    };
    if meta.len() != entry.bytes {
        return Err(damaged(format!(
            "{} bytes, the manifest says {}",
            meta.len(),
            entry.bytes
        )));
    }
    let cache_path = verified_cache_path(dir);
    let mut cache: BTreeMap<String, VerifiedFile> = std::fs::read_to_string(&cache_path)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
        .unwrap_or_default();
    let now = VerifiedFile {
        bytes: meta.len(),
        modified_ns: modified_ns(&meta),
        sha256: entry.sha256.clone(),
    };
    if cache.get(&relative) == Some(&now) {
        return Ok(());
    }
    let found = sha256_file(path).map_err(|e| damaged(format!("{e:#}")))?;
    if found != entry.sha256 {
        return Err(damaged(format!(
            "its sha256 is {found}, the manifest says {}",
            entry.sha256
        )));
    }
    cache.insert(relative, now);
    // The cache only saves time: a models dir that cannot be written to is still checked.
    if let Some(parent) = cache_path.parent()
        && std::fs::create_dir_all(parent).is_ok()
        && let Ok(text) = serde_json::to_string_pretty(&cache)
    {
        let partial = cache_path.with_extension("json.partial");
        if std::fs::write(&partial, text + "\n").is_ok() {
            let _ = std::fs::rename(&partial, &cache_path);
        }
    }
    Ok(())
}

/// Checks every file in the models dir's manifest (size first, then sha256).
pub fn verify(dir: &ModelsDir) -> anyhow::Result<Verification> {
    let manifest = Manifest::read(dir)?;
    let mut files = Vec::with_capacity(manifest.files.len());
    for (relative, entry) in &manifest.files {
        let path = dir.root().join(relative);
        let state = match std::fs::metadata(&path) {
            Err(_) => FileState::Missing,
            Ok(meta) if meta.len() != entry.bytes => FileState::Mismatch {
                expected: format!("{} bytes", entry.bytes),
                found: format!("{} bytes", meta.len()),
            },
            Ok(_) => {
                let found = sha256_file(&path)?;
                if found == entry.sha256 {
                    FileState::Ok
                } else {
                    FileState::Mismatch {
                        expected: entry.sha256.clone(),
                        found,
                    }
                }
            }
        };
        files.push((relative.clone(), state));
    }
    Ok(Verification { manifest, files })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_abc_is_the_fips_180_example() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("abc");
        std::fs::write(&path, "abc").unwrap();
        assert_eq!(
            sha256_file(&path).unwrap(),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn verify_notices_a_changed_and_a_missing_file() {
        let root = tempfile::tempdir().unwrap();
        let dir = ModelsDir::at(root.path());
        std::fs::write(root.path().join("a.txt"), "one").unwrap();
        std::fs::write(root.path().join("b.txt"), "two").unwrap();
        let mut manifest = Manifest {
            format: MANIFEST_FORMAT,
            packages: BTreeMap::new(),
            files: BTreeMap::new(),
        };
        manifest.record(&dir, "a.txt").unwrap();
        manifest.record(&dir, "b.txt").unwrap();
        manifest.write(&dir).unwrap();
        assert!(verify(&dir).unwrap().is_ok());

        std::fs::write(root.path().join("a.txt"), "ONE").unwrap();
        std::fs::remove_file(root.path().join("b.txt")).unwrap();
        let check = verify(&dir).unwrap();
        assert!(!check.is_ok());
        assert!(matches!(check.files[0].1, FileState::Mismatch { .. }));
        assert_eq!(check.files[1].1, FileState::Missing);
    }

    #[test]
    fn a_missing_manifest_names_the_install_command() {
        let root = tempfile::tempdir().unwrap();
        let error = verify(&ModelsDir::at(root.path())).unwrap_err().to_string();
        assert!(error.contains("tamer-lab models install"), "{error}");
    }
}
