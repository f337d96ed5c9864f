//! `talkface-bench experiment`: the paper's whole experiment at real size,
//! beside the independent numpy version (`tests/reference/experiment_ref.py`)
//! on the same corpus. The corpus is the synthetic one at the size of a
//! real EMA/mocap study (3 speakers × 14 sentences × 12 takes, 48 kHz
//! audio, tracks at 250 Hz: about 20,000 training frames per speaker at
//! 60 frames/s); talkface runs at 60 frames/s and at the corpus rate, each
//! phase timed (front end and tracks, training, scoring); the reference
//! trains each net for exactly as many LM epochs as talkface's net of the
//! same speaker and component ran (no validation passes of its own), so
//! that both do the same work.

use std::process::ExitCode;
use std::time::Instant;

use clap::Args;

use talkface::corpus::{Corpus, HoldOut};
use talkface::model::{Estimator, Quiet, TrainParams};
use talkface::pipeline::{self, SpeakerData};
use talkface::synth::{self, SynthParams};

#[derive(Debug, Args)]
pub struct ExperimentBenchArgs {
    #[arg(long, default_value_t = 3)]
    pub speakers: usize,
    #[arg(long, default_value_t = 14)]
    pub sentences: usize,
    #[arg(long, default_value_t = 12)]
    pub takes: usize,
    /// Frame rate of the corpus's tracks (Hz).
    #[arg(long, default_value_t = 250.0)]
    pub corpus_rate: f64,
    /// The paper's frame rate, the first run's (Hz).
    #[arg(long, default_value_t = 60.0)]
    pub rate: f64,
    /// BLAS threads of the numpy reference (1: single-threaded numpy).
    #[arg(long, default_value_t = 1)]
    pub reference_threads: usize,
    /// Skip the numpy reference.
    #[arg(long)]
    pub no_reference: bool,
    /// Also run the reference at the corpus rate (slow: python's front end).
    #[arg(long)]
    pub reference_at_corpus_rate: bool,
    /// Write the corpus into this folder (kept) instead of a temporary one;
    /// an existing corpus there with the same manifest is reused.
    #[arg(long)]
    pub keep: Option<std::path::PathBuf>,
}

/// One talkface run of the experiment: phase seconds, per-speaker scores,
/// training frames and the largest epoch count of any net.
struct Run {
    features_s: f64,
    train_s: f64,
    score_s: f64,
    total_s: f64,
    rows: Vec<(String, usize, usize, f64, f64)>,
    /// Epochs each net ran, per speaker.
    epochs: Vec<Vec<usize>>,
}

fn talkface_run(corpus: &Corpus, rate: f64) -> anyhow::Result<Run> {
    let params = TrainParams::default();
    let mut config = talkface::features::FeatureConfig::default();
    config.frame_rate_hz = rate;
    let mut run = Run { features_s: 0.0, train_s: 0.0, score_s: 0.0, total_s: 0.0, rows: Vec::new(), epochs: Vec::new() };
    let t_all = Instant::now();
    for speaker in corpus.speakers() {
        let t0 = Instant::now();
        let data = SpeakerData::load(corpus, &speaker, &config, HoldOut::Largest)?;
        let set = data.train_set()?;
        run.features_s += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let model = params.fit(&set, &Quiet)?;
        run.train_s += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let results = pipeline::score(&model, &data)?;
        run.score_s += t0.elapsed().as_secs_f64();
        let g = |e: Estimator| results.iter().find(|r| r.estimator == e).and_then(|r| r.global).map(|s| s.mean).unwrap_or(f64::NAN);
        run.epochs.push(model.neural().nets.iter().map(|n| n.report.epochs).collect());
        run.rows.push((speaker, set.inputs.nrows(), model.pca.k, g(Estimator::Neural), g(Estimator::Linear)));
    }
    run.total_s = t_all.elapsed().as_secs_f64();
    Ok(run)
}

fn print_run(label: &str, run: &Run) {
    let all: Vec<usize> = run.epochs.iter().flatten().copied().collect();
    println!(
        "talkface at {label}: {:.2} s in all (front end and tracks {:.2} s, training {:.2} s, scoring {:.2} s); {} nets, {} epochs in all",
        run.total_s,
        run.features_s,
        run.train_s,
        run.score_s,
        all.len(),
        all.iter().sum::<usize>()
    );
    for ((speaker, frames, k, n, l), epochs) in run.rows.iter().zip(&run.epochs) {
        println!("  {speaker}: {frames} training frames, K = {k}, global r neural {n:.3}, linear {l:.3}; epochs per net {epochs:?}");
    }
}

