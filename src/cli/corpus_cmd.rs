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
    /// Also read every audio and track file: durations, missing values and
    /// implausible jumps.
    #[arg(long)]
    pub full: bool,
    /// A jump: a frame-to-frame change more than this many robust s.d. of
    /// the column's changes from their median ...
    #[arg(long, default_value_t = talkface::corpus::tracks::JUMP_Z, value_name = "Z")]
    pub jump_z: f64,
    /// ... and larger than this fraction of the column's 5-95% range.
    #[arg(long, default_value_t = talkface::corpus::tracks::JUMP_RANGE_FRACTION, value_name = "FRACTION")]
    pub jump_range: f64,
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
    if !corpus.missing_values.is_empty() {
        println!("missing_value: {:?} read as missing", corpus.missing_values);
    }
    let labelled = corpus.utterances.iter().filter(|u| u.labels_path.is_some()).count();
    if labelled > 0 {
        println!("labels: {labelled} of {} utterances have a TextGrid (labels/)", corpus.utterances.len());
    }
    if args.full {
        let mut total = 0.0;
        let mut jumps_total = 0;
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
            if let Some(grid) = corpus.load_labels(u)? {
                println!("    labels: {}", tier_summary(&grid));
            }
            let jumps = track.jumps(args.jump_z, args.jump_range);
            for j in jumps.iter().take(10) {
                println!(
                    "    jump: {}, column `{}` at t = {:.3} s: {:+.4} {} in one frame ({:.0} robust s.d.)",
                    track.path.display(),
                    j.column,
                    j.time_s,
                    j.delta,
                    corpus.units,
                    j.z.min(1e9)
                );
            }
            if jumps.len() > 10 {
                println!("    ... and {} more jumps in {}", jumps.len() - 10, track.path.display());
            }
            jumps_total += jumps.len();
        }
        println!("total audio {total:.1} s; {jumps_total} implausible jumps (--jump-z {}, --jump-range {})", args.jump_z, args.jump_range);
    }
    Ok(ExitCode::SUCCESS)
}

/// "tier words: 8 intervals, tier phones: 33 intervals".
fn tier_summary(grid: &talkface::corpus::textgrid::TextGrid) -> String {
    let unit = |t: &talkface::corpus::textgrid::Tier| if t.kind() == "IntervalTier" { "intervals" } else { "points" };
    let tiers: Vec<String> = grid.tiers.iter().map(|t| format!("tier {}: {} {}", t.name, t.len(), unit(t))).collect();
    if tiers.is_empty() { "no tiers".into() } else { tiers.join(", ") }
}
