//! One writer per run directory: an exclusive lock on DIR/.psd-lock for the life of a run
//! (std's advisory file lock, released when the process ends however it ends). A second run
//! into the same directory is refused at once, with the holder's pid.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

/// The lock file's name in a run directory.
pub const LOCK: &str = ".psd-lock";

/// Held while a run writes its directory; the lock file goes when it is dropped.
pub struct RunLock {
    _file: File,
    path: std::path::PathBuf,
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

impl RunLock {
    pub fn acquire(dir: &Path) -> Result<RunLock, String> {
        let path = dir.join(LOCK);
        let fail = |e: std::io::Error| format!("locking {}: {e}", path.display());
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(fail)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                return Err(format!(
                    "{}: another psd-fit (pid {}) is writing this run directory; wait for it \
                     or give another --out",
                    dir.display(),
                    holder.trim()
                ));
            }
            Err(TryLockError::Error(e)) => return Err(fail(e)),
        }
        file.set_len(0).map_err(fail)?;
        file.seek(SeekFrom::Start(0)).map_err(fail)?;
        write!(file, "{}", std::process::id()).map_err(fail)?;
        Ok(RunLock { _file: file, path })
    }
}
