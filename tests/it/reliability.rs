//! Nothing lost, nothing different: outputs are never overwritten without
//! `--force`, a `train` killed in the middle of writing its model leaves the
//! old model intact, and the same inputs and seed give byte-identical model
//! files and predictions across runs and thread counts.

use crate::common;

use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{talkface, tiny_corpus};

fn os(s: &str) -> &OsStr {
    OsStr::new(s)
}

/// A small corpus (1 speaker, 3 sentences × 3 takes) and a speech file.
fn setup(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let corpus = dir.join("corpus");
    tiny_corpus(&corpus, 1, 3, 3);
    let wav = dir.join("speech.wav");
    talkface::audio::write_wav_i16(&wav, &talkface::audio::speechlike(7.0, 16_000)).unwrap();
    (corpus, wav)
}

/// `talkface train` with a small net budget (these tests are about files,
/// not about accuracy), on `threads` rayon threads.
fn train(corpus: &Path, out: &Path, threads: usize, extra: &[&str]) -> Command {
    let mut c = talkface();
    c.args([os("train"), os("--corpus"), corpus.as_os_str(), os("--out"), out.as_os_str()]);
    c.args(["--epochs", "8"]).args(extra);
    if !extra.contains(&"--seed") {
        c.args(["--seed", "7"]);
    }
    c.env("RAYON_NUM_THREADS", threads.to_string());
    c
}

fn ok(mut c: Command) -> std::process::Output {
    let out = c.output().unwrap();
    assert!(out.status.success(), "{:?}: {}", c, String::from_utf8_lossy(&out.stderr));
    out
}

fn refused(mut c: Command, path: &Path) {
    let out = c.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{c:?}: {stderr}");
    assert!(stderr.contains(&path.display().to_string()) && stderr.contains("--force"), "{stderr}");
}

#[test]
fn outputs_are_not_overwritten_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let (corpus, wav) = setup(dir.path());
    let model = dir.path().join("m.tfmodel");
    ok(train(&corpus, &model, 2, &[]));

    // Every command refuses an output that exists, before doing any work,
    // and leaves it as it was.
    let sentinel = b"precious\n";
    let features_out = dir.path().join("lsp.csv");
    let predict_out = dir.path().join("pred.csv");
    let json_out = dir.path().join("scores.json");
    for p in [&features_out, &predict_out, &json_out] {
        std::fs::write(p, sentinel).unwrap();
    }
    let before = std::fs::read(&model).unwrap();
    refused(train(&corpus, &model, 2, &[]), &model);
    assert_eq!(std::fs::read(&model).unwrap(), before);

    let mut c = talkface();
    c.args([os("features"), wav.as_os_str(), os("--out"), features_out.as_os_str()]);
    refused(c, &features_out);
    let mut c = talkface();
    c.args([os("predict"), os("--model"), model.as_os_str(), os("--audio"), wav.as_os_str(), os("--out"), predict_out.as_os_str()]);
    refused(c, &predict_out);
    let mut c = talkface();
    c.args([os("eval"), os("--corpus"), corpus.as_os_str(), os("--model"), model.as_os_str(), os("--json"), json_out.as_os_str()]);
    refused(c, &json_out);
    for p in [&features_out, &predict_out, &json_out] {
        assert_eq!(std::fs::read(p).unwrap(), sentinel, "{} was changed", p.display());
    }
    let glb = dir.path().join("head.glb");
    std::fs::write(&glb, sentinel).unwrap();
    let mut c = talkface();
    c.args([os("mesh"), os("procedural"), os("--out"), glb.as_os_str()]);
    refused(c, &glb);
    assert_eq!(std::fs::read(&glb).unwrap(), sentinel);

    // With --force they replace it.
    let mut c = talkface();
    c.args([os("features"), wav.as_os_str(), os("--out"), features_out.as_os_str(), os("--force")]);
    ok(c);
    assert!(std::fs::read_to_string(&features_out).unwrap().starts_with("time_s,lsp1"));
    let mut c = talkface();
    c.args([os("predict"), os("--model"), model.as_os_str(), os("--audio"), wav.as_os_str()]);
    c.args([os("--out"), predict_out.as_os_str(), os("--force")]);
    ok(c);
    assert!(std::fs::read_to_string(&predict_out).unwrap().starts_with("time_s,"));
}

