//! What the end-to-end tests share: the `hrc` binary and its output, scratch directories, free
//! ports, the service binaries beside `hrc`, Python environments for the checks with libraries we
//! did not write, and the lock of tests that start a whole cell.
#![allow(dead_code)] // Each test binary uses some of it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The `hrc` binary cargo built for these tests.
pub const HRC: &str = env!("CARGO_BIN_EXE_hrc");

/// The repository's root.
pub const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Tests that start a whole cell (containers, a browser, every service as a process) load the
/// machine: they hold this, and run one at a time.
pub static ALONE: Mutex<()> = Mutex::new(());

/// Hold [`ALONE`] (a test that failed while holding it does not stop the others).
pub fn alone() -> std::sync::MutexGuard<'static, ()> {
    ALONE.lock().unwrap_or_else(|e| e.into_inner())
}

/// `hrc ARGS`, run to the end.
pub fn hrc(args: &[&str]) -> Output {
    Command::new(HRC).args(args).output().expect("hrc runs")
}

/// Stdout of a run that must succeed.
pub fn ok(out: Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// The stderr of a run that must fail.
pub fn fails(out: Output) -> String {
    assert!(
        !out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A fresh, empty scratch directory of its own, whatever other test asks for the same `name`.
pub fn tmp(name: &str) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("hrc-test-{}-{n}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A loopback port nobody listens on now.
pub fn free_port() -> u16 {
    hrc_harness::free_port().expect("a free loopback port")
}

/// The directory of `hrc`, with the binaries of `packages` built there if any is missing.
pub fn bins(packages: &[&str]) -> PathBuf {
    hrc_harness::built_beside(Path::new(HRC), packages, packages).expect("the service binaries")
}

/// A Python virtual environment `name` with `packages` (pinned PyPI requirements); its interpreter.
pub fn python(name: &str, packages: &[&str]) -> PathBuf {
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    hrc_harness::python_venv(&venv, packages).unwrap()
}
