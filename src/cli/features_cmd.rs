use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use talkface::corpus::tracks;
use talkface::features::{self, FeatureConfig, FrameTimes};

const FRAMING: &str = "\
Framing convention (exact): with analysis rate fs and L = round(frame_secs * fs) samples \
(402 at 8040 Hz), the frame centred at t starts at resampled sample round(t * fs) - floor(L / 2) \
(round half away from zero) and is zero-padded past either end of the signal. Fixed-rate frames \
are at t = k / rate for k = 0, 1, ... while t < duration (duration = samples / original rate). \
Window: symmetric Hamming. LPC: autocorrelation + Levinson-Durbin, A(z) = 1 + a1 z^-1 + ... . \
LSPs: radians in (0, pi), increasing; a frame with no energy gives k*pi/(P+1).

Output: CSV `time_s,lsp1,...,lspP` (and `rms_db` with --rms), full precision.";

#[derive(Debug, Args)]
#[command(after_long_help = FRAMING)]
pub struct FeaturesArgs {
    /// PCM WAV file (8/16/24/32-bit integer or 32-bit float, any rate).
    pub audio: PathBuf,
    /// Centre frames at the `time_s` column of this tracks CSV instead of a fixed rate.
    #[arg(long, value_name = "TRACKS.csv", conflicts_with = "frame_rate_hz")]
    pub times: Option<PathBuf>,
    /// Channel of the WAV file to analyse (from 0).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub channel: usize,
    /// Output CSV (written atomically, row by row as the audio streams in).
    #[arg(long, short, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Replace the output if it exists.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub config: super::config_args::FeatureArgs,
}

pub fn run(args: FeaturesArgs) -> anyhow::Result<ExitCode> {
    super::refuse_overwrite(&args.out, args.force)?;
    let config = FeatureConfig::from(args.config.clone());
    let times = match &args.times {
        Some(path) => FrameTimes::Given(tracks::read_csv(path)?.times_s),
        None => FrameTimes::Fixed,
    };
    // The audio is read in blocks and each row written as its frame is
    // analysed: memory does not grow with the length of the recording.
    let mut summary = None;
    talkface::io::write_atomic_with::<anyhow::Error, _>(&args.out, |w| {
        write!(w, "time_s")?;
        for n in config.names() {
            write!(w, ",{n}")?;
        }
        writeln!(w)?;
        let s = features::stream_wav_features::<anyhow::Error, _>(&args.audio, args.channel, &config, &times, |t, row| {
            write!(w, "{t}")?;
            for v in row {
                write!(w, ",{v}")?;
            }
            writeln!(w)?;
            Ok(())
        })?;
        summary = Some(s);
        Ok(())
    })
    .with_context(|| format!("{}: not written", args.out.display()))?;
    let s = summary.expect("set by the writer");
    eprintln!(
        "{}: {} frames x {} features{}",
        args.out.display(),
        s.frames,
        s.names.len(),
        if s.degenerate_frames > 0 {
            format!(" ({} frames needed a fallback: silence or near-singular)", s.degenerate_frames)
        } else {
            String::new()
        }
    );
    Ok(ExitCode::SUCCESS)
}
