//! `talkface demo`: the whole pipeline on the project's own data, with no
//! download: the synthetic talking-face corpus (generated, or reused from
//! the cache when it is the same), the paper's experiment (train per
//! speaker, score the held-out takes, Table 3), then the viewer on a
//! held-out take — or, with `--headless` (or without a display), Table 3,
//! a Figure 2 PNG and the take's rendered frames in a folder.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use talkface::corpus::{Corpus, HoldOut, Role, Utterance};
use talkface::model::TrainParams;
use talkface::synth::{self, SynthParams};

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Folder for the demo corpus, models and outputs (default: the user's
    /// cache folder, `$XDG_CACHE_HOME/talkface/demo` or `~/.cache/talkface/demo`).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Seed of the synthetic corpus and of the nets.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write Table 3, a Figure 2 PNG and rendered frames instead of opening the viewer.
    #[arg(long)]
    pub headless: bool,
    /// Folder for the headless outputs (default: DIR/headless).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Open the viewer muted.
    #[arg(long)]
    pub muted: bool,
}

/// True when a window can be opened here.
fn has_display() -> bool {
    std::env::var_os("DISPLAY").is_some_and(|v| !v.is_empty()) || std::env::var_os("WAYLAND_DISPLAY").is_some_and(|v| !v.is_empty())
        || cfg!(any(target_os = "windows", target_os = "macos"))
}

/// The default demo folder.
pub fn default_dir() -> PathBuf {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("talkface").join("demo")
}

/// Generates the demo corpus into `dir/corpus`, or reuses it when its
/// manifest is the one these parameters make.
pub fn demo_corpus(dir: &std::path::Path, seed: u64) -> anyhow::Result<(Corpus, bool)> {
    let corpus_dir = dir.join("corpus");
    let params = SynthParams { seed, ..SynthParams::default() };
    let generated = synth::generate(&params)?;
    let cached = std::fs::read_to_string(corpus_dir.join("corpus.toml")).is_ok_and(|t| t == generated.manifest_toml())
        && Corpus::open(&corpus_dir).is_ok();
    if !cached {
        std::fs::create_dir_all(&corpus_dir).with_context(|| format!("{}: cannot create", corpus_dir.display()))?;
        synth::write_corpus(&generated, &corpus_dir, true)?;
    }
    Ok((Corpus::open(&corpus_dir)?, cached))
}

pub fn run(args: DemoArgs) -> anyhow::Result<ExitCode> {
    let dir = args.dir.clone().unwrap_or_else(default_dir);
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create the demo folder", dir.display()))?;
    let (corpus, cached) = demo_corpus(&dir, args.seed)?;
    println!(
        "talkface demo: {} the synthetic corpus (a stand-in for real recordings) in {}",
        if cached { "reusing" } else { "generated" },
        corpus.root.display()
    );
    let (report, models) = train_and_score(&corpus, args.seed)?;
    let models_dir = dir.join("models");
    std::fs::create_dir_all(&models_dir)?;
    for m in &models {
        m.save(&models_dir.join(format!("{}.tfmodel", m.meta.speaker)))?;
    }
    // The first held-out take.
    let roles = corpus.split(HoldOut::Largest);
    let (u, _) = corpus.utterances.iter().zip(&roles).find(|(_, r)| **r == Role::Test).context("no held-out take")?;
    // Figure 2, the frames and the viewer need a GPU adapter (any: lavapipe,
    // llvmpipe through GL); without one the demo writes what it can.
    #[cfg(feature = "viewer")]
    let gpu = talkface::render::GpuContext::new_headless().map(|_| ());
    #[cfg(feature = "viewer")]
    let headless = args.headless || !has_display() || gpu.is_err();
    #[cfg(not(feature = "viewer"))]
    let headless = true;
    if !headless {
        #[cfg(feature = "viewer")]
        {
            if open_viewer(&args, &corpus, u, &models, &models_dir) {
                return Ok(ExitCode::SUCCESS);
            }
        }
    } else if !args.headless && !has_display() {
        println!("\nno display: writing the outputs instead of opening the viewer (--headless)");
    }
    let out = args.out.clone().unwrap_or_else(|| dir.join("headless"));
    let model = write_tables_and_estimates(&out, &report, &corpus, u, &models)?;
    #[cfg(not(feature = "viewer"))]
    let _ = model; // Figure 2 and the frames, which use it, need the viewer feature
    let written = format!("models in {}; Table 3 and the estimates of held-out take {} in {}", models_dir.display(), u.id, out.display());
    #[cfg(feature = "viewer")]
    {
        // Figure 2 and the frames need a GPU adapter: without one, say what
        // was written and what to install, in one line, and exit 2.
        if let Err(e) = gpu {
            println!("\n{written}");
            return Err(anyhow::Error::new(e).context("no viewer, Figure 2 or frames"));
        }
        let model_path = models_dir.join(format!("{}.tfmodel", u.speaker));
        write_figure_and_frames(&out, &corpus, u, model, model_path)?;
    }
    #[cfg(feature = "viewer")]
    let written = format!("models in {}; Table 3, estimates, Figure 2 and frames of held-out take {} in {}", models_dir.display(), u.id, out.display());
    println!("\n{written}");
    Ok(ExitCode::SUCCESS)
}

