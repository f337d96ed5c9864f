//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// `../shared` (or `$TALKFACE_SHARED`) when present. Without it the test
/// prints that it skipped, unless `TALKFACE_REQUIRE_SHARED=1` (set by
/// `.ci/run`), where a missing folder fails the test.
pub fn shared_dir(test: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("TALKFACE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    if dir.join("data").is_dir() {
        return Some(dir);
    }
    if std::env::var("TALKFACE_REQUIRE_SHARED").is_ok_and(|v| v == "1") {
        panic!("{test}: TALKFACE_REQUIRE_SHARED=1 but {} has no data/ folder", dir.display());
    }
    eprintln!("{test}: SKIPPED: no shared data at {} (set TALKFACE_SHARED)", dir.display());
    None
}

/// True when python3 can import numpy and scipy. Without them a reference
/// test prints that it skipped, unless `TALKFACE_REQUIRE_REFERENCE=1` (set by
/// `.ci/run`, which installs them).
pub fn python_reference(test: &str) -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import numpy, scipy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        if std::env::var("TALKFACE_REQUIRE_REFERENCE").is_ok_and(|v| v == "1") {
            panic!("{test}: TALKFACE_REQUIRE_REFERENCE=1 but python3 cannot import numpy and scipy");
        }
        eprintln!("{test}: SKIPPED: python3 with numpy and scipy not found");
    }
    ok
}

/// The talkface binary built for this test run.
pub fn talkface() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_talkface"))
}

/// Runs talkface and returns (status code, stdout, stderr).
pub fn run_talkface(args: &[&std::ffi::OsStr]) -> (i32, String, String) {
    let out = talkface().args(args).output().expect("run talkface");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Reads a numeric CSV with a header: (header, rows).
pub fn read_numeric_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect()).collect();
    (header, rows)
}
