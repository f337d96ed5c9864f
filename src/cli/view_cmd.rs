//! `talkface view`: the interactive viewer.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// Corpus folder to browse.
    #[arg(long)]
    pub corpus: Option<PathBuf>,
    /// Utterance to show first (default: the first held-out take).
    #[arg(long, requires = "corpus")]
    pub utterance: Option<String>,
    /// Trained model(s): one per speaker is fine; a folder loads every *.tfmodel in it.
    #[arg(long)]
    pub model: Vec<PathBuf>,
    /// Speech to drive the face with (needs --model).
    #[arg(long, conflicts_with = "corpus")]
    pub audio: Option<PathBuf>,
    /// Face mesh (.glb/.gltf); default: the built-in face.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Do not open an audio device.
    #[arg(long)]
    pub muted: bool,
    /// Window size in points, WIDTHxHEIGHT (default 1440x900).
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// Show the Live panel with this WAV as its source, played at real-time
    /// pace through the live pipeline (needs --model); Start begins it.
    #[arg(long, value_name = "WAV")]
    pub live_from_wav: Option<PathBuf>,
    /// Leave panels out of this run: any of faces, plots, table, browser.
    #[arg(long, value_name = "LIST", default_value = "")]
    pub hide: String,
}

/// Expands folders into the model files they hold.
pub fn model_files(paths: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|e| e == "tfmodel"))
                .collect();
            found.sort();
            if found.is_empty() {
                anyhow::bail!("{}: no *.tfmodel files in this folder", p.display());
            }
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

pub fn run(args: ViewArgs) -> anyhow::Result<ExitCode> {
    if args.audio.is_some() && args.model.is_empty() {
        anyhow::bail!("--audio needs --model (the estimates come from a trained model)");
    }
    let options = talkface::ui::ViewerOptions {
        corpus: args.corpus,
        utterance: args.utterance,
        models: model_files(&args.model)?,
        audio: args.audio,
        mesh: args.mesh,
        muted: args.muted,
        window_size: args.size.as_deref().map(|s| super::parse_size(s, 200).map(|(w, h)| [w as f32, h as f32])).transpose()?,
        hide: talkface::ui::Hidden::parse(&args.hide).map_err(anyhow::Error::msg)?,
        live_from_wav: args.live_from_wav,
        live_device: None,
    };
    talkface::ui::run_viewer(options).map_err(anyhow::Error::msg)?;
    Ok(ExitCode::SUCCESS)
}
