//! Deleting one participant's data, for a participant who withdraws: everything the
//! study wrote of theirs is in their folder, `<data>/<protocol-id>/<participant>/` (the
//! session log, its lock, torn-line copies and the `audio/` recordings), and all of it
//! goes. A live session is refused: the folder is deleted under the session's own lock.

use crate::StudyError;
use crate::record::{LOCK_FILE, LOG_FILE, lock_log};
use std::fs::File;
use std::path::{Path, PathBuf};

/// One participant's folder, locked against any session, with every file in it.
#[derive(Debug)]
pub struct ParticipantData {
    folder: PathBuf,
    files: Vec<PathBuf>,
    /// The folders under it (`audio/`), deepest first, so each is empty when its turn comes.
    subfolders: Vec<PathBuf>,
    /// Held until the folder is gone, so no session starts or resumes meanwhile.
    _lock: File,
}

/// Whether `name` is one plain folder name, never a path that leads elsewhere.
fn plain(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

impl ParticipantData {
    /// Finds and locks the folder of `participant` of protocol `protocol_id` under
    /// `data_dir`, and lists every file in it. A participant whose session runs is refused
    /// ([`StudyError::LogInUse`], naming its pid).
    pub fn open(data_dir: &Path, protocol_id: &str, participant: &str) -> Result<Self, StudyError> {
        crate::participant_number(participant)?;
        let folder = data_dir.join(protocol_id).join(participant);
        if !plain(protocol_id) || !folder.is_dir() {
            return Err(StudyError::NoParticipantData {
                participant: participant.to_owned(),
                path: folder,
            });
        }
        let lock = lock_log(&folder.join(LOG_FILE))?;
        let (mut files, mut subfolders) = (Vec::new(), Vec::new());
        walk(&folder, &mut files, &mut subfolders)?;
        files.sort();
        subfolders.sort_by_key(|f| std::cmp::Reverse(f.components().count()));
        Ok(Self {
            folder,
            files,
            subfolders,
            _lock: lock,
        })
    }

    /// The participant's folder.
    pub fn folder(&self) -> &Path {
        &self.folder
    }

    /// Every file in it (the lock included), sorted.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Removes every file and then the folder; returns the files removed. The lock file
    /// goes last, so the folder stays locked until nothing else of it is left.
    pub fn delete(self) -> Result<Vec<PathBuf>, StudyError> {
        let lock = self.folder.join(LOCK_FILE);
        for file in self.files.iter().filter(|f| **f != lock) {
            std::fs::remove_file(file).map_err(StudyError::io(file))?;
        }
        for folder in &self.subfolders {
            std::fs::remove_dir(folder).map_err(StudyError::io(folder))?;
        }
        std::fs::remove_file(&lock).map_err(StudyError::io(&lock))?;
        std::fs::remove_dir(&self.folder).map_err(StudyError::io(&self.folder))?;
        Ok(self.files)
    }
}

/// Every file and every folder under `dir`, a link counted as a file (deleted, never
/// followed).
fn walk(
    dir: &Path,
    files: &mut Vec<PathBuf>,
    folders: &mut Vec<PathBuf>,
) -> Result<(), StudyError> {
    for entry in read_dir(dir)? {
        let path = entry.path();
        if is_folder(&path)? {
            walk(&path, files, folders)?;
            folders.push(path);
        } else {
            files.push(path);
        }
    }
    Ok(())
}

fn read_dir(dir: &Path) -> Result<Vec<std::fs::DirEntry>, StudyError> {
    std::fs::read_dir(dir)
        .map_err(StudyError::io(dir))?
        .collect::<Result<_, _>>()
        .map_err(StudyError::io(dir))
}

fn is_folder(path: &Path) -> Result<bool, StudyError> {
    std::fs::symlink_metadata(path)
        .map(|m| m.is_dir())
        .map_err(StudyError::io(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{Event, SessionLog, log_path};

    #[test]
    fn a_live_session_is_refused_and_afterwards_every_file_goes() {
        let dir = tempfile::tempdir().unwrap();
        let log = log_path(dir.path(), "demo", "P01");
        let mut live = SessionLog::create(&log, "P01").unwrap();
        live.append(0.0, Event::ConsentDeclined).unwrap();
        let folder = log.parent().unwrap();
        std::fs::create_dir_all(folder.join("audio")).unwrap();
        std::fs::write(folder.join("audio/nlp-000003.wav"), b"RIFF").unwrap();
        std::fs::write(folder.join("session.torn-10.txt"), b"{").unwrap();
        let other = log_path(dir.path(), "demo", "P02");
        SessionLog::create(&other, "P02").unwrap();
        assert!(matches!(
            ParticipantData::open(dir.path(), "demo", "P01"),
            Err(StudyError::LogInUse { pid: Some(p), .. }) if p == std::process::id()
        ));
        drop(live);
        let data = ParticipantData::open(dir.path(), "demo", "P01").unwrap();
        assert_eq!(data.files().len(), 4, "{:?}", data.files());
        let removed = data.delete().unwrap();
        assert_eq!(removed.len(), 4);
        assert!(!folder.exists());
        // Nobody else's data is touched.
        assert!(other.is_file());
        for (protocol, who) in [("demo", "P01"), ("..", "P02"), ("demo", "..")] {
            assert!(ParticipantData::open(dir.path(), protocol, who).is_err());
        }
        assert!(other.is_file());
    }
}
