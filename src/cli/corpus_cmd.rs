use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use talkface::corpus::{Corpus, HoldOut, Role};

#[derive(Debug, Args)]
pub struct CorpusArgs {
    /// Corpus folder (with corpus.toml, audio/, tracks/).
    pub dir: PathBuf,
    /// Which take of each sentence the paper's protocol holds out:
    /// largest (default), smallest, or a take number. The manifest's `split` overrides it.
    #[arg(long, default_value = "largest", value_name = "WHICH")]
    pub test_take: HoldOut,
    /// Also read every audio and track file and print durations.
    #[arg(long)]
    pub full: bool,
}

pub fn run(args: CorpusArgs) -> anyhow::Result<ExitCode> {
    let corpus = Corpus::open(&args.dir)?;
    let roles = corpus.split(args.test_take);
    println!("corpus {} ({}): {} utterances at {} Hz, units {}", corpus.name, args.dir.display(), corpus.utterances.len(), corpus.frame_rate_hz, corpus.units);
    println!(
        "split: {}",
        if corpus.has_manifest_split() { "from the manifest".to_string() } else { format!("paper's protocol, test take = {:?}", args.test_take) }
    );
    for r in &corpus.regions {
        println!("region {:<12} {}", r.name, r.members.join(", "));
    }
    for speaker in corpus.speakers() {
        let of = |role| corpus.utterances.iter().zip(&roles).filter(|(u, r)| u.speaker == speaker && **r == role).count();
        println!("speaker {speaker}: {} train, {} test", of(Role::Train), of(Role::Test));
    }
    if args.full {
        let mut total = 0.0;
        for (u, role) in corpus.utterances.iter().zip(&roles) {
            let audio = corpus.load_audio(u, 0)?;
            let track = corpus.load_track(u)?;
            let missing = track.data.iter().filter(|v| v.is_nan()).count();
            total += audio.duration_secs();
            println!(
                "  {:<24} {:<5} audio {:7.3} s @ {:>5} Hz, track {:>6} frames {:7.3}..{:7.3} s, {} sources, {} missing values",
                u.id,
                format!("{role:?}").to_lowercase(),
                audio.duration_secs(),
                audio.sample_rate_hz,
                track.frames(),
                track.times_s[0],
                track.times_s[track.frames() - 1],
                track.sources.len(),
                missing
            );
        }
        println!("total audio {total:.1} s");
    }
    Ok(ExitCode::SUCCESS)
}
