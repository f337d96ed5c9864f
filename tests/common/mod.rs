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
    python_modules(test, &["numpy", "scipy"])
}

/// True when python3 can import every module of `modules`; else as
/// [`python_reference`]: skipped, or failed under `TALKFACE_REQUIRE_REFERENCE=1`.
pub fn python_modules(test: &str, modules: &[&str]) -> bool {
    let list = modules.join(", ");
    let ok = std::process::Command::new("python3")
        .args(["-c", &format!("import {list}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        if std::env::var("TALKFACE_REQUIRE_REFERENCE").is_ok_and(|v| v == "1") {
            panic!("{test}: TALKFACE_REQUIRE_REFERENCE=1 but python3 cannot import {list}");
        }
        eprintln!("{test}: SKIPPED: python3 cannot import {list}");
    }
    ok
}

/// True when the tests run on wgpu's GL backend (`WGPU_BACKEND=gl`, CI's
/// second pass of the GPU tests), whose rasterisation of egui's shapes
/// differs from the lavapipe goldens by a few levels at edges.
pub fn gl_backend() -> bool {
    std::env::var("WGPU_BACKEND").is_ok_and(|b| b.eq_ignore_ascii_case("gl") || b.eq_ignore_ascii_case("gles"))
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

/// Runs the `talkface-bench` binary (src/bin/talkface-bench) built for
/// this test run: (status code, stdout, stderr).
pub fn run_talkface_bench(args: &[&std::ffi::OsStr]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_talkface-bench")).args(args).output().expect("run talkface-bench");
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

/// Writes a small corpus in FORMAT.md's layout whose marker tracks are a
/// smooth nonlinear function of the audio's LSPs (so that estimators have
/// something to find): `speakers` × `sentences` × `takes` utterances of
/// about 2 s, 3 markers (A, B, C) in regions `r1` (A, B) and `r2` (C).
pub fn tiny_corpus(dir: &std::path::Path, speakers: usize, sentences: usize, takes: usize) {
    use talkface::audio::{self, Signal};
    use talkface::features::{self, FeatureConfig, FrameTimes};
    std::fs::create_dir_all(dir.join("audio")).unwrap();
    std::fs::create_dir_all(dir.join("tracks")).unwrap();
    let long = audio::speechlike(60.0, 16_000);
    let mut manifest = String::from(
        "name = \"tiny\"\ndescription = \"test corpus: tracks made from the audio's own LSPs\"\nframe_rate_hz = 60.0\nunits = \"mm\"\naxes = \"test\"\n[regions]\nr1 = [\"A\", \"B\"]\nr2 = [\"C\"]\n",
    );
    let mut k = 0;
    for s in 0..speakers {
        for t in 0..sentences {
            for take in 1..=takes {
                let id = format!("S{s}_T{t}_K{take}");
                let start = (k * 7919) % (long.samples.len() - 40_000);
                let len = 30_000 + (k * 1543) % 8000;
                k += 1;
                let sig = Signal::new(long.samples[start..start + len].to_vec(), 16_000);
                audio::write_wav_i16(&dir.join("audio").join(format!("{id}.wav")), &sig).unwrap();
                let f = features::features_of(&sig, &FeatureConfig::default(), &FrameTimes::Fixed).unwrap();
                let mut csv = String::from("time_s,A_x,A_y,A_z,B_x,B_y,B_z,C_x,C_y,C_z\n");
                for i in 0..f.frames() {
                    let l = f.row(i);
                    let a = (3.0 * (l[0] - 0.3)).tanh();
                    let b = (2.0 * (l[2] - l[1] - 0.4)).tanh();
                    let c = (l[4] - 1.2).sin();
                    let vals = [
                        10.0 + a + 0.3 * b,
                        -5.0 + 2.0 * b,
                        1.0 + a * b,
                        3.0 * c + s as f64,
                        a - c,
                        0.5 * b + 0.2 * c,
                        2.0 * a * a,
                        -b + 0.1 * (i as f64 * 0.7).sin(),
                        c * c + a,
                    ];
                    csv.push_str(&format!("{}", f.times_s[i]));
                    for v in vals {
                        csv.push_str(&format!(",{v}"));
                    }
                    csv.push('\n');
                }
                std::fs::write(dir.join("tracks").join(format!("{id}.csv")), csv).unwrap();
                manifest.push_str(&format!(
                    "[[utterance]]\nid = \"{id}\"\nspeaker = \"S{s}\"\nsentence = \"T{t}\"\ntake = {take}\n"
                ));
            }
        }
    }
    std::fs::write(dir.join("corpus.toml"), manifest).unwrap();
}

/// A canonical PCM WAV: fmt fields, the data bytes, and the data length the
/// header declares (default: the real one).
pub fn wav_bytes(format_tag: u16, channels: u16, rate: u32, bits: u16, data: &[u8], declared: Option<u32>) -> Vec<u8> {
    let block = channels * bits.div_ceil(8);
    let mut v = b"RIFF".to_vec();
    v.extend_from_slice(&(36 + data.len() as u32).to_le_bytes());
    v.extend_from_slice(b"WAVEfmt ");
    v.extend_from_slice(&16u32.to_le_bytes());
    v.extend_from_slice(&format_tag.to_le_bytes());
    v.extend_from_slice(&channels.to_le_bytes());
    v.extend_from_slice(&rate.to_le_bytes());
    v.extend_from_slice(&(rate * block as u32).to_le_bytes());
    v.extend_from_slice(&block.to_le_bytes());
    v.extend_from_slice(&bits.to_le_bytes());
    v.extend_from_slice(b"data");
    v.extend_from_slice(&declared.unwrap_or(data.len() as u32).to_le_bytes());
    v.extend_from_slice(data);
    v
}

/// Little-endian f32 samples (WAVE_FORMAT_IEEE_FLOAT data).
pub fn f32_data(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// True when every program in `tools` runs (`-version`/`--version`). Without
/// them a test prints that it skipped, unless `TALKFACE_REQUIRE_REFERENCE=1`
/// (set by `.ci/run`, whose `./run test` installs ffmpeg and sox).
pub fn reference_tools(test: &str, tools: &[&str]) -> bool {
    let missing: Vec<&str> = tools
        .iter()
        .copied()
        .filter(|t| {
            let flag = if *t == "ffmpeg" { "-version" } else { "--version" };
            !std::process::Command::new(t).arg(flag).output().is_ok_and(|o| o.status.success())
        })
        .collect();
    if missing.is_empty() {
        return true;
    }
    if std::env::var("TALKFACE_REQUIRE_REFERENCE").is_ok_and(|v| v == "1") {
        panic!("{test}: TALKFACE_REQUIRE_REFERENCE=1 but {} not found", missing.join(", "));
    }
    eprintln!("{test}: SKIPPED: {} not found", missing.join(", "));
    false
}

/// The faces the rig tests place markers on: the built-in face, and the
/// ICT face from ../shared when there (a missing one fails under
/// `TALKFACE_REQUIRE_SHARED=1`).
pub fn faces(test: &str) -> Vec<(&'static str, talkface::mesh::CpuMesh, talkface::mesh::io::landmarks::Landmarks)> {
    use talkface::mesh::io::{gltf, landmarks::Landmarks};
    use talkface::synth::default_face;
    let (m, l) = default_face::load().unwrap();
    let mut out = vec![("built-in", m, l)];
    if let Some(dir) = shared_dir(test) {
        let dir = dir.join("meshes/ict-face");
        if dir.join("face.glb").is_file() {
            out.push(("ict", gltf::load(&dir.join("face.glb")).unwrap(), Landmarks::load(&dir.join("landmarks.toml")).unwrap()));
        } else if std::env::var("TALKFACE_REQUIRE_SHARED").is_ok_and(|v| v == "1") {
            panic!("{test}: TALKFACE_REQUIRE_SHARED=1 but {} is missing", dir.display());
        }
    }
    out
}

/// The landmark a site stands for on a face (markers first, then landmarks).
pub fn site_landmark(lm: &talkface::mesh::io::landmarks::Landmarks, s: talkface::corpus::sites::Site) -> [f32; 3] {
    s.landmark_names()
        .iter()
        .find_map(|n| lm.marker(n).map(|m| m.position_m).or_else(|| lm.landmarks.iter().find(|l| &l.name == n).map(|l| l.position_m)))
        .unwrap_or_else(|| panic!("no landmark for {s}"))
}

/// True when a GPU adapter can render with `samples` MSAA samples (lavapipe
/// in CI). Without one the test prints that it skipped, unless
/// `TALKFACE_REQUIRE_RENDER=1` (set by `.ci/run`), where it fails.
#[cfg(feature = "viewer")]
#[cfg(feature = "viewer")]
pub mod viewer;

/// The first `secs` of the WAV at `wav`, written (16-bit mono) to `out`:
/// video tests render every frame of their audio, and a 2.4 s take is 143
/// frames where 0.8 s is 48.
pub fn short_clip(wav: &std::path::Path, secs: f64, out: &std::path::Path) -> PathBuf {
    let mut s = talkface::audio::read_wav(wav, 0).unwrap();
    s.samples.truncate((secs * s.sample_rate_hz as f64).round() as usize);
    talkface::audio::write_wav_i16(out, &s).unwrap();
    out.to_owned()
}

pub fn gpu_available(samples: u32) -> bool {
    match talkface::render::Renderer::headless(samples) {
        Ok(_) => true,
        Err(e) => {
            assert!(!std::env::var("TALKFACE_REQUIRE_RENDER").is_ok_and(|v| v == "1"), "{e}");
            eprintln!("SKIPPED: {e}");
            false
        }
    }
}

/// A small synthetic corpus (1 speaker, 2 sentences × 3 takes) in
/// `dir/corpus` and the paper's model trained on it, saved as `dir/model_file`:
/// (corpus dir, model path).
pub fn synth_corpus_and_model(dir: &std::path::Path, model_file: &str) -> (PathBuf, PathBuf) {
    synth_corpus_and_model_with(dir, model_file, &talkface::model::TrainParams::default())
}

/// [`synth_corpus_and_model`] trained with `train`.
pub fn synth_corpus_and_model_with(dir: &std::path::Path, model_file: &str, train: &talkface::model::TrainParams) -> (PathBuf, PathBuf) {
    use talkface::corpus::{Corpus, HoldOut};
    use talkface::model::Quiet;
    use talkface::synth::{self, SynthParams};
    let params = SynthParams { speakers: 1, sentences: 2, takes: 3, ..SynthParams::default() };
    let c = dir.join("corpus");
    synth::write_corpus(&synth::generate(&params).unwrap(), &c, false).unwrap();
    let corpus = Corpus::open(&c).unwrap();
    let f = talkface::features::FeatureConfig { frame_rate_hz: corpus.frame_rate_hz, ..Default::default() };
    let data = talkface::pipeline::SpeakerData::load(&corpus, &corpus.speakers()[0], &f, HoldOut::Largest).unwrap();
    let model = train.fit(&data.train_set().unwrap(), &Quiet).unwrap();
    let m = dir.join(model_file);
    model.save(&m).unwrap();
    (c, m)
}
