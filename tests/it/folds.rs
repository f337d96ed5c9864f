//! `eval --folds` (cross-validation by take) and the paired statistics
//! under Table 3, through the CLI: every take is scored exactly once, the
//! JSON keeps its old fields and adds the folds and the comparisons.

use crate::common;

use std::collections::BTreeSet;

fn cli(args: &[&str]) -> (i32, String, String) {
    let a: Vec<&std::ffi::OsStr> = args.iter().map(|s| s.as_ref()).collect();
    common::run_talkface(&a)
}

#[test]
fn k_folds_score_every_take_once() {
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("c");
    common::tiny_corpus(&c, 2, 3, 3);
    let json = dir.path().join("folds.json");
    let (code, out, err) = cli(&["eval", "--corpus", c.to_str().unwrap(), "--folds", "3", "--json", json.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("3 folds") || out.contains("6 folds"), "{out}");
    assert!(out.contains("Paired over the held-out takes") && out.contains("neural − linear"), "{out}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    // The old shape: corpus, results with their fields.
    assert_eq!(v["corpus"], "tiny");
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 4, "2 speakers x 2 estimators");
    for r in results {
        for key in ["speaker", "estimator", "k", "variance_explained", "global", "regions", "utterances"] {
            assert!(r.get(key).is_some(), "results lack `{key}`");
        }
        // Every take of the speaker, once.
        let ids: Vec<&str> = r["utterances"].as_array().unwrap().iter().map(|u| u["id"].as_str().unwrap()).collect();
        let unique: BTreeSet<&str> = ids.iter().copied().collect();
        assert_eq!((ids.len(), unique.len()), (9, 9), "{ids:?}");
        let sp = r["speaker"].as_str().unwrap();
        assert!(ids.iter().all(|id| id.starts_with(sp)), "{ids:?}");
    }
    // The folds partition each speaker's takes; each fold's model never
    // trained on its held-out takes (they are exactly the fold's scores).
    let folds = v["folds"].as_array().unwrap();
    assert_eq!(folds.len(), 6, "3 folds x 2 speakers");
    for sp in ["S0", "S1"] {
        let mut seen = Vec::new();
        for f in folds.iter().filter(|f| f["speaker"] == sp) {
            let held: Vec<&str> = f["held_out"].as_array().unwrap().iter().map(|h| h.as_str().unwrap()).collect();
            // One take of each of the 3 sentences per fold.
            let sentences: BTreeSet<&str> = held.iter().map(|h| h.split('_').nth(1).unwrap()).collect();
            assert_eq!((held.len(), sentences.len()), (3, 3), "{held:?}");
            for r in f["results"].as_array().unwrap() {
                let scored: Vec<&str> = r["utterances"].as_array().unwrap().iter().map(|u| u["id"].as_str().unwrap()).collect();
                assert_eq!(scored, held);
            }
            seen.extend(held);
        }
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), 9);
    }
    // The comparisons: neural − linear per speaker and pooled, over all takes.
    let comps = v["comparisons"].as_array().unwrap();
    let pooled = comps.iter().find(|c| c["speaker"] == "all").unwrap();
    assert_eq!((pooled["a"].as_str(), pooled["b"].as_str(), pooled["n"].as_u64()), (Some("neural"), Some("linear"), Some(18)));
    let p = pooled["wilcoxon_p"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&p));
    let ci = pooled["ci95"].as_array().unwrap();
    let mean = pooled["mean_diff"].as_f64().unwrap();
    assert!(ci[0].as_f64().unwrap() <= mean && mean <= ci[1].as_f64().unwrap());
}

#[test]
fn leave_one_take_out_and_bad_fold_counts() {
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("c");
    common::tiny_corpus(&c, 1, 2, 2);
    let (code, out, err) = cli(&["eval", "--corpus", c.to_str().unwrap(), "--folds", "all"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("4 folds"), "{out}");
    for bad in ["1", "0", "x"] {
        let (code, _, err) = cli(&["eval", "--corpus", c.to_str().unwrap(), "--folds", bad]);
        assert_eq!(code, 2, "--folds {bad}: {err}");
        assert!(err.contains("--folds") || err.contains("folds"), "{err}");
    }
    // --folds with --model is refused.
    let (code, _, err) = cli(&["eval", "--corpus", c.to_str().unwrap(), "--folds", "2", "--model", "m.tfmodel"]);
    assert_eq!(code, 2, "{err}");
}

/// The paper's single split on the haskins corpus and its cross-validation
/// by take: F01's two takes each scored once; the speakers with one take
/// are said to be left out.
#[test]
fn haskins_cross_validation_scores_both_takes_of_f01() {
    let Some(shared) = common::shared_dir("haskins_cross_validation_scores_both_takes_of_f01") else { return };
    let corpus = shared.join("data/haskins-ieee");
    let (code, out, err) = cli(&["eval", "--corpus", corpus.to_str().unwrap(), "--folds", "all"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("speaker M01: a single take"), "{err}");
    let row = out.lines().find(|l| l.starts_with("F01") && l.contains("neural")).unwrap();
    assert!(row.split_whitespace().nth(3) == Some("2"), "{row}");
}
