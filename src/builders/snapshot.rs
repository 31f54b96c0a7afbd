//! Snapshots of built assemblies: one particle per line, `x y z r` in metres (the same format
//! as the particle-coordinate import), after `#` comment lines that record what was built.
//! Files are written atomically and named by a hash of everything that determined them, so a
//! cached assembly is reused only when its recipe is unchanged.

use crate::dem::Vec3;
use crate::io::write_atomic;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Writes `particles` (centre, radius) with `header` lines as comments.
pub fn save(path: &Path, header: &[String], particles: &[(Vec3, f64)]) -> Result<(), String> {
    let mut s = String::new();
    for h in header {
        let _ = writeln!(s, "# {h}");
    }
    for (c, r) in particles {
        // 17 significant digits: the snapshot restores the same doubles.
        let _ = writeln!(s, "{:.17e} {:.17e} {:.17e} {:.17e}", c.x, c.y, c.z, r);
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    write_atomic(path, s.as_bytes())
}

/// Reads a snapshot (or any coordinate file).
pub fn load(path: &Path) -> Result<Vec<(Vec3, f64)>, String> {
    crate::io::coordinates::read_coordinates(path)
}

/// A stable 64-bit FNV-1a hash of `text` (the recipe), as 16 hex digits.
pub fn recipe_hash(text: &str) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// Where the snapshot of a recipe lives inside `cache_dir`.
pub fn cached_path(cache_dir: &Path, kind: &str, recipe: &str) -> PathBuf {
    cache_dir.join(format!("{kind}-{}.xyz", recipe_hash(recipe)))
}
