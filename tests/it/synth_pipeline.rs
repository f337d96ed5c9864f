//! The paper's pipeline on the project's own synthetic corpus: the
//! estimators must recover the face from the sound, the nets better than
//! the linear map, on held-out takes.

use talkface::corpus::{Corpus, HoldOut};
use talkface::model::{Estimator, Quiet, TrainParams};
use talkface::synth::{self, SynthParams};

#[test]
fn neural_beats_linear_on_the_synthetic_corpus() {
    let dir = tempfile::tempdir().unwrap();
    let corpus_dir = dir.path().join("synth");
    let generated = synth::generate(&SynthParams::default()).unwrap();
    synth::write_corpus(&generated, &corpus_dir, false).unwrap();
    let corpus = Corpus::open(&corpus_dir).unwrap();
    let mut features = talkface::features::FeatureConfig::default();
    features.frame_rate_hz = corpus.frame_rate_hz;
    let (report, _, warnings) =
        talkface::pipeline::experiment(&corpus, &TrainParams::default(), &features, HoldOut::Largest, &Quiet).unwrap();
    eprintln!("{}", report.table());
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(report.results.len(), 2 * SynthParams::default().speakers);
    let mean = |est: Estimator| {
        let rows: Vec<f64> = report.results.iter().filter(|r| r.estimator == est).map(|r| r.global.unwrap().mean).collect();
        rows.iter().sum::<f64>() / rows.len() as f64
    };
    let (n, l) = (mean(Estimator::Neural), mean(Estimator::Linear));
    assert!(n > l, "neural {n} <= linear {l}");
    // Chance is r = 0; both recover most of the motion.
    assert!(l > 0.4 && n > 0.5, "neural {n}, linear {l}");
    // Every region of the paper is scored.
    for r in &report.results {
        let names: Vec<&str> = r.regions.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["chin", "upper_lip", "lower_lip", "lip_corner", "cheek"]);
        assert!(r.regions.iter().all(|(_, s)| s.is_some()));
    }
}
