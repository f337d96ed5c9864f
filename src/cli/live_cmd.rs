//! `talkface live`: speech in (a microphone, or a WAV at real-time pace),
//! face frames out, the latency measured (src/live).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context;
use clap::{Args, ValueEnum};
use talkface::live::{self, FramePipeline, InputSource, LatencyMode, Pace, Session, WavSource};
use talkface::model::{Estimator, FaceModel};
use talkface::smooth::SmoothMode;

#[derive(Debug, Args)]
pub struct LiveArgs {
    /// Model file (from `talkface train`).
    #[arg(long, required_unless_present = "list_devices")]
    pub model: Option<PathBuf>,
    /// Play this WAV through the live path at real-time pace instead of a device.
    #[arg(long, value_name = "WAV")]
    pub from_wav: Option<PathBuf>,
    /// With --from-wav: as fast as the pipeline goes, not at real-time pace
    /// (the latency figures then mean nothing).
    #[arg(long, requires = "from_wav")]
    pub fast: bool,
    /// No window: print the latency figures at the end. Without it the
    /// viewer opens on its Live panel (Start begins the session).
    #[arg(long)]
    pub headless: bool,
    /// The face the window shows (.glb/.gltf); default: the built-in face.
    #[arg(long, value_name = "FILE", conflicts_with = "headless")]
    pub mesh: Option<PathBuf>,
    /// Save the session as a corpus folder: DIR/audio/live.wav, DIR/tracks/live.csv (the estimates), DIR/corpus.toml.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Replace a recording that exists.
    #[arg(long)]
    pub force: bool,
    /// neural, linear, ridge, mlp or tcn (one the model holds).
    #[arg(long, default_value = "neural", value_name = "NAME")]
    pub estimator: String,
    /// Input channel (from 0).
    #[arg(long, default_value_t = 0)]
    pub channel: usize,
    /// quality: context estimators wait for their k frames of look-ahead
    /// (the offline estimates); low: no look-ahead (future frames taken
    /// equal to the current one).
    #[arg(long, value_enum, default_value_t = LatencyArg::Quality)]
    pub latency: LatencyArg,
    /// Smoothing at the model's cut-off: causal Butterworth, or none.
    #[arg(long, value_enum, default_value_t = LiveSmooth::Causal)]
    pub smooth: LiveSmooth,
    /// Input device by name (see --list-devices); default: the default input device.
    #[arg(long, value_name = "NAME", conflicts_with = "from_wav")]
    pub input_device: Option<String>,
    /// List the input devices and exit.
    #[arg(long)]
    pub list_devices: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LatencyArg {
    Quality,
    Low,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LiveSmooth {
    Causal,
    None,
}

pub fn run(args: LiveArgs) -> anyhow::Result<ExitCode> {
    if args.list_devices {
        return list_devices();
    }
    if !args.headless {
        return window(&args);
    }
    let model_path = args.model.clone().expect("clap requires --model");
    let model = Arc::new(FaceModel::load(&model_path)?);
    let estimator = Estimator::parse(&args.estimator).map_err(|e| anyhow::anyhow!("--estimator: {e}"))?;
    if let Some(dir) = &args.record {
        super::refuse_overwrite(&dir.join("corpus.toml"), args.force)?;
    }
    let source = open_source(&args)?;
    let format = source.format();
    let latency = if args.latency == LatencyArg::Low { LatencyMode::Low } else { LatencyMode::Quality };
    let smooth = if args.smooth == LiveSmooth::Causal { SmoothMode::Causal } else { SmoothMode::None };
    let pipeline = FramePipeline::new(model.clone(), estimator, latency, smooth, format.sample_rate_hz)
        .with_context(|| format!("{}", model_path.display()))?;
    let look = pipeline.look_ahead_frames();
    let est_look = pipeline.estimator_look_ahead_frames();
    let mut session = Session::start(source, pipeline, args.channel, args.record.is_some())?;
    println!(
        "live: {} ({} Hz, {} channel(s), channel {}) -> {}; look-ahead {look} frame(s) (the estimator's: {est_look}); algorithmic latency {:.1} ms = half frame {:.1} + look-ahead {:.1} + smoother {:.1}",
        session.name(),
        format.sample_rate_hz,
        format.channels,
        args.channel,
        estimator.name(),
        session.report().algorithmic_secs() * 1e3,
        session.report().half_frame_secs * 1e3,
        session.report().look_ahead_secs * 1e3,
        session.report().smoother_delay_secs * 1e3,
    );
    let mut faces = Vec::new();
    let report = session.run_to_end(|out| {
        faces.extend(out.faces.iter().cloned());
        Ok(())
    })?;
    if let Some(dir) = &args.record {
        let audio = session.kept_audio.take().unwrap_or_default();
        let smoothing = match (smooth, model.params.smoothing.cutoff_hz) {
            (SmoothMode::Causal, Some(hz)) => format!("causal Butterworth {hz} Hz order {}", model.params.smoothing.order),
            _ => "none".into(),
        };
        let info = live::record::RecordInfo { id: "live", model_path: &model_path, estimator, smoothing, source: session.name().to_string() };
        let manifest = live::record::write_recording(dir, &info, &model, format.sample_rate_hz, &audio, &faces, args.force)?;
        println!("recorded: {} ({} frames)", manifest.display(), faces.len());
    }
    if let Some(why) = &report.failed {
        anyhow::bail!("{}: {why} after {} frames", session.name(), report.frames());
    }
    println!("{} frames; overruns {} ({} samples dropped)", report.frames(), report.overruns, report.dropped_samples);
    println!("{}", report.latency_line());
    Ok(ExitCode::SUCCESS)
}

fn open_source(args: &LiveArgs) -> anyhow::Result<Box<dyn InputSource>> {
    if let Some(wav) = &args.from_wav {
        let pace = if args.fast { Pace::Fast } else { Pace::RealTime };
        return Ok(Box::new(WavSource::open(wav, pace)?));
    }
    #[cfg(feature = "playback")]
    {
        Ok(Box::new(live::device::DeviceSource::open(args.input_device.as_deref())?))
    }
    #[cfg(not(feature = "playback"))]
    anyhow::bail!("built without audio devices (feature `playback`): use --from-wav FILE")
}

fn list_devices() -> anyhow::Result<ExitCode> {
    #[cfg(feature = "playback")]
    {
        let names = live::device::list_input_devices()?;
        if names.is_empty() {
            println!("no input devices");
        }
        for (key, label) in names {
            println!("{key}\t{label}");
        }
        Ok(ExitCode::SUCCESS)
    }
    #[cfg(not(feature = "playback"))]
    anyhow::bail!("built without audio devices (feature `playback`)")
}

/// `talkface live` with a window: the viewer on its Live panel, the model
/// loaded, the WAV or the device picked.
#[cfg(feature = "viewer")]
fn window(args: &LiveArgs) -> anyhow::Result<ExitCode> {
    let model = args.model.clone().expect("clap requires --model");
    let options = talkface::ui::ViewerOptions {
        models: vec![model],
        mesh: args.mesh.clone(),
        live_from_wav: args.from_wav.clone(),
        live_device: Some(args.input_device.clone().unwrap_or_default()),
        ..Default::default()
    };
    talkface::ui::run_viewer(options).map_err(anyhow::Error::msg)?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(feature = "viewer"))]
fn window(_: &LiveArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("built without the viewer: run `talkface live --headless`")
}
