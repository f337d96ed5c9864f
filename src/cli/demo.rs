//! `talkface demo`: the whole pipeline on the project's own data, with no
//! download: the synthetic talking-face corpus (generated, or reused from
//! the cache when it is the same), the paper's experiment (train per
//! speaker, score the held-out takes, Table 3), and the estimates of one
//! held-out take written as tracks.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use talkface::corpus::{Corpus, HoldOut, Role};
use talkface::model::{Estimator, TrainParams};
use talkface::synth::{self, SynthParams};

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Folder for the demo corpus, models and outputs (default: the user's
    /// cache folder, `$XDG_CACHE_HOME/talkface/demo` or `~/.cache/talkface/demo`).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Seed of the synthetic corpus and of the nets.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// The default demo folder.
pub fn default_dir() -> PathBuf {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("talkface").join("demo")
}

/// Generates the demo corpus into `dir/corpus`, or reuses it when its
/// manifest is the one these parameters make.
pub fn demo_corpus(dir: &std::path::Path, seed: u64) -> anyhow::Result<(Corpus, bool)> {
    let corpus_dir = dir.join("corpus");
    let params = SynthParams { seed, ..SynthParams::default() };
    let generated = synth::generate(&params)?;
    let cached = std::fs::read_to_string(corpus_dir.join("corpus.toml")).is_ok_and(|t| t == generated.manifest_toml())
        && Corpus::open(&corpus_dir).is_ok();
    if !cached {
        std::fs::create_dir_all(&corpus_dir).with_context(|| format!("{}: cannot create", corpus_dir.display()))?;
        synth::write_corpus(&generated, &corpus_dir, true)?;
    }
    Ok((Corpus::open(&corpus_dir)?, cached))
}

pub fn run(args: DemoArgs) -> anyhow::Result<ExitCode> {
    let dir = args.dir.clone().unwrap_or_else(default_dir);
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create the demo folder", dir.display()))?;
    let (corpus, cached) = demo_corpus(&dir, args.seed)?;
    println!(
        "talkface demo: {} the synthetic corpus (a stand-in for real recordings) in {}",
        if cached { "reusing" } else { "generated" },
        corpus.root.display()
    );
    let mut params = TrainParams::default();
    params.neural.seed = args.seed;
    let mut features = talkface::features::FeatureConfig::default();
    features.frame_rate_hz = corpus.frame_rate_hz;
    let bars = super::model_cmd::Bars::new("train", params.neural.epochs);
    let t0 = std::time::Instant::now();
    let (report, models, warnings) = talkface::pipeline::experiment(&corpus, &params, &features, HoldOut::Largest, &bars)?;
    for w in warnings {
        eprintln!("talkface: warning: {w}");
    }
    println!("trained {} speakers and scored their held-out takes in {:.1} s\n", models.len(), t0.elapsed().as_secs_f64());
    print!("{}", report.table());
    let models_dir = dir.join("models");
    std::fs::create_dir_all(&models_dir)?;
    for m in &models {
        m.save(&models_dir.join(format!("{}.tfmodel", m.speaker)))?;
    }
    // Estimates for the first held-out take.
    let roles = corpus.split(HoldOut::Largest);
    let (u, _) = corpus.utterances.iter().zip(&roles).find(|(_, r)| **r == Role::Test).context("no held-out take")?;
    let model = models.iter().find(|m| m.speaker == u.speaker).context("no model for the held-out take")?;
    let signal = corpus.load_audio(u, 0)?;
    let f = talkface::pipeline::signal_features(&signal, &model.features)?;
    let inputs = nalgebra::DMatrix::from_row_slice(f.frames(), f.dims(), &f.data);
    for est in Estimator::ALL {
        let x = talkface::pipeline::estimate(model, &inputs, est)?;
        let data: Vec<f64> = (0..x.nrows()).flat_map(|r| x.row(r).iter().copied().collect::<Vec<_>>()).collect();
        let path = dir.join(format!("{}.{}.csv", u.id, est.name()));
        let track = talkface::corpus::Track::from_columns(path.clone(), f.times_s.clone(), model.columns.clone(), data);
        talkface::corpus::tracks::write_csv(&path, &track)?;
    }
    println!("\nmodels in {}; estimates of held-out take {} in {}", models_dir.display(), u.id, dir.display());
    Ok(ExitCode::SUCCESS)
}
