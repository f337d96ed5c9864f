//! `cargo bench --bench model`: training on a paper-size corpus (3,180
//! frames, P = 10, K = 7) and predicting 60 s of audio. divan times
//! prediction; the report prints training and prediction against their
//! targets (the old `talkface bench model` without its numpy runs, which
//! are `talkface-bench model`).

#[path = "support/mod.rs"]
mod support;

fn main() {
    divan::main();
    support::report("bench model", || {
        let set = support::paper_size_set(3180)?;
        support::model_report(&set, 50, 3).map(|_| ())
    });
}

/// 10 s of 16 kHz audio through the paper's nets (features, nets, smoothing).
#[divan::bench(sample_count = 20)]
fn predict_10s(b: divan::Bencher) {
    let set = support::paper_size_set(600).expect("training set");
    let model = talkface::model::TrainParams::default().fit(&set, &talkface::model::Quiet).expect("fit");
    let signal = talkface::audio::speechlike(10.0, 16_000);
    b.bench_local(|| support::predict(&model, &signal).expect("predict"));
}
