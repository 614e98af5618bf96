//! The output-folder lock: an OS advisory lock (flock) that the kernel drops when its holder
//! dies, so a SIGKILLed build can be resumed at once while a live second build is refused.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::EngineError;

/// Held for the life of a build; dropping it releases the lock.
#[derive(Debug)]
pub struct BuildLock {
    _file: File,
    /// The lock file.
    pub path: PathBuf,
}

/// One lock per rank, so N workers can share one output root.
pub fn lock_path(state: &Path, rank: u32, world_size: u32) -> PathBuf {
    if world_size <= 1 {
        state.join("lock")
    } else {
        state.join(format!("lock.rank-{rank:05}-of-{world_size:05}"))
    }
}

/// Takes the lock at `path` (created if missing) and writes this process's pid into it, or
/// refuses with the holder's pid.
pub fn acquire(path: &Path) -> Result<BuildLock, EngineError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| EngineError::io(dir, e))?;
    }
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| EngineError::io(path, e))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let mut pid = String::new();
            let _ = file.read_to_string(&mut pid);
            let pid = pid.trim();
            return Err(EngineError::Locked {
                lock: path.to_path_buf(),
                pid: if pid.is_empty() {
                    "unknown".into()
                } else {
                    pid.to_string()
                },
            });
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(EngineError::io(path, e)),
    }
    let write_pid = |f: &mut File| -> std::io::Result<()> {
        f.set_len(0)?;
        f.seek(SeekFrom::Start(0))?;
        writeln!(f, "{}", std::process::id())?;
        f.sync_all()
    };
    write_pid(&mut file).map_err(|e| EngineError::io(path, e))?;
    Ok(BuildLock {
        _file: file,
        path: path.to_path_buf(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn second_holder_is_refused_with_pid_and_lock_frees_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let p = lock_path(dir.path(), 0, 1);
        let held = acquire(&p).unwrap();
        let err = acquire(&p).unwrap_err().to_string();
        assert!(err.contains(&std::process::id().to_string()), "{err}");
        drop(held);
        assert!(acquire(&p).is_ok());
        assert_ne!(lock_path(dir.path(), 1, 4), lock_path(dir.path(), 2, 4));
    }
}
