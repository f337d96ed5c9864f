//! Recordings with glitches (issue 14, item 2): absurd values name their
//! file and line in training and held-out tracks alike, the manifest's
//! `missing_value` sentinels read as lost samples, and `corpus --full`
//! flags jumps with their file, column and time.

use crate::common;

use std::path::Path;

/// Replaces the value of column `col` (0 = time_s) on CSV line `line` (1 =
/// the header) of `path` by `value`.
fn set_cell(path: &Path, line: usize, col: usize, value: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let mut cells: Vec<String> = lines[line - 1].split(',').map(str::to_owned).collect();
    cells[col] = value.to_owned();
    lines[line - 1] = cells.join(",");
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

fn eval(dir: &Path) -> (i32, String, String) {
    common::run_talkface(&["eval".as_ref(), "--corpus".as_ref(), dir.as_os_str()])
}

#[test]
fn an_absurd_value_names_its_file_and_line_in_training_and_test_takes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    common::tiny_corpus(dir, 1, 2, 3);
    // K3 is the held-out take of each sentence, K1 trains.
    for (id, line) in [("S0_T0_K1", 40), ("S0_T1_K3", 17)] {
        let track = dir.join("tracks").join(format!("{id}.csv"));
        let before = std::fs::read_to_string(&track).unwrap();
        set_cell(&track, line, 2, "1e300");
        let (code, out, err) = eval(dir);
        assert_eq!(code, 2, "{id}: {out}{err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{id}: {err}");
        assert!(lines[0].contains(&format!("{id}.csv")) && lines[0].contains(&format!("line {line}")), "{id}: {err}");
        assert!(lines[0].contains("A_y") && lines[0].contains("1e300"), "{id}: {err}");
        std::fs::write(&track, before).unwrap();
    }
    // The corpus is good again: eval runs.
    let (code, _, err) = eval(dir);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn missing_value_sentinels_are_lost_samples() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    common::tiny_corpus(dir, 1, 2, 3);
    let track = dir.join("tracks/S0_T0_K1.csv");
    for line in 20..30 {
        set_cell(&track, line, 4, "9999");
    }
    set_cell(&track, 50, 7, "1000000");
    let full = || {
        let (code, out, err) = common::run_talkface(&["corpus".as_ref(), dir.as_os_str(), "--full".as_ref()]);
        assert_eq!(code, 0, "{err}");
        out.lines().find(|l| l.contains("S0_T0_K1")).unwrap().to_owned()
    };
    // Without the sentinels declared, the values are data, and jumps.
    assert!(full().contains(" 0 missing values"), "{}", full());
    let (_, out, _) = common::run_talkface(&["corpus".as_ref(), dir.as_os_str(), "--full".as_ref()]);
    let jumps: Vec<&str> = out.lines().filter(|l| l.contains("jump:") && l.contains("S0_T0_K1.csv")).collect();
    assert!(jumps.iter().any(|l| l.contains("`B_x`")) && jumps.iter().any(|l| l.contains("`C_x`")), "{out}");
    // Declared as a list: 10 + 1 samples are missing, no jumps are left.
    let manifest = dir.join("corpus.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    std::fs::write(&manifest, text.replacen("units = \"mm\"\n", "units = \"mm\"\nmissing_value = [9999, 1000000]\n", 1)).unwrap();
    assert!(full().contains(" 11 missing values"), "{}", full());
    let (_, out, _) = common::run_talkface(&["corpus".as_ref(), dir.as_os_str(), "--full".as_ref()]);
    assert!(out.contains("missing_value") && !out.lines().any(|l| l.contains("jump:")), "{out}");
    let (code, _, err) = eval(dir);
    assert_eq!(code, 0, "{err}");
    // A sentinel that is no number is a manifest error naming its line.
    std::fs::write(&manifest, text.replacen("units = \"mm\"\n", "units = \"mm\"\nmissing_value = \"lost\"\n", 1)).unwrap();
    let (code, _, err) = common::run_talkface(&["corpus".as_ref(), dir.as_os_str()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("corpus.toml") && err.contains("missing_value"), "{err}");
}
