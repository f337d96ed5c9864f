//! `talkface demo`: the pipeline on the project's own data, as far as it has
//! landed. Today that is the acoustic front end on the built-in speech-like
//! test signal; the estimators, the synthetic talking-face corpus and the
//! viewer join it as they land (issues 3, 4 and 6).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use talkface::audio;
use talkface::features::{self, FeatureConfig, FrameTimes};

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Folder for the demo's files.
    #[arg(long, default_value = "target/demo")]
    pub out: PathBuf,
}

pub fn run(args: DemoArgs) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(&args.out)?;
    let signal = audio::speechlike(3.0, 44_100);
    let wav = args.out.join("speechlike.wav");
    audio::write_wav_i16(&wav, &signal)?;
    let config = FeatureConfig { rms: true, ..FeatureConfig::default() };
    let f = features::features_of_wav(&wav, 0, &config, &FrameTimes::Fixed)?;
    let csv = args.out.join("features.csv");
    talkface::io::write_atomic(&csv, |w| {
        use std::io::Write;
        writeln!(w, "time_s,{}", f.names.join(","))?;
        for i in 0..f.frames() {
            let row: Vec<String> = f.row(i).iter().map(|v| v.to_string()).collect();
            writeln!(w, "{},{}", f.times_s[i], row.join(","))?;
        }
        Ok(())
    })?;
    println!("talkface demo (front end only: estimators, face corpus and viewer are still to land)");
    println!("audio:    {} (3.0 s built-in speech-like test signal, 44.1 kHz)", wav.display());
    println!(
        "features: {} ({} frames at {} Hz, {} LSPs + RMS dB, analysed at {} Hz)",
        csv.display(),
        f.frames(),
        config.frame_rate_hz,
        config.lpc_order,
        config.analysis_rate_hz
    );
    println!("\n  time_s  {}", f.names.iter().map(|n| format!("{n:>8}")).collect::<String>());
    for i in (0..f.frames()).step_by(20) {
        println!("  {:6.3}  {}", f.times_s[i], f.row(i).iter().map(|v| format!("{v:8.3}")).collect::<String>());
    }
    Ok(ExitCode::SUCCESS)
}