/// The paper's experiment on the corpus (nets seeded by `seed`), with its
/// timing and Table 3 printed.
fn train_and_score(corpus: &Corpus, seed: u64) -> anyhow::Result<(talkface::eval::Report, Vec<talkface::model::FaceModel>)> {
    let mut params = TrainParams::default();
    params.neural.seed = seed;
    let mut features = talkface::features::FeatureConfig::default();
    features.frame_rate_hz = corpus.frame_rate_hz;
    let bars = super::model_cmd::Bars::new("train", params.neural.epochs);
    let t0 = std::time::Instant::now();
    let (report, models, warnings) = talkface::pipeline::experiment(corpus, &params, &features, HoldOut::Largest, &bars)?;
    for w in warnings {
        eprintln!("talkface: warning: {w}");
    }
    println!("trained {} speakers and scored their held-out takes in {:.1} s\n", models.len(), t0.elapsed().as_secs_f64());
    print!("{}", report.table());
    Ok((report, models))
}

/// The viewer on held-out take `u`; false when no window opened (the
/// headless outputs are written instead, so that the run still shows its results).
#[cfg(feature = "viewer")]
fn open_viewer(args: &DemoArgs, corpus: &Corpus, u: &Utterance, models: &[talkface::model::FaceModel], models_dir: &Path) -> bool {
    println!("\nopening the viewer on held-out take {} (models in {})", u.id, models_dir.display());
    let options = talkface::ui::ViewerOptions {
        corpus: Some(corpus.root.clone()),
        utterance: Some(u.id.clone()),
        models: models.iter().map(|m| models_dir.join(format!("{}.tfmodel", m.meta.speaker))).collect(),
        audio: None,
        mesh: None,
        muted: args.muted,
        window_size: None,
        hide: Default::default(),
        live_from_wav: None,
        live_device: None,
    };
    match talkface::ui::run_viewer(options) {
        Ok(()) => true,
        // No window (no adapter, a broken display).
        Err(e) => {
            eprintln!("talkface: warning: {e}; writing the headless outputs instead");
            false
        }
    }
}

/// Table 3 (text and JSON) and each estimator's estimate of take `u` as a
/// track CSV, in `out`; returns the take's speaker's model.
fn write_tables_and_estimates<'m>(
    out: &Path,
    report: &talkface::eval::Report,
    corpus: &Corpus,
    u: &Utterance,
    models: &'m [talkface::model::FaceModel],
) -> anyhow::Result<&'m talkface::model::FaceModel> {
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    talkface::io::write_bytes_atomic(&out.join("table3.txt"), report.table().as_bytes())?;
    let mut json = serde_json::to_string_pretty(&report.json())?;
    json.push('\n');
    talkface::io::write_bytes_atomic(&out.join("table3.json"), json.as_bytes())?;
    let model = models.iter().find(|m| m.meta.speaker == u.speaker).context("no model for the held-out take")?;
    let signal = corpus.load_audio(u, 0)?;
    let f = talkface::pipeline::signal_features(&signal, &model.meta.features)?;
    let inputs = nalgebra::DMatrix::from_row_slice(f.frames(), f.dims(), &f.data);
    for est in model.estimators() {
        let x = talkface::pipeline::estimate(model, &inputs, est)?;
        let path = out.join(format!("{}.{}.csv", u.id, est.name()));
        talkface::corpus::tracks::write_matrix_csv(&path, &f.times_s, &model.meta.columns, &x)?;
    }
    Ok(model)
}

/// Figure 2 of take `u` as a PNG (a warning when it cannot be drawn) and
/// the take's frames, measured | estimates, in `out/frames`.
#[cfg(feature = "viewer")]
fn write_figure_and_frames(out: &Path, corpus: &Corpus, u: &Utterance, model: &talkface::model::FaceModel, model_path: PathBuf) -> anyhow::Result<()> {
    let fig = out.join(format!("fig2_{}.png", u.id));
    let view = talkface::session::UtteranceView::from_corpus(corpus, &u.id, Some(model), HoldOut::Largest)?;
    match talkface::ui::figure_png(&view, 1600, 1000) {
        Ok(img) => {
            img.write_png(&fig)?;
            println!("Figure 2: {}", fig.display());
        }
        Err(e) => eprintln!("talkface: warning: no Figure 2 PNG: {e}"),
    }
    let frames = out.join("frames");
    super::render_cmd::run(super::render_cmd::RenderArgs {
        mesh: None,
        landmarks: None,
        model: Some(model_path),
        audio: Some(u.audio_path.clone()),
        estimator: None,
        tracks: Some(u.track_path.clone()),
        frame: None,
        time: None,
        all: true,
        layout: super::render_cmd::Layout::Side,
        size: "960x400".into(),
        deform: talkface::animate::DeformMode::Markers.into(),
        wireframe: false,
        no_mesh: false,
        no_markers: false,
        cutaway: false,
        out: frames,
        // The demo owns its folder: it replaces its own earlier frames.
        force: true,
        no_rig_file: false,
    })?;
    Ok(())
}
