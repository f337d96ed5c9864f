//! `cargo bench --bench features`: LSP extraction from 44.1 kHz audio,
//! resampling included, on one core. divan times the front end; then the
//! report prints the figure against real time (the old `talkface bench
//! features` without its numpy run, which is `talkface-bench features`).

#[path = "support/mod.rs"]
mod support;

use talkface::audio;
use talkface::features::{self, FeatureConfig, FrameTimes};

fn main() {
    divan::main();
    support::report("bench features", || {
        let signal = audio::speechlike(60.0, 44_100);
        support::one_thread().install(|| support::features_report(&signal, 5)).map(|_| ())
    });
}

/// 10 s of 44.1 kHz speech-like audio to 60 Hz LSP frames, one thread.
#[divan::bench(sample_count = 20)]
fn features_10s_44k(b: divan::Bencher) {
    let signal = audio::speechlike(10.0, 44_100);
    let config = FeatureConfig::default();
    let pool = support::one_thread();
    b.bench_local(|| pool.install(|| features::features_of(&signal, &config, &FrameTimes::Fixed).expect("features")));
}

/// The resampler alone (44.1 kHz to the analysis rate), 10 s, one thread.
#[divan::bench(sample_count = 20)]
fn resample_10s_44k(b: divan::Bencher) {
    let signal = audio::speechlike(10.0, 44_100);
    let rate = FeatureConfig::default().analysis_rate_hz;
    b.bench_local(|| audio::resample(&signal, rate).expect("resample"));
}
