//! The paper's experiment on the shared corpora (one model per speaker,
//! trained on the training takes, scored on the held-out ones, default seed
//! and settings; one feature frame per face frame).

use crate::common;

use talkface::corpus::{Corpus, HoldOut};
use talkface::eval::Report;
use talkface::model::{Estimator, Quiet, TrainParams};

fn run(name: &str) -> Option<Report> {
    let shared = common::shared_dir(name)?;
    let corpus = Corpus::open(&shared.join("data").join(name)).unwrap();
    let mut features = talkface::features::FeatureConfig::default();
    features.frame_rate_hz = corpus.frame_rate_hz;
    let (report, models, _) =
        talkface::pipeline::experiment(&corpus, &TrainParams::default(), &features, HoldOut::Largest, &Quiet).unwrap();
    assert!(!models.is_empty());
    eprintln!("{}", report.table());
    Some(report)
}

fn global(report: &Report, est: Estimator) -> f64 {
    report.results.iter().find(|r| r.estimator == est).unwrap().global.unwrap().mean
}

#[test]
fn vtl_synth_neural_beats_linear() {
    let Some(report) = run("vtl-synth") else { return };
    let (n, l) = (global(&report, Estimator::Neural), global(&report, Estimator::Linear));
    // An independent numpy implementation of the paper: about 0.72 / 0.57.
    assert!(n > l, "neural {n} <= linear {l}");
    assert!(l > 0.45 && n > 0.55, "neural {n}, linear {l}");
    let r = &report.results[0];
    assert_eq!(r.utterances.len(), 10);
    assert_eq!(r.regions.len(), 5);
}

#[test]
fn facegood_neural_beats_linear() {
    let Some(report) = run("facegood") else { return };
    let (n, l) = (global(&report, Estimator::Neural), global(&report, Estimator::Linear));
    // Real speech, animator curves: far below the paper's 0.85 (a numpy
    // implementation of the paper: about 0.23 / 0.21).
    assert!(n > l, "neural {n} <= linear {l}");
    assert!(l > 0.15 && n > 0.15, "neural {n}, linear {l}");
    assert_eq!(report.results[0].utterances.len(), 2);
}
