//! `talkface figure`: the paper's Figure 2 of one utterance (waveform,
//! measured and estimated trajectories with their r) as a PNG, drawn with
//! the viewer's panel, offscreen (no display needed).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::Args;

use talkface::corpus::{Corpus, HoldOut};
use talkface::model::FaceModel;
use talkface::session::figure::default_columns;
use talkface::ui::figure::{figure2_image, Figure2Settings};
use talkface::session::UtteranceView;

#[derive(Debug, Args)]
pub struct FigureArgs {
    /// Corpus folder (corpus.toml, audio/, tracks/).
    #[arg(long)]
    pub corpus: PathBuf,
    /// Utterance id (the file stem of its audio and tracks).
    #[arg(long)]
    pub utterance: String,
    /// Trained model, or a folder of <speaker>.tfmodel files (as `train` writes for several speakers).
    #[arg(long)]
    pub model: PathBuf,
    /// Trajectories to plot, comma-separated column names (default: one per region).
    #[arg(long, value_delimiter = ',', value_name = "COLUMNS")]
    pub columns: Vec<String>,
    /// Time range START:END in seconds (default: the whole utterance).
    #[arg(long, value_name = "START:END")]
    pub range: Option<String>,
    /// Image size WIDTHxHEIGHT (pixels).
    #[arg(long, default_value = "1600x1000")]
    pub size: String,
    /// Pixels per point: the size of text and lines.
    #[arg(long, default_value_t = 1.5)]
    pub scale: f32,
    /// Which take of each sentence is held out (for the title): largest (default), smallest or a take number.
    #[arg(long, default_value = "largest", value_name = "WHICH")]
    pub test_take: HoldOut,
    /// Output PNG (written atomically).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Replace outputs that exist.
    #[arg(long)]
    pub force: bool,
}

fn parse_range(s: &str) -> anyhow::Result<[f64; 2]> {
    let (a, b) = s.split_once(':').with_context(|| format!("--range `{s}`: expected START:END in seconds"))?;
    let a: f64 = a.trim().parse().with_context(|| format!("--range `{s}`: bad start"))?;
    let b: f64 = b.trim().parse().with_context(|| format!("--range `{s}`: bad end"))?;
    if !(a.is_finite() && b.is_finite() && b > a && a >= 0.0) {
        bail!("--range `{s}`: needs 0 <= START < END");
    }
    Ok([a, b])
}

/// The model file for `speaker`: `path` itself, or `path/<speaker>.tfmodel`.
fn model_path(path: &Path, speaker: &str) -> anyhow::Result<PathBuf> {
    if path.is_dir() {
        let p = path.join(format!("{speaker}.tfmodel"));
        if !p.is_file() {
            bail!("{}: no model for speaker `{speaker}` in this folder", p.display());
        }
        Ok(p)
    } else {
        Ok(path.to_owned())
    }
}

pub fn run(args: FigureArgs) -> anyhow::Result<ExitCode> {
    super::refuse_overwrite(&args.out, args.force)?;
    let (width, height) = super::parse_size(&args.size, 64)?;
    if !(args.scale.is_finite() && (0.25..=8.0).contains(&args.scale)) {
        bail!("--scale {}: must be in 0.25..=8", args.scale);
    }
    let range = args.range.as_deref().map(parse_range).transpose()?;
    let corpus = Corpus::open(&args.corpus)?;
    let speaker = corpus
        .utterances
        .iter()
        .find(|u| u.id == args.utterance)
        .map(|u| u.speaker.clone())
        .with_context(|| format!("{}: no utterance `{}`", corpus.manifest_path.display(), args.utterance))?;
    let model_file = model_path(&args.model, &speaker)?;
    let model = FaceModel::load(&model_file)?;
    if model.meta.speaker != speaker {
        eprintln!(
            "talkface: note: {} was trained on speaker `{}`, the utterance is speaker `{speaker}`'s",
            model_file.display(),
            model.meta.speaker
        );
    }
    let view = UtteranceView::from_corpus(&corpus, &args.utterance, Some(&model), args.test_take)?;
    for c in &args.columns {
        if view.column(c).is_none() {
            bail!("--columns: {} has no column `{c}` (it has: {})", model_file.display(), view.columns.join(", "));
        }
    }
    if let Some([a, _]) = range {
        if a >= view.duration_secs() {
            bail!("--range: starts at {a} s, after the end of the utterance ({:.3} s)", view.duration_secs());
        }
    }
    let settings = Figure2Settings { columns: args.columns.clone(), view_s: range, show_waveform: true };
    let start = std::time::Instant::now();
    let gpu = talkface::render::GpuContext::new_headless()?;
    let opened = start.elapsed();
    let image = figure2_image(&gpu, &view, &settings, width, height, args.scale)?;
    let drawn = start.elapsed() - opened;
    image.write_png(&args.out)?;
    let shown: Vec<String> = if args.columns.is_empty() {
        default_columns(&view).into_iter().map(|c| view.columns[c].clone()).collect()
    } else {
        args.columns.clone()
    };
    println!(
        "{}: Figure 2 of {} ({width}x{height}; {}) drawn in {:.2} s on {} (device opened in {:.2} s)",
        args.out.display(),
        view.id,
        shown.join(", "),
        drawn.as_secs_f64(),
        gpu.adapter_name(),
        opened.as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
