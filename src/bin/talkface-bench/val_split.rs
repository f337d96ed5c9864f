//! `talkface-bench val-split`: which validation split serves the nets best,
//! judged on training takes only. For each corpus the held-out (test) takes
//! of the paper's protocol are dropped before anything else; the training
//! takes left are cross-validated by take (K folds, `eval --folds`), once
//! per split method, with the same seed and settings; the table gives each
//! method's mean global r over those inner held-out takes, and each method
//! against the tail, paired by take. Nothing here sees a test take, so its
//! verdict may choose the default.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use talkface::corpus::{Corpus, Folds, HoldOut, Role};
use talkface::eval::{self, EstimatorResult};
use talkface::model::{Estimator, Quiet, ValSplit};

#[derive(Debug, Args)]
pub struct SplitBenchArgs {
    /// Corpus folders (their test takes are never read).
    #[arg(long, required = true, num_args = 1..)]
    pub corpus: Vec<PathBuf>,
    /// Folds of the inner cross-validation over the training takes.
    #[arg(long, default_value_t = 4)]
    pub folds: usize,
    /// Methods compared.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "tail,blocks,takes")]
    pub methods: Vec<crate::cli::model_cmd::ValSplitArg>,
    /// The estimator whose early stopping is compared (neural: the paper's nets).
    #[arg(long, value_parser = crate::cli::model_cmd::estimator_parser(), default_value = "neural")]
    pub estimator: Estimator,
    #[command(flatten)]
    pub train: crate::cli::model_cmd::TrainArgs,
}

/// `corpus` without its test takes (and without a manifest split).
fn training_takes(corpus: &Corpus, hold_out: HoldOut) -> Corpus {
    let roles = corpus.split(hold_out);
    let mut inner = corpus.clone();
    inner.utterances = corpus.utterances.iter().zip(&roles).filter(|(_, r)| **r == Role::Train).map(|(u, _)| u.clone()).collect();
    for u in &mut inner.utterances {
        u.split = None;
    }
    inner
}

pub fn run(args: SplitBenchArgs) -> anyhow::Result<ExitCode> {
    let mut params = args.train.params();
    if !Estimator::PAPER.contains(&args.estimator) && !params.extra.contains(&args.estimator) {
        params.extra.push(args.estimator);
    }
    println!(
        "bench val-split: inner {}-fold cross-validation over the training takes only (test takes dropped), {} estimator, seed {}",
        args.folds,
        args.estimator.name(),
        params.neural.seed
    );
    let mut rows = vec![vec!["corpus".to_string(), "split".into(), "inner takes".into(), "mean r".into(), "vs tail (paired)".into()]];
    for dir in &args.corpus {
        let corpus = Corpus::open(dir)?;
        let inner = training_takes(&corpus, args.train.test_take);
        let config = args.train.features_for(&corpus);
        let mut by_method: Vec<(ValSplit, Vec<EstimatorResult>)> = Vec::new();
        for method in args.methods.iter().map(|&m| ValSplit::from(m)) {
            let mut p = params.clone();
            p.split.method = method;
            let t0 = std::time::Instant::now();
            let (report, warnings) = match talkface::pipeline::cross_validate(&inner, &p, &config, Folds::K(args.folds), &Quiet) {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("talkface: warning: {}: {}: {e}", corpus.name, method.name());
                    continue;
                }
            };
            for w in warnings.iter().filter(|w| w.contains("validating on blocks")) {
                eprintln!("talkface: note: {}: {w}", corpus.name);
            }
            eprintln!("  {} {}: {:.1} s", corpus.name, method.name(), t0.elapsed().as_secs_f64());
            by_method.push((method, report.results.into_iter().filter(|r| r.estimator == args.estimator).collect()));
        }
        let tail = by_method.iter().find(|(m, _)| *m == ValSplit::Tail).map(|(_, r)| r.clone());
        for (method, results) in &by_method {
            let all: Vec<f64> = results.iter().flat_map(|r| r.utterances.iter().filter_map(|u| u.global)).collect();
            let summary = eval::summarise(all.iter().copied());
            let versus = match (&tail, *method == ValSplit::Tail) {
                (Some(t), false) => {
                    let (mut a, mut b) = (Vec::new(), Vec::new());
                    for (r, rt) in results.iter().zip(t) {
                        let (va, vb) = eval::paired_globals(r, rt);
                        a.extend(va);
                        b.extend(vb);
                    }
                    eval::comparison_cell(&talkface::eval::stats::paired(&a, &b))
                }
                _ => String::new(),
            };
            rows.push(vec![corpus.name.clone(), method.name().into(), all.len().to_string(), eval::cell(&summary), versus]);
        }
    }
    print!("{}", eval::format_table(&rows, 2));
    Ok(ExitCode::SUCCESS)
}
