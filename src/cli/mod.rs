//! The `talkface` command line: each subcommand is a thin call into the core.
//! Every error is printed on one line and exits with status 2.

mod blend_table;
mod config_args;
mod corpus_cmd;
mod demo;
mod export_cmd;
mod features_cmd;
#[cfg(feature = "viewer")]
mod figure_cmd;
#[cfg(feature = "viewer")]
mod gpu_cmd;
mod inputs;
mod live_cmd;
mod mesh_cmd;
pub(crate) mod model_cmd;
#[cfg(feature = "viewer")]
mod render_blend;
#[cfg(feature = "viewer")]
mod render_cmd;
mod rig_cmd;
#[cfg(feature = "viewer")]
mod view_cmd;
mod study_cmd;
mod synth_cmd;

use std::process::ExitCode;

use clap::parser::ValueSource;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "talkface",
    version,
    about = "Speech acoustics to facial motion (Yehia, Kuratate & Vatikiotis-Bateson 1999, and beyond)",
    long_about = None,
    propagate_version = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the pipeline on the project's own built-in data (the README's run command).
    Demo(demo::DemoArgs),
    /// Compute the paper's LSP features of a WAV file and write them as CSV.
    Features(features_cmd::FeaturesArgs),
    /// Train the paper's estimators (PCA, linear map, LM nets) on a corpus, one model per speaker.
    Train(model_cmd::TrainCmd),
    /// Score estimators on held-out takes: the paper's experiment, or one model.
    Eval(model_cmd::EvalCmd),
    /// Estimate face trajectories from speech with a trained model.
    Predict(model_cmd::PredictCmd),
    /// Live input: a microphone (or a WAV at real-time pace) drives the face; prints the measured latency.
    Live(live_cmd::LiveArgs),
    /// The motion out: an animated glTF, ARKit curves, a video with sound, or C3D / TRC / NPY markers.
    Export(export_cmd::ExportArgs),
    /// Render PNG frames of the face driven by measured and estimated markers (no display needed).
    #[cfg(feature = "viewer")]
    Render(render_cmd::RenderArgs),
    /// The interactive viewer: faces, Figure 2 panels, synced audio, scrubbing.
    #[cfg(feature = "viewer")]
    View(view_cmd::ViewArgs),
    /// Draw the paper's Figure 2 of one utterance (waveform, measured and estimated trajectories, r) as a PNG.
    #[cfg(feature = "viewer")]
    Figure(figure_cmd::FigureArgs),
    /// List the GPU adapters wgpu offers here, what each can do, and the one talkface renders on.
    #[cfg(feature = "viewer")]
    Gpu(gpu_cmd::GpuArgs),
    /// Check a corpus (FORMAT.md layout) and print what it holds and its split.
    Corpus(corpus_cmd::CorpusArgs),
    /// Feature sets x estimators x context sizes under the paper's protocol: one table, JSON and a bar chart.
    Study(study_cmd::StudyArgs),
    /// Generate the synthetic talking-face corpus (a stand-in for real recordings).
    Synth(synth_cmd::SynthArgs),
    /// Make or import face meshes (glTF with morph targets).
    Mesh(mesh_cmd::MeshArgs),
    /// Where a corpus's markers land on a face: marker, site, distance to the site; --json for the full placement.
    Rig(rig_cmd::RigArgs),
}

/// Refuses to replace an existing output unless `--force` was given (checked
/// before any work, so that a long run does not end in a refusal).
pub(crate) fn refuse_overwrite(path: &std::path::Path, force: bool) -> anyhow::Result<()> {
    if !force && std::fs::symlink_metadata(path).is_ok() {
        anyhow::bail!("{}: already exists; use --force to overwrite it", path.display());
    }
    Ok(())
}

