//! `cargo bench --bench viewer`: frame time of the whole viewer, headless
//! (egui_kittest's wgpu harness, 1280×800, the ui drawn and rendered each
//! frame), on a small synthetic corpus and its model, the built-in face.
//! This replaces `talkface view --bench-frames`: no window, so no present
//! and no compositor, but the harness reads each frame back (measured here,
//! not in a window), so the figures are comparable with each other, not
//! with the old window figures. Each frame seeks one 60 Hz frame on (the
//! clock frozen), as playing does; the first 10 frames are not timed.

#[path = "support/mod.rs"]
mod support;

use std::time::Instant;

use egui_kittest::Harness;
use talkface::ui::{TalkfaceApp, ViewerOptions};

const FRAMES: usize = 100;
const WARMUP: usize = 10;

fn main() {
    support::report("bench viewer", || {
        let dir = tempfile::tempdir()?;
        let (corpus, model) = corpus_and_model(dir.path())?;
        for (size, hide) in [([1280.0, 800.0], ""), ([1280.0, 800.0], "faces"), ([1280.0, 800.0], "faces,plots,table,browser"), ([640.0, 400.0], "")] {
            frame_times(&corpus, &model, size, hide)?;
        }
        Ok(())
    });
}

/// A synthetic corpus (1 speaker, 2 sentences × 3 takes) and its model.
fn corpus_and_model(dir: &std::path::Path) -> anyhow::Result<(std::path::PathBuf, std::path::PathBuf)> {
    use talkface::corpus::{Corpus, HoldOut};
    use talkface::synth::{self, SynthParams};
    let c = dir.join("corpus");
    synth::write_corpus(&synth::generate(&SynthParams { speakers: 1, sentences: 2, takes: 3, ..SynthParams::default() })?, &c, false)?;
    let corpus = Corpus::open(&c)?;
    let f = talkface::features::FeatureConfig { frame_rate_hz: corpus.frame_rate_hz, ..Default::default() };
    let data = talkface::pipeline::SpeakerData::load(&corpus, &corpus.speakers()[0], &f, HoldOut::Largest)?;
    let model = talkface::model::TrainParams::default().fit(&data.train_set()?, &talkface::model::Quiet)?;
    let m = dir.join("spk1.tfmodel");
    model.save(&m)?;
    Ok((c, m))
}

fn frame_times(corpus: &std::path::Path, model: &std::path::Path, size: [f32; 2], hide: &str) -> anyhow::Result<()> {
    let options = ViewerOptions {
        corpus: Some(corpus.to_owned()),
        utterance: Some("spk1_s01_t3".into()),
        models: vec![model.to_owned()],
        muted: true,
        hide: talkface::ui::Hidden::parse(hide).map_err(anyhow::Error::msg)?,
        ..Default::default()
    };
    let mut h = Harness::builder().with_size(egui::vec2(size[0], size[1])).wgpu().build_eframe(move |cc| TalkfaceApp::new(cc, options));
    h.state_mut().clock_mut().freeze(Instant::now());
    h.run();
    if let Some(e) = h.state().errors().first() {
        anyhow::bail!("the viewer reports: {e}");
    }
    let duration = h.state().view().map(|v| v.duration_secs()).unwrap_or(1.0);
    let mut gaps_ms = Vec::with_capacity(FRAMES);
    for k in 0..FRAMES + WARMUP {
        let t0 = Instant::now();
        h.state_mut().seek((k as f64 / 60.0) % duration);
        h.step();
        h.render().map_err(|e| anyhow::anyhow!("render: {e}"))?;
        if k >= WARMUP {
            gaps_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    let mut sorted = gaps_ms.clone();
    sorted.sort_by(f64::total_cmp);
    let mean = gaps_ms.iter().sum::<f64>() / gaps_ms.len() as f64;
    println!(
        "viewer {}x{}{}: mean {:.1} ms ({:.1} frames/s), median {:.1} ms, p95 {:.1} ms over {FRAMES} frames",
        size[0],
        size[1],
        if hide.is_empty() { String::new() } else { format!(", --hide {hide}") },
        mean,
        1e3 / mean,
        sorted[sorted.len() / 2],
        sorted[(sorted.len() as f64 * 0.95) as usize - 1]
    );
    Ok(())
}
