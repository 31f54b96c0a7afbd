//! Files shared by concurrent runs (a study's result table, a cache index): an exclusive lock
//! per file, so that two processes (or threads) writing into the same directory never
//! interleave or lose each other's rows.
//!
//! The lock is an advisory `flock` on a sibling file `<name>.lock`, never on the data file
//! itself (atomic writers replace that file, and a lock on a replaced file guards nothing).
//! The kernel drops it when its holder exits or is killed, so a crashed run cannot leave a
//! stale lock behind; the empty `.lock` file may stay and is harmless.
//!
//! - [`with_lock`] runs any read–modify–write under the lock;
//! - [`append_row`] appends one CSV row (writing the header first into a new file);
//! - [`update_atomic`] rewrites a whole file from its old content, atomically.
//!
//! ```
//! use dibble::io::lock::append_row;
//! let dir = std::env::temp_dir().join(format!("dibble-lock-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let table = dir.join("results.csv");
//! append_row(&table, "run,force_n", "1,7.87").unwrap();
//! append_row(&table, "run,force_n", "2,7.91").unwrap();
//! assert_eq!(std::fs::read_to_string(&table).unwrap(), "run,force_n\n1,7.87\n2,7.91\n");
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// An exclusive lock on one data file, held until dropped.
pub struct FileLock {
    file: File,
    path: PathBuf,
}

impl FileLock {
    /// Waits for the lock of `path` (the file `path` itself need not exist).
    pub fn acquire(path: &Path) -> Result<Self, String> {
        let (file, lock_path) = open_lock_file(path)?;
        file.lock()
            .map_err(|e| format!("{}: cannot lock: {e}", lock_path.display()))?;
        Ok(Self {
            file,
            path: lock_path,
        })
    }

    /// Takes the lock of `path` if nobody holds it: `Ok(None)` when another holder has it.
    pub fn try_acquire(path: &Path) -> Result<Option<Self>, String> {
        let (file, lock_path) = open_lock_file(path)?;
        match file.try_lock() {
            Ok(()) => Ok(Some(Self {
                file,
                path: lock_path,
            })),
            Err(std::fs::TryLockError::WouldBlock) => Ok(None),
            Err(std::fs::TryLockError::Error(e)) => {
                Err(format!("{}: cannot lock: {e}", lock_path.display()))
            }
        }
    }

    /// The lock file.
    pub fn lock_path(&self) -> &Path {
        &self.path
    }
}

impl Drop for FileLock {
    fn drop(&mut self) {
        // Closing the file releases the lock as well; unlocking first says so explicitly.
        let _ = self.file.unlock();
    }
}

/// Opens (creating it if need be) the lock file guarding `path`.
fn open_lock_file(path: &Path) -> Result<(File, PathBuf), String> {
    let lock_path = lock_path_of(path);
    let file = OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .map_err(|e| format!("{}: cannot open lock file: {e}", lock_path.display()))?;
    Ok((file, lock_path))
}

/// The lock file guarding `path`: `<name>.lock` beside it.
pub fn lock_path_of(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!("{name}.lock"))
}

/// Runs `f` while holding the lock of `path`.
pub fn with_lock<T>(path: &Path, f: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    let _lock = FileLock::acquire(path)?;
    f()
}

/// Appends `row` (one line, without its newline) to the CSV file `path` under its lock. A
/// new or empty file gets `header` first; an existing file must start with that header.
/// The row goes out in one write and is synced before the lock is released, so readers see
/// whole rows only.
pub fn append_row(path: &Path, header: &str, row: &str) -> Result<(), String> {
    if row.contains('\n') || header.contains('\n') {
        return Err(format!(
            "{}: a row and the header must be single lines",
            path.display()
        ));
    }
    with_lock(path, || {
        let fail = |e: std::io::Error| format!("{}: cannot append: {e}", path.display());
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .read(true)
            .open(path)
            .map_err(fail)?;
        let length = file.metadata().map_err(fail)?.len();
        let mut text = String::new();
        if length == 0 {
            text.push_str(header);
            text.push('\n');
        } else {
            let existing = std::fs::read_to_string(path).map_err(fail)?;
            let first = existing.lines().next().unwrap_or("");
            if first != header {
                return Err(format!(
                    "{}: its header is \"{first}\", expected \"{header}\"",
                    path.display()
                ));
            }
            if !existing.ends_with('\n') {
                // A row cut short by a crash before this lock existed: keep it on its own line.
                text.push('\n');
            }
        }
        text.push_str(row);
        text.push('\n');
        file.write_all(text.as_bytes()).map_err(fail)?;
        file.sync_data().map_err(fail)
    })
}

/// Replaces `path` with `f(old content)` under its lock, atomically (a temporary file
/// renamed over it); `None` when the file does not exist yet.
pub fn update_atomic(
    path: &Path,
    f: impl FnOnce(Option<Vec<u8>>) -> Result<Vec<u8>, String>,
) -> Result<(), String> {
    with_lock(path, || {
        let old = match std::fs::read(path) {
            Ok(bytes) => Some(bytes),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(format!("{}: cannot read: {e}", path.display())),
        };
        super::write_atomic(path, &f(old)?)
    })
}