pub fn run(args: ExperimentBenchArgs) -> anyhow::Result<ExitCode> {
    let temp = tempfile::tempdir()?;
    let dir_path = args.keep.clone().unwrap_or_else(|| temp.path().to_owned());
    let params = SynthParams {
        speakers: args.speakers,
        sentences: args.sentences,
        takes: args.takes,
        frame_rate_hz: args.corpus_rate,
        sample_rate_hz: 48_000,
        ..SynthParams::default()
    };
    let t0 = Instant::now();
    let generated = synth::generate(&params)?;
    let same = std::fs::read_to_string(dir_path.join("corpus.toml")).is_ok_and(|t| t == generated.manifest_toml());
    if !same {
        std::fs::create_dir_all(&dir_path)?;
        synth::write_corpus(&generated, &dir_path, args.keep.is_some())?;
    }
    let corpus = Corpus::open(&dir_path)?;
    println!(
        "bench experiment: synthetic corpus of {} speakers x {} sentences x {} takes (48 kHz audio, tracks at {} Hz), made in {:.1} s; {} threads",
        args.speakers,
        args.sentences,
        args.takes,
        args.corpus_rate,
        t0.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    let at_rate = talkface_run(&corpus, args.rate)?;
    print_run(&format!("{} frames/s", args.rate), &at_rate);
    let at_corpus = talkface_run(&corpus, args.corpus_rate)?;
    print_run(&format!("the corpus rate, {} frames/s", args.corpus_rate), &at_corpus);
    println!(
        "corpus rate / {} frames/s: {:.2}x the time for {:.2}x the frames (target: at most 4x)",
        args.rate,
        at_corpus.total_s / at_rate.total_s,
        args.corpus_rate / args.rate
    );
    if args.no_reference {
        return Ok(ExitCode::SUCCESS);
    }
    if !crate::reference::python_has_scipy() {
        println!("reference: skipped (python3 with numpy and scipy not found)");
        return Ok(ExitCode::SUCCESS);
    }
    let scripts = tempfile::tempdir()?;
    let script = scripts.path().join("experiment_ref.py");
    std::fs::write(&script, EXPERIMENT_REFERENCE_PY)?;
    std::fs::write(scripts.path().join("features_ref.py"), crate::reference::REFERENCE_PY)?;
    std::fs::write(scripts.path().join("model_ref.py"), crate::reference::MODEL_REFERENCE_PY)?;
    let mut rates = vec![(args.rate, &at_rate)];
    if args.reference_at_corpus_rate {
        rates.push((args.corpus_rate, &at_corpus));
    }
    for (rate, ours) in rates {
        let (rate_text, epochs) = (rate.to_string(), serde_json::to_string(&ours.epochs)?);
        let py_args: [&std::ffi::OsStr; 5] = [dir_path.as_ref(), "--rate".as_ref(), rate_text.as_ref(), "--epochs-per-net".as_ref(), epochs.as_ref()];
        let v = crate::reference::python_json(&script, &py_args, args.reference_threads)?;
        let secs = |k: &str| v["secs"][k].as_f64().unwrap_or(f64::NAN);
        println!(
            "numpy reference at {rate} frames/s ({} BLAS thread(s), each net as many epochs as talkface's): {:.2} s in all (front end and tracks {:.2} s, training {:.2} s, scoring {:.2} s)",
            args.reference_threads,
            secs("total"),
            secs("features"),
            secs("train"),
            secs("score")
        );
        for s in v["speakers"].as_array().into_iter().flatten() {
            println!(
                "  {}: {} training frames, K = {}, global r neural {:.3}, linear {:.3}",
                s["speaker"].as_str().unwrap_or("?"),
                s["train_frames"],
                s["k"],
                s["neural"].as_f64().unwrap_or(f64::NAN),
                s["linear"].as_f64().unwrap_or(f64::NAN)
            );
        }
        println!(
            "ratio at {rate} frames/s: talkface is {:.1}x faster in all (target >= 5x), {:.1}x in training",
            secs("total") / ours.total_s,
            secs("train") / ours.train_s
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The experiment reference, embedded like the other references.
pub const EXPERIMENT_REFERENCE_PY: &str = include_str!("../../../tests/reference/experiment_ref.py");
