//! `talkface synth`: writes the synthetic talking-face corpus (a stand-in for
//! real recordings).
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;

use talkface::synth::{self, SynthParams};

const AFTER: &str = "\
The corpus is SYNTHETIC: a formant synthesizer and a 12-marker face model driven by the same \
articulators (jaw, lips, tongue, velum), written in FORMAT.md's layout (corpus.toml, \
audio/<id>.wav at 16 kHz 16-bit, tracks/<id>.csv at 60 Hz in mm, SOURCE.md). The same arguments \
write the same bytes. Ids are spk<N>_s<NN>_t<K>; the paper's protocol holds out the largest take.";

#[derive(Debug, Args)]
#[command(after_long_help = AFTER)]
pub struct SynthArgs {
    /// Output folder (created; must be empty unless --force).
    #[arg(long, short, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of speakers (1..=16; four are designed, more are drawn from the seed).
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub speakers: usize,
    /// Number of sentences (1..=14).
    #[arg(long, default_value_t = 8, value_name = "N")]
    pub sentences: usize,
    /// Takes per sentence and speaker (1..=20).
    #[arg(long, default_value_t = 5, value_name = "N")]
    pub takes: usize,
    /// Random seed: the corpus is a function of the arguments.
    #[arg(long, default_value_t = 1, value_name = "S")]
    pub seed: u64,
    /// Speech-to-background-noise ratio in dB.
    #[arg(long, default_value_t = 35.0, value_name = "DB")]
    pub snr_db: f64,
    /// S.d. of the marker measurement noise in mm.
    #[arg(long, default_value_t = 0.15, value_name = "MM")]
    pub marker_noise_mm: f64,
    /// Amplitude of the residual head rotation in degrees (0 = none).
    #[arg(long, default_value_t = 0.2, value_name = "DEG")]
    pub head_motion_deg: f64,
    /// Write into a non-empty folder, replacing files of the same names.
    #[arg(long)]
    pub force: bool,
}

impl SynthArgs {
    fn params(&self) -> SynthParams {
        SynthParams {
            speakers: self.speakers,
            sentences: self.sentences,
            takes: self.takes,
            seed: self.seed,
            snr_db: self.snr_db,
            marker_noise_mm: self.marker_noise_mm,
            head_motion_deg: self.head_motion_deg,
            ..SynthParams::default()
        }
    }
}

pub fn run(args: SynthArgs) -> anyhow::Result<ExitCode> {
    let params = args.params();
    params.validate()?;
    let t0 = Instant::now();
    let corpus = synth::generate(&params)?;
    let gen_secs = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let summary = synth::write_corpus(&corpus, &args.out, args.force)?;
    let write_secs = t1.elapsed().as_secs_f64();
    println!(
        "{}: synthetic corpus (a stand-in for real recordings): {} speakers x {} sentences x {} takes = {} utterances, {:.1} s of audio",
        args.out.display(),
        params.speakers,
        params.sentences,
        params.takes,
        corpus.utterances.len(),
        corpus.duration_secs()
    );
    println!(
        "wrote {} files ({:.1} MB) in {:.2} s (generation {:.2} s); check it with `talkface corpus {} --full`",
        summary.files,
        summary.bytes as f64 / 1e6,
        write_secs,
        gen_secs,
        args.out.display()
    );
    if params.takes == 1 {
        println!("note: with one take per sentence the paper's protocol has no take to hold out: every utterance trains");
    }
    Ok(ExitCode::SUCCESS)
}
