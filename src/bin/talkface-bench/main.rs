//! `talkface-bench`: the benchmarks that are not `cargo bench` targets —
//! the runs against the numpy/scipy reference (features, model, the whole
//! experiment), the peak-memory run of a long recording (child processes
//! of `talkface`), audio/picture sync on a real device, and the
//! validation-split study. Speed figures are printed as ratios against a
//! baseline run in the same process. Kept out of `talkface --help`; the
//! pure-Rust timings are `cargo bench` (benches/).

mod experiment;
mod long;
#[cfg(feature = "viewer")]
mod playback;
mod reference;
mod val_split;

// The product CLI, for the argument structs val-split shares with `train`.
#[path = "../../cli/mod.rs"]
#[allow(dead_code)]
mod cli;
#[path = "../../../benches/support/mod.rs"]
mod support;

use std::process::ExitCode;

use clap::parser::ValueSource;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "talkface-bench",
    version,
    about = "talkface's benchmarks against numpy, peak memory and device sync (the pure-Rust timings are `cargo bench`)",
    long_about = None,
    propagate_version = true
)]
struct BenchCli {
    #[command(subcommand)]
    what: BenchWhat,
}

#[derive(Debug, Subcommand)]
enum BenchWhat {
    /// LSP extraction from 44.1 kHz audio, resampling included, on one core, against numpy.
    Features {
        /// Seconds of test audio.
        #[arg(long, default_value_t = 60.0)]
        secs: f64,
        /// Runs of each side (the best is kept).
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        /// Analyse this WAV instead of the built-in 44.1 kHz test signal.
        #[arg(long)]
        audio: Option<std::path::PathBuf>,
        /// Skip the numpy/scipy reference.
        #[arg(long)]
        no_reference: bool,
    },
    /// Audio/picture sync: plays SECS of audio and compares the frame shown
    /// (the viewer's clock) with the audio device's position throughout.
    #[cfg(feature = "viewer")]
    Playback {
        #[arg(long, default_value_t = 60.0)]
        secs: f64,
    },
    /// Training on a paper-size corpus (3,180 frames, P = 10, K = 7) and
    /// predicting 60 s of audio, against the numpy reference.
    Model {
        /// Training frames.
        #[arg(long, default_value_t = 3180)]
        frames: usize,
        /// Epochs of the matched run (no early stopping on either side).
        #[arg(long, default_value_t = 50)]
        epochs: usize,
        /// Runs of each side (the best is kept).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Skip the numpy/scipy reference.
        #[arg(long)]
        no_reference: bool,
    },
    /// A long recording through `talkface features` and `predict` (child
    /// processes): peak memory and speed against a whole-file-in-memory baseline.
    Long {
        /// Minutes of audio.
        #[arg(long, default_value_t = 60.0)]
        minutes: f64,
        /// Keep the WAV, model and outputs in this folder.
        #[arg(long)]
        keep: Option<std::path::PathBuf>,
    },
    /// The paper's whole experiment at real size (3 speakers of ~20,000
    /// training frames at 60/s) against the numpy version on the same corpus.
    Experiment(experiment::ExperimentBenchArgs),
    /// Which validation split serves the nets best, judged on training takes
    /// only (inner cross-validation; the test takes are dropped).
    ValSplit(val_split::SplitBenchArgs),
    /// (long's baseline child: whole file in memory.)
    #[command(hide = true)]
    LongBatchChild { audio: std::path::PathBuf },
}

fn main() -> ExitCode {
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE at start-up,
    // before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    cli::init_logging();
    match run() {
        Ok(code) => code,
        Err(err) => {
            eprintln!("talkface-bench: error: {err:#}");
            ExitCode::from(2)
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    let parsed = BenchCli::command().try_get_matches().and_then(|m| BenchCli::from_arg_matches(&m).map(|c| (c, m)));
    let (mut args, matches) = match parsed {
        Ok(p) => p,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return Ok(ExitCode::from(code));
        }
    };
    // val-split puts one feature frame on each face frame (the corpus
    // rate) unless --rate is given explicitly, like `train`.
    if let (BenchWhat::ValSplit(a), Some((_, m))) = (&mut args.what, matches.subcommand()) {
        a.train.rate_given = m.try_get_raw("frame_rate_hz").is_ok() && m.value_source("frame_rate_hz") == Some(ValueSource::CommandLine);
    }
    match args.what {
        BenchWhat::Features { secs, repeat, audio, no_reference } => {
            // "On one core": the front end's frame loop would otherwise use every thread.
            let one = support::one_thread();
            one.install(|| reference::bench_features(secs, repeat, audio.as_deref(), no_reference))
        }
        BenchWhat::Model { frames, epochs, repeat, no_reference } => reference::bench_model(frames, epochs, repeat, no_reference),
        #[cfg(feature = "viewer")]
        BenchWhat::Playback { secs } => playback::bench_playback(secs),
        BenchWhat::Long { minutes, keep } => long::bench_long(minutes, keep.as_deref()),
        BenchWhat::LongBatchChild { audio } => long::batch_child(&audio),
        BenchWhat::ValSplit(args) => val_split::run(args),
        BenchWhat::Experiment(args) => experiment::run(args),
    }
}
