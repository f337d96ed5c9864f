//! The paper's estimators against independent references and through the
//! CLI: PCA and the linear map against numpy, the smoothing against scipy's
//! sosfiltfilt, the model file, and train / eval / predict end to end.

use crate::common;

use std::ffi::OsStr;
use std::path::Path;


use talkface::model::{FaceModel, PcaParams, Quiet, TrainParams, TrainSet};
use talkface::smooth::ZeroPhaseLowpass;

fn python(args: &[&OsStr]) -> String {
    let out = std::process::Command::new("python3").args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

fn reference(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference").join(name)
}

/// A training set from the tiny corpus's first speaker.
fn tiny_set(dir: &Path) -> TrainSet {
    common::tiny_corpus(dir, 1, 3, 3);
    let corpus = talkface::corpus::Corpus::open(dir).unwrap();
    let data = talkface::pipeline::SpeakerData::load(&corpus, "S0", &Default::default(), Default::default()).unwrap();
    data.train_set().unwrap()
}

#[test]
fn pca_and_linear_match_numpy() {
    if !common::python_reference("pca_and_linear_match_numpy") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let set = tiny_set(&dir.path().join("c"));
    let params = TrainParams { pca: PcaParams { components: Some(4), ..Default::default() }, ..Default::default() };
    let model = params.fit(&set, &Quiet).unwrap();
    let csv = dir.path().join("data.csv");
    let (n, d, c) = (set.inputs.nrows(), set.inputs.ncols(), set.targets.ncols());
    let mut text = (0..d).map(|i| format!("f{i}")).chain((0..c).map(|i| format!("t{i}"))).collect::<Vec<_>>().join(",");
    text.push('\n');
    for r in 0..n {
        let row: Vec<String> = set.inputs.row(r).iter().chain(set.targets.row(r).iter()).map(|v| format!("{v:e}")).collect();
        text.push_str(&row.join(","));
        text.push('\n');
    }
    std::fs::write(&csv, text).unwrap();
    let coef = dir.path().join("coef.json");
    python(&[reference("model_ref.py").as_os_str(), csv.as_os_str(), "4".as_ref(), "0".as_ref(), "--out".as_ref(), coef.as_os_str()]);
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&coef).unwrap()).unwrap();
    let num = |v: &serde_json::Value| v.as_f64().unwrap();
    for (i, ev) in r["eigenvalues"].as_array().unwrap().iter().enumerate() {
        let ours = model.pca.eigenvalues[i];
        assert!((ours - num(ev)).abs() < 1e-9 * (1.0 + ours.abs()), "eigenvalue {i}: {ours} vs {ev}");
    }
    for j in 0..c {
        assert!((model.pca.mean[j] - num(&r["mean"][j])).abs() < 1e-9);
    }
    // Components and the linear map agree up to the sign of each component.
    for k in 0..4 {
        let theirs: Vec<f64> = r["components"][k].as_array().unwrap().iter().map(num).collect();
        let dotp: f64 = model.pca.component(k).iter().zip(&theirs).map(|(a, b)| a * b).sum();
        let sign = dotp.signum();
        for j in 0..c {
            assert!((model.pca.component(k)[j] - sign * theirs[j]).abs() < 1e-7, "component {k}");
        }
        // numpy's lstsq solution: (d+1) × k, rows = features then bias.
        for i in 0..d {
            let w = num(&r["linear"][i][k]) * sign;
            assert!((model.linear().weights[k * d + i] - w).abs() < 1e-6 * (1.0 + w.abs()), "weight {k},{i}");
        }
        let b = num(&r["linear"][d][k]) * sign;
        assert!((model.linear().bias[k] - b).abs() < 1e-6 * (1.0 + b.abs()));
    }
}

#[test]
fn smoothing_matches_scipy_sosfiltfilt() {
    if !common::python_reference("smoothing_matches_scipy_sosfiltfilt") {
        return;
    }
    let x: Vec<f64> = (0..300).map(|i| (i as f64 * 0.37).sin() + 0.5 * (i as f64 * 0.05).cos() + if i % 17 == 0 { 1.0 } else { 0.0 }).collect();
    let list = x.iter().map(|v| format!("{v:e}")).collect::<Vec<_>>().join(",");
    for (order, fc) in [(4, 8.0), (3, 5.0), (2, 12.0)] {
        let code = format!(
            "import numpy as np; from scipy.signal import butter, sosfiltfilt; \
             x = np.array([{list}]); y = sosfiltfilt(butter({order}, {fc}, fs=60.0, output='sos'), x); \
             print(','.join(repr(float(v)) for v in y))"
        );
        let out = python(&["-c".as_ref(), code.as_ref()]);
        let want: Vec<f64> = out.trim().split(',').map(|v| v.parse().unwrap()).collect();
        let f = ZeroPhaseLowpass::butterworth(order, fc, 60.0).unwrap();
        let mut y = vec![0.0; x.len()];
        f.apply(&x, &mut y, &mut Vec::new());
        let worst = y.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-12, "order {order} at {fc} Hz: worst {worst}");
    }
}

