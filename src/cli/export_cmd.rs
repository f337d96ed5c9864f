//! `talkface export`: a model's estimates (or measured tracks) as an
//! animated glTF, ARKit curves, marker files or a video with its sound.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Args;
use nalgebra::DMatrix;

use talkface::animate::DeformMode;
use talkface::animate::rig::RigOptions;
use talkface::corpus::{Corpus, Track};
use talkface::export::{Motion, job};
use talkface::features::FrameTimes;
use talkface::mesh::CpuMesh;
use talkface::mesh::io::landmarks::Landmarks;
use talkface::model::{Estimator, FaceModel};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// The face with its motion as a glTF 2.0 animation (morph targets + weights).
    Glb,
    /// ARKit blendshape curves in Live Link Face's CSV layout.
    ArkitCsv,
    /// ARKit blendshape curves as Audio2Face's JSON (one weight array per frame).
    ArkitJson,
    /// A video (H.264 + AAC) of the render layout with the speech.
    Mp4,
    /// Markers as C3D (float), for mocap tools.
    C3d,
    /// Markers as OpenSim's TRC.
    Trc,
    /// Markers as a frames x 3N float32 NPY, column names in NAME.json beside it.
    Npy,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Trained model (from `talkface train`): with --audio, exports its estimates.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Speech to drive the face with (needs --model).
    #[arg(long)]
    pub audio: Option<PathBuf>,
    /// Measured tracks (FORMAT.md CSV or C3D) to export instead of estimates
    /// (mp4: with --audio too, measured | estimate side by side).
    #[arg(long)]
    pub tracks: Option<PathBuf>,
    /// The model's estimator to export (one the model holds).
    #[arg(long, value_name = "NAME", default_value = "neural")]
    pub estimator: String,
    /// Face mesh (.glb/.gltf) for glb, arkit-* and mp4; default: the built-in face.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Marker sites on the mesh; default: <mesh>.landmarks.toml or landmarks.toml beside it.
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// How markers move the mesh (glb): markers exports motion modes as
    /// morph targets, morph the NNLS weights of the mesh's own targets.
    #[arg(long, value_enum, default_value_t = DeformMode::default().into())]
    pub deform: super::config_args::DeformArg,
    #[arg(long, value_enum)]
    pub format: Format,
    /// Output file.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Replace outputs that exist.
    #[arg(long)]
    pub force: bool,
    /// Ignore the corpus's rig file (<corpus>/rig/<mesh stem>.toml): the automatic placement.
    #[arg(long)]
    pub no_rig_file: bool,
    /// Video size WIDTHxHEIGHT (mp4).
    #[arg(long, default_value = "1280x720")]
    pub size: String,
}

/// The motion to export and what it came from.
struct Source {
    motion: Motion,
    model: Option<FaceModel>,
    /// The estimator's smoothed PCA coefficients (frames × K) when the
    /// motion is a model's estimate.
    estimate: bool,
    corpus: Option<Corpus>,
}

pub fn run(args: ExportArgs) -> anyhow::Result<ExitCode> {
    check_args(&args)?;
    if args.format == Format::Mp4 {
        return mp4(&args);
    }
    super::refuse_overwrite(&args.out, args.force)?;
    if args.format == Format::Npy {
        super::refuse_overwrite(&args.out.with_extension("json"), args.force)?;
    }
    let src = load_source(&args)?;
    let m = &src.motion;
    let format = match args.format {
        Format::Glb => job::Format::Glb,
        Format::ArkitCsv => job::Format::ArkitCsv,
        Format::ArkitJson => job::Format::ArkitJson,
        Format::C3d => job::Format::C3d,
        Format::Trc => job::Format::Trc,
        Format::Npy => job::Format::Npy,
        Format::Mp4 => unreachable!("handled above"),
    };
    let face = if format.needs_face() { Some(face(&args, &src)?) } else { None };
    let model = src.model.as_ref().filter(|_| src.estimate);
    let request = job::Request { motion: m, model, deform: args.deform.into(), progress: &|_, _| {} };
    for note in job::write(&request, face.as_ref(), format, &args.out)? {
        eprintln!("talkface: {note}");
    }
    println!("{}: {} frames at {} frames/s ({})", args.out.display(), m.frames(), m.frame_rate_hz, m.source);
    Ok(ExitCode::SUCCESS)
}

fn check_args(args: &ExportArgs) -> anyhow::Result<()> {
    if args.audio.is_none() && args.tracks.is_none() {
        bail!("nothing to export: give --audio (with --model) or --tracks");
    }
    if args.audio.is_some() && args.model.is_none() {
        bail!("--audio needs --model (the estimates come from a trained model)");
    }
    if args.audio.is_some() && args.tracks.is_some() && args.format != Format::Mp4 {
        bail!("--audio and --tracks: give one (both only with --format mp4, which shows measured | estimate side by side)");
    }
    Ok(())
}