pub fn run() -> anyhow::Result<ExitCode> {
    let parsed = Cli::command().try_get_matches().and_then(|m| Cli::from_arg_matches(&m).map(|c| (c, m)));
    let (mut cli, matches) = match parsed {
        Ok(p) => p,
        Err(e) => {
            // --help and --version print and succeed; usage errors exit 2.
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return Ok(ExitCode::from(code));
        }
    };
    // train and eval put one feature frame on each face frame (the corpus
    // rate) unless --rate is given explicitly.
    if let Some((_, sub)) = matches.subcommand() {
        let given_in = |m: &clap::ArgMatches| m.try_get_raw("frame_rate_hz").is_ok() && m.value_source("frame_rate_hz") == Some(ValueSource::CommandLine);
        let given = given_in(sub);
        match &mut cli.command {
            Command::Train(a) => a.train.rate_given = given,
            Command::Eval(a) => a.train.rate_given = given,
            Command::Study(a) => a.train.rate_given = given,
            _ => {}
        }
    }
    match cli.command {
        Command::Demo(args) => demo::run(args),
        Command::Features(args) => features_cmd::run(args),
        Command::Corpus(args) => corpus_cmd::run(args),
        Command::Train(args) => model_cmd::train(args),
        Command::Eval(args) => model_cmd::eval(args),
        Command::Predict(args) => model_cmd::predict(args),
        Command::Live(args) => live_cmd::run(args),
        Command::Export(args) => export_cmd::run(args),
        #[cfg(feature = "viewer")]
        Command::Render(args) => render_cmd::run(args),
        #[cfg(feature = "viewer")]
        Command::View(args) => view_cmd::run(args),
        #[cfg(feature = "viewer")]
        Command::Figure(args) => figure_cmd::run(args),
        #[cfg(feature = "viewer")]
        Command::Gpu(args) => gpu_cmd::run(args),
        Command::Synth(args) => synth_cmd::run(args),
        Command::Study(args) => study_cmd::run(args),
        Command::Mesh(args) => mesh_cmd::run(args),
        Command::Rig(args) => rig_cmd::run(args),
    }
}

/// The `log` backend: env_logger, `RUST_LOG` as usual, default level warn,
/// so that the warnings of wgpu, eframe and rfd reach the terminal. winit's
/// X11 warnings about a virtual display (Xvfb: "XRandR reported that the
/// display's 0mm in size", "error setting XSETTINGS") are only shown from
/// `RUST_LOG=winit=warn` on: they say nothing about talkface. eframe's
/// "Exiting because of error" is off too: `view` prints that error itself.
/// rfd's warnings and errors also go to the viewer, which shows them
/// (`talkface::ui::notices`): a failed file dialog is otherwise silent.
/// No timestamps: env_logger is built without its `humantime` feature
/// (and so without jiff, 9 s of CI's compile).
pub fn init_logging() {
    let env = env_logger::Env::default().default_filter_or("warn,winit::platform_impl::linux::x11=error,eframe::native::run=off");
    let logger = env_logger::Builder::from_env(env).format_target(true).build();
    let max = logger.filter().max(log::LevelFilter::Warn);
    if log::set_boxed_logger(Box::new(Tee(logger))).is_ok() {
        log::set_max_level(max);
    }
}

/// env_logger, plus the records the viewer shows.
struct Tee(env_logger::Logger);

impl log::Log for Tee {
    fn enabled(&self, metadata: &log::Metadata<'_>) -> bool {
        self.0.enabled(metadata) || metadata.level() <= log::Level::Warn
    }

    fn log(&self, record: &log::Record<'_>) {
        if self.0.matches(record) {
            self.0.log(record);
        }
        #[cfg(feature = "viewer")]
        if record.level() <= log::Level::Warn && talkface::session::notices::wanted(record.target()) {
            talkface::session::notices::record(record.target(), record.args().to_string());
        }
    }

    fn flush(&self) {
        self.0.flush();
    }
}

/// `--size WIDTHxHEIGHT` in pixels (or points), each side `min_side..=8192`:
/// render and rig take 16, a figure 64, the viewer's window 200.
pub(crate) fn parse_size(s: &str, min_side: u32) -> anyhow::Result<(u32, u32)> {
    use anyhow::Context;
    let (w, h) = s.split_once(['x', 'X']).with_context(|| format!("--size `{s}`: expected WIDTHxHEIGHT, e.g. 1280x800"))?;
    let w: u32 = w.trim().parse().with_context(|| format!("--size `{s}`: bad width"))?;
    let h: u32 = h.trim().parse().with_context(|| format!("--size `{s}`: bad height"))?;
    if !(min_side..=8192).contains(&w) || !(min_side..=8192).contains(&h) {
        anyhow::bail!("--size `{s}`: each side must be {min_side}..=8192");
    }
    Ok((w, h))
}
