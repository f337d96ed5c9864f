//! A live session saved as a corpus folder (FORMAT.md):
//! `DIR/audio/<id>.wav` (the chosen channel at the source rate, 32-bit
//! float), `DIR/tracks/<id>.csv` (the face frames shown: the estimates,
//! not measurements — the manifest's description says so) and
//! `DIR/corpus.toml`, written last. Every file is written atomically; an
//! existing recording is kept unless `force`.

use std::path::{Path, PathBuf};

use super::LiveError;
use super::pipeline::FaceFrame;
use crate::model::FaceModel;

/// What the recording says about itself.
#[derive(Debug, Clone)]
pub struct RecordInfo<'a> {
    pub id: &'a str,
    /// The model's file, for the description.
    pub model_path: &'a Path,
    pub estimator: crate::model::Estimator,
    /// How the frames were smoothed ("causal 8 Hz order 4", "none").
    pub smoothing: String,
    pub source: String,
}

/// Writes the recording; returns the manifest's path.
pub fn write_recording(dir: &Path, info: &RecordInfo, model: &FaceModel, rate_hz: u32, audio: &[f32], faces: &[FaceFrame], force: bool) -> Result<PathBuf, LiveError> {
    let manifest = dir.join("corpus.toml");
    let err = |path: &Path, msg: String| LiveError::Record { path: path.to_owned(), msg };
    if manifest.exists() && !force {
        return Err(err(&manifest, "exists (use --force to replace the recording)".into()));
    }
    for sub in ["audio", "tracks"] {
        std::fs::create_dir_all(dir.join(sub)).map_err(|e| err(&dir.join(sub), format!("cannot create: {e}")))?;
    }
    let wav = dir.join("audio").join(format!("{}.wav", info.id));
    write_wav_atomic(&wav, rate_hz, audio).map_err(|e| err(&wav, format!("cannot write: {e}")))?;
    let csv = dir.join("tracks").join(format!("{}.csv", info.id));
    let times: Vec<f64> = faces.iter().map(|f| f.time_s).collect();
    let cols = model.meta.columns.len();
    let x = nalgebra::DMatrix::from_fn(faces.len(), cols, |r, c| faces[r].values[c]);
    crate::corpus::tracks::write_matrix_csv(&csv, &times, &model.meta.columns, &x).map_err(|e| err(&csv, format!("cannot write: {e}")))?;
    let text = manifest_text(info, model);
    crate::io::write_bytes_atomic(&manifest, text.as_bytes()).map_err(|e| err(&manifest, format!("cannot write: {e}")))?;
    Ok(manifest)
}

fn write_wav_atomic(path: &Path, rate_hz: u32, samples: &[f32]) -> std::io::Result<()> {
    let spec = hound::WavSpec { channels: 1, sample_rate: rate_hz, bits_per_sample: 32, sample_format: hound::SampleFormat::Float };
    crate::io::write_atomic(path, |w| {
        let io = |e: hound::Error| std::io::Error::other(e.to_string());
        let mut wav = hound::WavWriter::new(w, spec).map_err(io)?;
        for &s in samples {
            wav.write_sample(s).map_err(io)?;
        }
        wav.finalize().map_err(io)
    })
}

/// The manifest: the model's rate, units and regions (by marker/channel).
fn manifest_text(info: &RecordInfo, model: &FaceModel) -> String {
    use toml::Value;
    let meta = &model.meta;
    let mut t = toml::Table::new();
    t.insert("name".into(), Value::String(format!("live-{}", info.id)));
    t.insert(
        "description".into(),
        Value::String(format!(
            "talkface live recording of {}: tracks/ hold the {} estimates of model {} (smoothing: {}), not measurements",
            info.source,
            info.estimator.name(),
            info.model_path.display(),
            info.smoothing
        )),
    );
    t.insert("frame_rate_hz".into(), Value::Float(meta.features.frame_rate_hz));
    t.insert("units".into(), Value::String(meta.units.clone()));
    t.insert("axes".into(), Value::String(format!("those of the model's corpus `{}`", meta.corpus)));
    let mut regions = toml::Table::new();
    for r in &meta.regions {
        let names: Vec<Value> = meta
            .sources
            .iter()
            .filter(|s| s.columns.iter().any(|c| r.columns.contains(c)))
            .map(|s| Value::String(s.name.clone()))
            .collect();
        if !names.is_empty() {
            regions.insert(r.name.clone(), Value::Array(names));
        }
    }
    t.insert("regions".into(), Value::Table(regions));
    let mut u = toml::Table::new();
    u.insert("id".into(), Value::String(info.id.into()));
    u.insert("speaker".into(), Value::String(meta.speaker.clone()));
    u.insert("sentence".into(), Value::String(info.id.into()));
    u.insert("take".into(), Value::Integer(1));
    t.insert("utterance".into(), Value::Array(vec![Value::Table(u)]));
    toml::to_string(&t).expect("a table of strings, numbers and arrays serialises")
}