#[test]
fn model_file_is_deterministic_and_checked() {
    let dir = tempfile::tempdir().unwrap();
    let set = tiny_set(&dir.path().join("c"));
    let params = TrainParams::default();
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let a = one.install(|| params.fit(&set, &Quiet).unwrap());
    let b = two.install(|| params.fit(&set, &Quiet).unwrap());
    let (pa, pb) = (dir.path().join("a.tfmodel"), dir.path().join("b.tfmodel"));
    a.save(&pa).unwrap();
    b.save(&pb).unwrap();
    assert_eq!(std::fs::read(&pa).unwrap(), std::fs::read(&pb).unwrap(), "thread count changed the model");
    let back = FaceModel::load(&pa).unwrap();
    assert_eq!(back, a);
    // Predictions from the loaded model equal the fitted one's.
    let x1 = talkface::pipeline::estimate(&a, &set.inputs, talkface::model::Estimator::Neural).unwrap();
    let x2 = talkface::pipeline::estimate(&back, &set.inputs, talkface::model::Estimator::Neural).unwrap();
    assert_eq!(x1, x2);

    let text = std::fs::read_to_string(&pa).unwrap();
    let check = |name: &str, content: &str, words: &[&str]| {
        let p = dir.path().join(name);
        std::fs::write(&p, content).unwrap();
        let e = FaceModel::load(&p).unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
        for w in words {
            assert!(e.contains(w), "{name}: `{w}` missing from {e}");
        }
    };
    check("truncated.tfmodel", &text[..text.len() / 2], &["invalid JSON"]);
    check("version.tfmodel", &text.replacen("\"version\": 2", "\"version\": 3", 1), &["version 3", "reads versions 1 to 2"]);
    // A version 1 file (the paper's estimators only) still loads, the same model.
    let v1 = dir.path().join("v1.tfmodel");
    std::fs::write(&v1, text.replacen("\"version\": 2", "\"version\": 1", 1)).unwrap();
    let old = FaceModel::load(&v1).unwrap();
    assert_eq!(old.estimators(), a.estimators());
    assert_eq!(old.neural(), a.neural());
    check("format.tfmodel", &text.replacen("\"talkface-model\"", "\"other\"", 1), &["format `other`"]);
    check("notjson.tfmodel", "hello", &["not a talkface model"]);
    // An edited shape: drop one PCA mean entry.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["pca"]["mean"].as_array_mut().unwrap().pop();
    check("shape.tfmodel", &v.to_string(), &["inconsistent model"]);
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["neural"]["nets"].as_array_mut().unwrap().pop();
    check("nets.tfmodel", &v.to_string(), &["inconsistent model", "nets"]);
}

fn cli(args: &[&str]) -> (i32, String, String) {
    let os: Vec<&OsStr> = args.iter().map(OsStr::new).collect();
    common::run_talkface(&os)
}

