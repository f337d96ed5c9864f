//! `talkface-bench experiment` at a tiny size: the numpy version of the
//! whole experiment (`tests/reference/experiment_ref.py`, embedded in the
//! binary) runs on the same corpus, and the two independent
//! implementations agree on the linear map's score (deterministic least
//! squares; 0.621 against 0.622 measured) and roughly on the nets' (the
//! same epochs from different initial weights: 0.717 against 0.749).

use crate::common;

fn scores(line: &str) -> (f64, f64) {
    let num = |key: &str| -> f64 {
        let at = line.find(key).unwrap_or_else(|| panic!("no `{key}` in {line}")) + key.len();
        line[at..].split(|c: char| c == ',' || c == ';' || c.is_whitespace()).find(|t| !t.is_empty()).unwrap().parse().unwrap()
    };
    (num("neural "), num("linear "))
}

#[test]
fn the_numpy_version_runs_and_agrees() {
    if !common::python_reference("bench_experiment") {
        return;
    }
    let (code, out, err) =
        common::run_talkface_bench(&["experiment", "--speakers", "1", "--sentences", "3", "--takes", "3"].map(std::ffi::OsStr::new));
    assert_eq!(code, 0, "{out}{err}");
    let lines: Vec<&str> = out.lines().collect();
    let after = |head: &str| -> &str {
        let i = lines.iter().position(|l| l.starts_with(head)).unwrap_or_else(|| panic!("no `{head}` in\n{out}"));
        lines[i + 1]
    };
    let (ours_neural, ours_linear) = scores(after("talkface at 60 frames/s"));
    let (ref_neural, ref_linear) = scores(after("numpy reference at 60 frames/s"));
    assert!((ours_linear - ref_linear).abs() < 0.01, "linear {ours_linear} vs numpy {ref_linear}\n{out}");
    assert!((ours_neural - ref_neural).abs() < 0.1, "neural {ours_neural} vs numpy {ref_neural}\n{out}");
    assert!(out.contains("ratio at 60 frames/s"), "{out}");
}