/// The motion: the model's estimate of --audio (smoothed as `predict`
/// does), or the measured --tracks.
fn load_source(args: &ExportArgs) -> anyhow::Result<Source> {
    let model = args.model.as_deref().map(FaceModel::load).transpose()?;
    if let (Some(audio), Some(m)) = (&args.audio, &model) {
        let est = estimator(m, &args.estimator)?;
        let f = talkface::features::features_of_wav(audio, 0, &m.meta.features, &FrameTimes::Fixed)?;
        let inputs = DMatrix::from_row_slice(f.frames(), f.dims(), &f.data);
        let x = talkface::pipeline::estimate(m, &inputs, est).with_context(|| format!("{}", audio.display()))?;
        let data = (0..x.nrows()).flat_map(|r| x.row(r).iter().copied().collect::<Vec<_>>()).collect();
        let motion = Motion {
            columns: m.meta.columns.clone(),
            units: m.meta.units.clone(),
            frame_rate_hz: m.meta.features.frame_rate_hz,
            times_s: f.times_s.clone(),
            data,
            source: format!("{} estimate of {} by {}", est.name(), audio.display(), args.model.as_deref().unwrap_or(Path::new("")).display()),
        };
        motion.check()?;
        return Ok(Source { motion, model, estimate: true, corpus: None });
    }
    let path = args.tracks.as_deref().expect("check_args");
    let track = super::inputs::load_tracks(path)?;
    let corpus = super::inputs::corpus_of_tracks(path);
    let units = corpus.as_ref().map(|c| c.units.clone()).or_else(|| model.as_ref().map(|m| m.meta.units.clone())).unwrap_or_else(|| "mm".into());
    let motion = Motion {
        columns: track.columns.clone(),
        units,
        frame_rate_hz: frame_rate_of(&track, corpus.as_ref())?,
        times_s: track.times_s.clone(),
        data: track.data.clone(),
        source: format!("measured {}", path.display()),
    };
    motion.check()?;
    Ok(Source { motion, model, estimate: false, corpus })
}

fn estimator(m: &FaceModel, name: &str) -> anyhow::Result<Estimator> {
    let est = Estimator::parse(name).map_err(|_| anyhow::anyhow!("--estimator {name}: not an estimator (the model holds: {})", Estimator::names(&m.estimators())))?;
    if !m.estimators().contains(&est) {
        bail!("--estimator {name}: the model holds no such estimator (it has: {})", Estimator::names(&m.estimators()));
    }
    Ok(est)
}

/// The corpus's frame rate, else the tracks' median frame step.
fn frame_rate_of(track: &Track, corpus: Option<&Corpus>) -> anyhow::Result<f64> {
    if let Some(hz) = corpus.map(|c| c.frame_rate_hz).filter(|hz| hz.is_finite() && *hz > 0.0) {
        return Ok(hz);
    }
    let mut steps: Vec<f64> = track.times_s.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    match steps.get(steps.len() / 2) {
        Some(&dt) if dt > 0.0 => Ok(1.0 / dt),
        _ => bail!("{}: cannot tell its frame rate (fewer than two increasing frame times)", track.path.display()),
    }
}

fn load_face(args: &ExportArgs) -> anyhow::Result<(CpuMesh, Option<Landmarks>, String)> {
    super::inputs::load_face(args.mesh.as_deref(), args.landmarks.as_deref())
}

/// The face for glb and arkit-*: --mesh (or the built-in face), placed as
/// `render` places markers (the corpus's orientation, `[markers]`, rig file).
fn face(args: &ExportArgs, src: &Source) -> anyhow::Result<job::Face> {
    let (mesh, landmarks, name) = load_face(args)?;
    let rig_options = src.corpus.as_ref().map(RigOptions::for_corpus).unwrap_or_default().with_rig_file(&mesh, &name, !args.no_rig_file)?;
    let blendshapes = src.corpus.as_ref().map(|c| c.blendshapes.clone()).unwrap_or_default();
    Ok(job::Face { mesh, landmarks, name, rig_options, blendshapes })
}

#[cfg(feature = "viewer")]
fn mp4(args: &ExportArgs) -> anyhow::Result<ExitCode> {
    if args.out.extension().is_none_or(|e| !e.eq_ignore_ascii_case("mp4")) {
        bail!("{}: --format mp4 writes an .mp4 file; name the output NAME.mp4", args.out.display());
    }
    let render = super::render_cmd::RenderArgs {
        mesh: args.mesh.clone(),
        landmarks: args.landmarks.clone(),
        model: args.model.clone(),
        audio: args.audio.clone(),
        estimator: args.audio.as_ref().map(|_| args.estimator.clone()),
        tracks: args.tracks.clone(),
        frame: None,
        time: None,
        all: true,
        layout: super::render_cmd::Layout::Side,
        size: args.size.clone(),
        deform: args.deform,
        wireframe: false,
        no_mesh: false,
        no_markers: false,
        cutaway: false,
        out: args.out.clone(),
        force: args.force,
        no_rig_file: args.no_rig_file,
    };
    super::render_cmd::run(render)
}

#[cfg(not(feature = "viewer"))]
fn mp4(_: &ExportArgs) -> anyhow::Result<ExitCode> {
    bail!("--format mp4 needs the renderer: build talkface with its default features (`viewer`)");
}
