//! Files written by concurrent or killed processes: rows appended under the file lock by
//! several threads and several processes are all there, whole and once; a writer killed in
//! the middle of an atomic write leaves the previous complete file visible.
//!
//! The multi-process cases run this test binary again as the child, selected by an
//! environment variable (`child_*` tests return at once when it is not set).

use dibble::io::lock::{append_row, update_atomic};
use dibble::io::write_atomic;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const CHILD_APPEND: &str = "DIBBLE_TEST_CHILD_APPEND";
const CHILD_REWRITE: &str = "DIBBLE_TEST_CHILD_REWRITE";
const HEADER: &str = "writer,row,payload";
const ROWS_PER_WRITER: usize = 150;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dibble-files-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A row long enough that an unlocked append could be torn (several hundred bytes).
fn row(writer: &str, k: usize) -> String {
    format!("{writer},{k},{}", "x".repeat(300 + k % 17))
}

fn append_rows(path: &Path, writer: &str) {
    for k in 0..ROWS_PER_WRITER {
        append_row(path, HEADER, &row(writer, k)).unwrap();
    }
}

/// Checks that the table holds exactly the rows of `writers`, each whole, once.
fn assert_all_rows(path: &Path, writers: &[String]) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(HEADER));
    let found: Vec<&str> = lines.collect();
    let unique: BTreeSet<&str> = found.iter().copied().collect();
    let expected: BTreeSet<String> = writers
        .iter()
        .flat_map(|w| (0..ROWS_PER_WRITER).map(move |k| row(w, k)))
        .collect();
    assert_eq!(found.len(), expected.len(), "row count");
    assert_eq!(unique.len(), found.len(), "a row appears twice");
    for line in &found {
        assert!(expected.contains(*line), "torn or foreign row: {line:.60}");
    }
}

#[test]
fn threads_appending_under_the_lock_lose_no_row() {
    let dir = temp_dir("threads");
    let table = dir.join("results.csv");
    let writers: Vec<String> = (0..6).map(|t| format!("thread{t}")).collect();
    std::thread::scope(|s| {
        for w in &writers {
            let table = &table;
            s.spawn(move || append_rows(table, w));
        }
    });
    assert_all_rows(&table, &writers);
    // A read–modify–write under the same lock: counters bumped by every thread.
    let counter = dir.join("count.txt");
    std::thread::scope(|s| {
        for _ in 0..4 {
            s.spawn(|| {
                for _ in 0..50 {
                    update_atomic(&counter, |old| {
                        let n: u64 = old
                            .map(|b| String::from_utf8(b).unwrap().trim().parse().unwrap())
                            .unwrap_or(0);
                        Ok(format!("{}\n", n + 1).into_bytes())
                    })
                    .unwrap();
                }
            });
        }
    });
    assert_eq!(std::fs::read_to_string(&counter).unwrap(), "200\n");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn child_append() {
    let Ok(spec) = std::env::var(CHILD_APPEND) else {
        return;
    };
    let (path, writer) = spec.split_once('|').unwrap();
    append_rows(Path::new(path), writer);
}

fn child(test: &str, var: &str, value: &str) -> Command {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.args(["--exact", test, "--test-threads", "1", "--nocapture"])
        .env(var, value)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

#[test]
fn processes_appending_under_the_lock_lose_no_row() {
    let dir = temp_dir("processes");
    let table = dir.join("results.csv");
    let writers: Vec<String> = (0..4).map(|p| format!("process{p}")).collect();
    let children: Vec<_> = writers
        .iter()
        .map(|w| {
            child(
                "concurrent_files::child_append",
                CHILD_APPEND,
                &format!("{}|{w}", table.display()),
            )
            .spawn()
            .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    assert_all_rows(&table, &writers);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Contents of generation `g`: 4 MB whose first and last lines name the generation, so a
/// torn or mixed file is recognised.
fn generation(g: u64) -> Vec<u8> {
    let mut text = format!("generation {g}\n");
    let body = format!("{g:020}\n").repeat(200_000);
    text.push_str(&body);
    text.push_str(&format!("end of generation {g}\n"));
    text.into_bytes()
}

fn assert_complete(path: &Path) -> u64 {
    let bytes = std::fs::read(path).unwrap();
    let text = String::from_utf8(bytes).expect("a visible file is whole text");
    let g: u64 = text
        .lines()
        .next()
        .and_then(|l| l.strip_prefix("generation "))
        .and_then(|n| n.parse().ok())
        .expect("a visible file starts with its generation");
    assert!(
        text.as_bytes() == generation(g).as_slice(),
        "the visible file is not a complete generation {g}"
    );
    g
}

#[test]
fn child_rewrite() {
    let Ok(path) = std::env::var(CHILD_REWRITE) else {
        return;
    };
    // Bounded, so that a child orphaned by a failed parent stops by itself.
    for g in 1..=500 {
        write_atomic(Path::new(&path), &generation(g)).unwrap();
    }
}

#[test]
fn a_writer_killed_mid_write_leaves_the_previous_complete_file() {
    let dir = temp_dir("killed");
    let target = dir.join("summary.txt");
    write_atomic(&target, &generation(0)).unwrap();
    // A writer that died before renaming: its partial temporary file stays hidden.
    let partial = dir.join(".summary.txt.tmp-999999-0");
    std::fs::write(&partial, &generation(99)[..1000]).unwrap();
    assert_eq!(assert_complete(&target), 0);
    // A real writer, killed (SIGKILL) at various points of its stream of rewrites.
    let mut last = 0;
    for delay_ms in [5, 40, 120, 300] {
        let mut c = child(
            "concurrent_files::child_rewrite",
            CHILD_REWRITE,
            &target.display().to_string(),
        )
        .spawn()
        .unwrap();
        std::thread::sleep(Duration::from_millis(delay_ms));
        c.kill().unwrap();
        c.wait().unwrap();
        last = assert_complete(&target);
    }
    assert!(
        last > 0,
        "the child never completed a write; the test saw nothing"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