#[test]
fn train_eval_predict_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("corpus");
    common::tiny_corpus(&c, 2, 3, 3);
    let cs = c.to_str().unwrap();
    let models = dir.path().join("models");
    let (code, out, err) = cli(&["train", "--corpus", cs, "--out", models.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("speaker S0") && out.contains("speaker S1"), "{out}");
    let m0 = models.join("S0.tfmodel");
    assert!(m0.is_file() && models.join("S1.tfmodel").is_file());

    let json = dir.path().join("eval.json");
    let (code, out, err) = cli(&["eval", "--corpus", cs, "--json", json.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("Global") && out.contains("neural") && out.contains("linear"), "{out}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(v["corpus"], "tiny");
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 4);
    for r in results {
        for key in ["speaker", "estimator", "k", "variance_explained", "global", "regions", "utterances"] {
            assert!(r.get(key).is_some(), "{key} missing");
        }
        assert!(r["global"]["mean"].as_f64().unwrap() > 0.5, "{r}");
        assert_eq!(r["utterances"].as_array().unwrap().len(), 3);
        assert!(r["regions"]["r1"]["sd"].is_number());
    }
    // The same experiment through one saved model scores the same.
    let (code, out2, err) = cli(&["eval", "--corpus", cs, "--model", m0.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let s0_rows = |t: &str| t.lines().filter(|l| l.starts_with("S0")).map(str::to_string).collect::<Vec<_>>();
    assert_eq!(s0_rows(&out), s0_rows(&out2));

    let wav = c.join("audio/S0_T1_K3.wav");
    let pred = dir.path().join("pred.csv");
    let (code, _, err) = cli(&["predict", "--model", m0.to_str().unwrap(), "--audio", wav.to_str().unwrap(), "--estimator", "both", "--out", pred.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    for est in ["neural", "linear"] {
        let p = dir.path().join(format!("pred.{est}.csv"));
        let track = talkface::corpus::tracks::read_csv(&p).unwrap();
        assert_eq!(track.columns.len(), 9);
        assert_eq!(track.sources.len(), 3);
        assert!(track.data.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn bad_estimator_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("corpus");
    common::tiny_corpus(&c, 1, 2, 1);
    let cs = c.to_str().unwrap();
    // No held-out take anywhere (one take per sentence).
    let (code, _, err) = cli(&["eval", "--corpus", cs]);
    assert_eq!(code, 2);
    assert!(err.contains("held-out take") && err.contains("corpus.toml"), "{err}");
    assert_eq!(err.lines().filter(|l| !l.contains("warning")).count(), 1, "{err}");

    // Fewer training frames than parameters: nets of 10 hidden units on ~2 s.
    let c2 = dir.path().join("c2");
    common::tiny_corpus(&c2, 1, 1, 2);
    let (code, _, err) = cli(&["eval", "--corpus", c2.to_str().unwrap(), "--hidden", "40"]);
    assert_eq!(code, 2);
    assert!(err.contains("training frames") && err.contains("weights"), "{err}");

    // A constant channel is dropped with a warning; all constant is an error.
    let c3 = dir.path().join("c3");
    common::tiny_corpus(&c3, 1, 2, 2);
    for entry in std::fs::read_dir(c3.join("tracks")).unwrap() {
        let p = entry.unwrap().path();
        let text = std::fs::read_to_string(&p).unwrap();
        let fixed: Vec<String> = text
            .lines()
            .enumerate()
            .map(|(i, l)| {
                if i == 0 {
                    return l.to_string();
                }
                let mut f: Vec<&str> = l.split(',').collect();
                f[1] = "4.0";
                f.join(",")
            })
            .collect();
        std::fs::write(&p, fixed.join("\n") + "\n").unwrap();
    }
    let (code, _, err) = cli(&["eval", "--corpus", c3.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("`A_x` is constant in training: dropped"), "{err}");

    // A model whose markers the corpus lacks.
    let model = dir.path().join("m.tfmodel");
    let (code, _, err) = cli(&["train", "--corpus", c3.to_str().unwrap(), "--out", model.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let c4 = dir.path().join("c4");
    common::tiny_corpus(&c4, 1, 2, 2);
    for entry in std::fs::read_dir(c4.join("tracks")).unwrap() {
        let p = entry.unwrap().path();
        let text = std::fs::read_to_string(&p).unwrap().replacen("B_x,B_y,B_z", "D_x,D_y,D_z", 1);
        std::fs::write(&p, text).unwrap();
    }
    std::fs::write(c4.join("corpus.toml"), std::fs::read_to_string(c4.join("corpus.toml")).unwrap().replace("\"B\"", "\"D\"")).unwrap();
    let (code, _, err) = cli(&["eval", "--corpus", c4.to_str().unwrap(), "--model", model.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("m.tfmodel") && err.contains("`B_x`"), "{err}");

    // A truncated model at predict; the output is not written.
    let text = std::fs::read(&model).unwrap();
    let broken = dir.path().join("broken.tfmodel");
    std::fs::write(&broken, &text[..text.len() - 100]).unwrap();
    let out = dir.path().join("never.csv");
    let wav = c3.join("audio/S0_T0_K1.wav");
    let (code, _, err) = cli(&["predict", "--model", broken.to_str().unwrap(), "--audio", wav.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("broken.tfmodel"), "{err}");
    assert!(!out.exists());

    // A failed train leaves an existing model untouched.
    let before = std::fs::read(&model).unwrap();
    let (code, _, _) = cli(&["train", "--corpus", c2.to_str().unwrap(), "--hidden", "40", "--out", model.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert_eq!(std::fs::read(&model).unwrap(), before);
}