/// The streaming `features` command writes what the library's batch front
/// end computes, value for value.
#[test]
fn features_command_streams_the_batch_result() {
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("speech.wav");
    talkface::audio::write_wav_f32(&wav, &talkface::audio::speechlike(9.5, 22_050)).unwrap();
    let out = dir.path().join("lsp.csv");
    let mut c = talkface();
    c.args([os("features"), wav.as_os_str(), os("--rms"), os("--out"), out.as_os_str()]);
    ok(c);
    let config = talkface::features::FeatureConfig { rms: true, ..Default::default() };
    let batch = talkface::features::features_of_wav(&wav, 0, &config, &talkface::features::FrameTimes::Fixed).unwrap();
    let (header, rows) = common::read_numeric_csv(&out);
    assert_eq!(header.len(), 1 + batch.dims());
    assert_eq!(rows.len(), batch.frames());
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row[0], batch.times_s[i]);
        // Rust's float formatting round-trips, so equality is exact.
        assert_eq!(&row[1..], batch.row(i), "frame {i}");
    }
}

/// A `train` killed while its new model is in the temporary file (held there
/// by the TALKFACE_TEST_STALL_WRITE fault injection) leaves the old model
/// byte for byte, and the next run replaces it normally.
#[cfg(unix)]
#[test]
fn killed_train_leaves_the_old_model_intact() {
    let dir = tempfile::tempdir().unwrap();
    let (corpus, _) = setup(dir.path());
    let model = dir.path().join("m.tfmodel");
    ok(train(&corpus, &model, 2, &[]));
    let old = std::fs::read(&model).unwrap();

    // Other data (seed) so that the new model would differ.
    let mut c = train(&corpus, &model, 2, &["--force", "--seed", "99"]);
    c.env("TALKFACE_TEST_STALL_WRITE", "m.tfmodel").stderr(Stdio::piped()).stdout(Stdio::null());
    let mut child = c.spawn().unwrap();
    // Wait until the new model sits complete in its temporary file.
    let start = Instant::now();
    let tmp = loop {
        let found = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| p.file_name().unwrap().to_string_lossy().starts_with(".m.tfmodel."));
        if let Some(t) = found {
            if std::fs::metadata(&t).map(|m| m.len() > 1000).unwrap_or(false) {
                break t;
            }
        }
        assert!(start.elapsed() < Duration::from_secs(120), "train never reached the write");
        assert!(child.try_wait().unwrap().is_none(), "train ended before the write");
        std::thread::sleep(Duration::from_millis(20));
    };
    // Give the stall a moment to be reached (the content is flushed before it).
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        use std::io::Read;
        let mut s = String::new();
        let mut buf = [0u8; 256];
        while !s.contains("test stall") {
            match stderr.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => s.push_str(&String::from_utf8_lossy(&buf[..n])),
            }
        }
        s
    });
    let said = reader.join().unwrap();
    assert!(said.contains("test stall"), "{said}");
    child.kill().unwrap();
    child.wait().unwrap();

    assert_eq!(std::fs::read(&model).unwrap(), old, "the old model was damaged");
    let new = std::fs::read(&tmp).unwrap();
    assert_ne!(new, old, "the interrupted write held the same model");
    talkface::model::FaceModel::load(&model).unwrap();

    // A normal run afterwards replaces the model.
    ok(train(&corpus, &model, 2, &["--force", "--seed", "99"]));
    assert_eq!(std::fs::read(&model).unwrap(), new);
}

/// Same inputs and seed: byte-identical model files and predictions, run
/// after run and on 1, 2 or 3 threads.
#[test]
fn models_and_predictions_do_not_depend_on_runs_or_threads() {
    let dir = tempfile::tempdir().unwrap();
    let (corpus, wav) = setup(dir.path());
    let mut models = Vec::new();
    let mut predictions = Vec::new();
    for (run, threads) in [1usize, 2, 3, 2].into_iter().enumerate() {
        let model = dir.path().join(format!("m{run}.tfmodel"));
        ok(train(&corpus, &model, threads, &[]));
        let pred = dir.path().join(format!("p{run}.csv"));
        let mut c = talkface();
        c.args([os("predict"), os("--model"), model.as_os_str(), os("--audio"), wav.as_os_str()]);
        c.args([os("--estimator"), os("both"), os("--out"), pred.as_os_str()]);
        c.env("RAYON_NUM_THREADS", threads.to_string());
        ok(c);
        models.push(std::fs::read(&model).unwrap());
        let neural = std::fs::read(dir.path().join(format!("p{run}.neural.csv"))).unwrap();
        let linear = std::fs::read(dir.path().join(format!("p{run}.linear.csv"))).unwrap();
        predictions.push((neural, linear));
    }
    for i in 1..models.len() {
        assert!(models[i] == models[0], "model of run {i} differs from run 0");
        assert!(predictions[i] == predictions[0], "predictions of run {i} differ from run 0");
    }
    assert!(models[0].len() > 1000 && predictions[0].0.len() > 1000);
}
