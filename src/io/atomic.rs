//! Atomic file writes: write a sibling temporary file, flush it to disk, rename over the
//! target. An interrupted run leaves either the previous complete file or the new one.
//! Temporary names carry the process id and a per-process counter, so concurrent writers
//! (processes or threads) never share one; the last rename wins whole.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// Distinguishes the temporary files of one process's concurrent writes.
static NEXT_TEMPORARY: AtomicU64 = AtomicU64::new(0);

/// Writes `bytes` to `path` atomically, and waits for them to reach the disk.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    write_replacing(path, bytes, true)
}

/// Writes `bytes` to `path` atomically against the process dying, without waiting for the
/// disk: for files a resumed run writes again anyway (the frames after its checkpoint),
/// where a sync per file would be most of the cost of writing it.
pub fn write_atomic_unsynced(path: &Path, bytes: &[u8]) -> Result<(), String> {
    write_replacing(path, bytes, false)
}

fn write_replacing(path: &Path, bytes: &[u8], sync: bool) -> Result<(), String> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(
        ".{name}.tmp-{}-{}",
        std::process::id(),
        NEXT_TEMPORARY.fetch_add(1, Ordering::Relaxed)
    ));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        if sync {
            f.sync_all()?;
        }
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: cannot write: {e}", path.display())
    })
}
