//! Beyond the paper: the estimators that use acoustic context, in the model
//! file and through `train`, `predict`, `eval` and `study`, with their bad
//! inputs (unknown estimators, contexts longer than the utterance, models
//! trained on other features).

use crate::common;

use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;

use common::{talkface, tiny_corpus};

fn ok(mut c: Command) -> std::process::Output {
    let out = c.output().unwrap();
    assert!(out.status.success(), "{c:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

/// Exit status 2, one line on stderr containing every `needles`, no panic.
fn fails(mut c: Command, needles: &[&str]) {
    let out = c.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{c:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

fn cmd(args: &[&OsStr]) -> Command {
    let mut c = talkface();
    c.args(args);
    c
}

/// Small budgets: these tests are about plumbing, not accuracy.
const FAST: [&str; 4] = ["--epochs", "10", "--mlp-width", "16"];

#[test]
fn context_estimators_train_predict_and_score() {
    let dir = tempfile::tempdir().unwrap();
    let corpus = dir.path().join("corpus");
    tiny_corpus(&corpus, 1, 3, 3);
    let model = dir.path().join("m.tfmodel");
    let mut c = cmd(&["train".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--out".as_ref(), model.as_os_str()]);
    c.args(["--estimators", "neural,linear,ridge,mlp,tcn", "--context", "3"]).args(FAST);
    ok(c);
    let m = talkface::model::FaceModel::load(&model).unwrap();
    use talkface::model::Estimator::*;
    assert_eq!(m.estimators(), vec![Neural, Linear, Ridge, Mlp, Tcn]);
    assert_eq!(m.version, talkface::model::VERSION);
    assert_eq!(m.params.context, 3);
    assert_eq!(m.get::<talkface::model::ridge::RidgeEstimator>().unwrap().inputs, 7 * 10, "±3 frames of 10 LSPs");

    // predict --estimator all: one file per estimator.
    let wav = dir.path().join("speech.wav");
    talkface::audio::write_wav_i16(&wav, &talkface::audio::speechlike(3.0, 16_000)).unwrap();
    let out = dir.path().join("pred.csv");
    let mut c = cmd(&["predict".as_ref(), "--model".as_ref(), model.as_os_str(), "--audio".as_ref(), wav.as_os_str()]);
    c.args([OsStr::new("--estimator"), "all".as_ref(), "--out".as_ref(), out.as_os_str()]);
    ok(c);
    for e in ["neural", "linear", "ridge", "mlp", "tcn"] {
        let (header, rows) = common::read_numeric_csv(&dir.path().join(format!("pred.{e}.csv")));
        assert_eq!(header.len(), 1 + m.meta.columns.len());
        assert_eq!(rows.len(), 180, "{e}");
        assert!(rows.iter().flatten().all(|v| v.is_finite()), "{e}");
    }

    // eval --model scores every estimator the model holds.
    let json = dir.path().join("scores.json");
    let mut c = cmd(&["eval".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--model".as_ref(), model.as_os_str()]);
    c.args([OsStr::new("--json"), json.as_os_str()]);
    let table = String::from_utf8(ok(c).stdout).unwrap();
    for e in ["neural", "linear", "ridge", "mlp", "tcn"] {
        assert!(table.lines().any(|l| l.split_whitespace().nth(1) == Some(e)), "{e} row missing:\n{table}");
    }

    // Bad input: a context longer than the utterance, an estimator the model
    // lacks or that does not exist, features other than the model's.
    let short = dir.path().join("short.wav");
    talkface::audio::write_wav_i16(&short, &talkface::audio::speechlike(0.09, 16_000)).unwrap();
    let mut c = cmd(&["predict".as_ref(), "--model".as_ref(), model.as_os_str(), "--audio".as_ref(), short.as_os_str()]);
    c.args([OsStr::new("--estimator"), "ridge".as_ref(), "--out".as_ref(), dir.path().join("s.csv").as_os_str()]);
    fails(c, &["context of ±3 frames", "longer than the utterance"]);
    let paper = dir.path().join("paper.tfmodel");
    let mut c = cmd(&["train".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--out".as_ref(), paper.as_os_str()]);
    c.args(["--epochs", "5"]);
    ok(c);
    let mut c = cmd(&["predict".as_ref(), "--model".as_ref(), paper.as_os_str(), "--audio".as_ref(), wav.as_os_str()]);
    c.args([OsStr::new("--estimator"), "tcn".as_ref(), "--out".as_ref(), dir.path().join("t.csv").as_os_str()]);
    fails(c, &["paper.tfmodel", "no `tcn` estimator", "neural, linear"]);
    let mut c = cmd(&["predict".as_ref(), "--model".as_ref(), paper.as_os_str(), "--audio".as_ref(), wav.as_os_str()]);
    c.args([OsStr::new("--estimator"), "lstm".as_ref(), "--out".as_ref(), dir.path().join("t.csv").as_os_str()]);
    fails(c, &["no estimator `lstm`", "ridge, mlp, tcn"]);
    let mut c = cmd(&["train".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--out".as_ref(), dir.path().join("x").as_os_str()]);
    c.args(["--estimators", "neural,gru"]);
    fails(c, &["gru"]);
    let mut c = cmd(&["eval".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--model".as_ref(), paper.as_os_str()]);
    c.args(["--features", "mfcc", "--deltas"]);
    fails(c, &["paper.tfmodel", "trained on lsp", "mfcc+d"]);
    // Hostile sizes in the new estimators' fields: errors naming the file,
    // never a panic or an absurd allocation.
    let good: serde_json::Value = serde_json::from_slice(&std::fs::read(&model).unwrap()).unwrap();
    let cases: Vec<(&str, Box<dyn Fn(&mut serde_json::Value)>)> = vec![
        ("context", Box::new(|v| v["params"]["context"] = 1_000_000_000_000u64.into())),
        ("tcn_channels", Box::new(|v| v["tcn"]["channels"] = (1u64 << 40).into())),
        ("tcn_dilation", Box::new(|v| v["tcn"]["blocks"][0]["dilation"] = u64::MAX.into())),
        ("mlp_outputs", Box::new(|v| v["mlp"]["layers"][0]["outputs"] = (1u64 << 62).into())),
        ("ridge_inputs", Box::new(|v| v["ridge"]["inputs"] = 3.into())),
        ("mlp_nan", Box::new(|v| v["mlp"]["layers"][0]["bias"][0] = serde_json::Value::Null)),
    ];
    for (name, edit) in cases {
        let mut v = good.clone();
        edit(&mut v);
        let p = dir.path().join(format!("{name}.tfmodel"));
        std::fs::write(&p, serde_json::to_vec(&v).unwrap()).unwrap();
        let e = talkface::model::FaceModel::load(&p).expect_err(name).to_string();
        assert!(e.contains(&format!("{name}.tfmodel")), "{name}: {e}");
    }
    // A model file claiming a later version is refused.
    let text = std::fs::read_to_string(&paper).unwrap().replacen("\"version\": 2", "\"version\": 3", 1);
    let future = dir.path().join("future.tfmodel");
    std::fs::write(&future, text).unwrap();
    let e = talkface::model::FaceModel::load(&future).unwrap_err().to_string();
    assert!(e.contains("future.tfmodel") && e.contains("version 3"), "{e}");
}

/// Model files with the new estimators are byte-identical across thread counts.
#[test]
fn context_models_do_not_depend_on_threads() {
    let dir = tempfile::tempdir().unwrap();
    let corpus = dir.path().join("corpus");
    tiny_corpus(&corpus, 1, 3, 3);
    let mut bytes = Vec::new();
    for threads in [1, 2] {
        let model = dir.path().join(format!("m{threads}.tfmodel"));
        let mut c = cmd(&["train".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--out".as_ref(), model.as_os_str()]);
        c.args(["--estimators", "neural,linear,ridge,mlp,tcn", "--context", "2"]).args(FAST);
        c.env("RAYON_NUM_THREADS", threads.to_string());
        ok(c);
        bytes.push(std::fs::read(&model).unwrap());
    }
    assert!(bytes[0] == bytes[1], "the model depends on the thread count");
}

fn study(corpus: &Path, extra: &[&OsStr]) -> Command {
    let mut c = cmd(&["study".as_ref(), "--corpus".as_ref(), corpus.as_os_str()]);
    c.args(["--feature-sets", "lsp,mfcc+d", "--contexts", "2,4"]).args(FAST).args(extra);
    c
}

#[test]
fn study_runs_the_grid_under_the_papers_protocol() {
    let dir = tempfile::tempdir().unwrap();
    let corpus = dir.path().join("corpus");
    tiny_corpus(&corpus, 1, 3, 3);
    let json = dir.path().join("study.json");
    let png = dir.path().join("study.png");
    let out = ok(study(&corpus, &["--json".as_ref(), json.as_os_str(), "--png".as_ref(), png.as_os_str()]));
    let table = String::from_utf8(out.stdout).unwrap();
    // 2 feature sets × (linear, neural, ridge ±2, ridge ±4, mlp ±2, mlp ±4, tcn).
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 14, "{table}");
    for r in results {
        assert!(r["features"].is_string() && r["context"].is_u64() && r["global"]["mean"].is_f64(), "{r}");
        assert!(r["utterances"].as_array().unwrap().len() == 3);
    }
    let find = |f: &str, e: &str, k: u64| results.iter().find(|r| r["features"] == f && r["estimator"] == e && r["context"] == k);
    assert!(find("mfcc+d", "ridge", 4).is_some() && find("lsp", "tcn", 7).is_some());
    assert!(table.contains("best: "), "{table}");

    // The study's paper rows are the paper's experiment: `eval` with the
    // same settings gives the same linear and neural scores.
    let mut c = cmd(&["eval".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--json".as_ref(), dir.path().join("e.json").as_os_str()]);
    c.args(FAST);
    ok(c);
    let e: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("e.json")).unwrap()).unwrap();
    for est in ["linear", "neural"] {
        let ours = find("lsp", est, 0).unwrap();
        let theirs = e["results"].as_array().unwrap().iter().find(|r| r["estimator"] == est).unwrap();
        assert_eq!(ours["global"], theirs["global"], "{est}");
        assert_eq!(ours["utterances"], theirs["utterances"], "{est}");
    }

    let png_bytes = std::fs::read(&png).unwrap();
    assert_eq!(&png_bytes[1..4], b"PNG");
    let img = talkface::image::Image::read_png(&png).unwrap();
    let dark = img.rgba.chunks(4).filter(|p| p[0] < 128).count();
    assert!(dark > 500, "blank chart");

    // Bad grids are refused before any work.
    fails(study(&corpus, &["--feature-sets".as_ref(), "plp".as_ref()]), &["plp"]);
    fails(study(&corpus, &["--contexts".as_ref(), "100".as_ref()]), &["±100"]);
    fails(study(&corpus, &["--grid-estimators".as_ref(), "gru".as_ref()]), &["gru"]);
    // A context longer than every training utterance (2 s at 60 Hz = 120 frames).
    fails(study(&corpus, &["--contexts".as_ref(), "60".as_ref()]), &["longer than the utterance"]);
    // An estimator that cannot be fitted (more weights than training
    // frames) is a row without scores, not the end of the grid.
    let j2 = dir.path().join("skip.json");
    let mut c = cmd(&["study".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--json".as_ref(), j2.as_os_str()]);
    c.args(["--feature-sets", "lsp", "--grid-estimators", "linear,neural", "--hidden", "200", "--epochs", "3"]);
    let out = ok(c);
    assert!(String::from_utf8_lossy(&out.stderr).contains("not fitted"));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&j2).unwrap()).unwrap();
    let rows = v["results"].as_array().unwrap();
    assert!(rows[0]["skipped"].is_null() && rows[0]["global"]["mean"].is_f64());
    assert!(rows[1]["skipped"].as_str().unwrap().contains("weights"), "{}", rows[1]);
    // Existing outputs need --force.
    fails(study(&corpus, &["--json".as_ref(), json.as_os_str()]), &["study.json", "--force"]);
}
