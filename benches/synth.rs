//! `cargo bench --bench synth`: generating the default synthetic demo
//! corpus in memory (one thread; the generator never spawns any) and
//! writing it to a temporary folder, against its target (< 5 s).

#[path = "support/mod.rs"]
mod support;

use std::time::Instant;

use talkface::synth::{self, SynthParams};

fn main() {
    divan::main();
    support::report("bench synth", report);
}

/// One speaker x 2 sentences x 2 takes of the synthetic corpus, in memory.
#[divan::bench(sample_count = 10)]
fn generate_small(b: divan::Bencher) {
    let params = SynthParams { speakers: 1, sentences: 2, takes: 2, ..SynthParams::default() };
    b.bench_local(|| synth::generate(&params).expect("generate"));
}

fn report() -> anyhow::Result<()> {
    let params = SynthParams::default();
    println!(
        "bench synth: default corpus ({} speakers x {} sentences x {} takes), one thread; best of 3 runs",
        params.speakers, params.sentences, params.takes
    );
    let mut best = f64::INFINITY;
    let mut corpus = None;
    for _ in 0..3 {
        let t0 = Instant::now();
        let c = synth::generate(&params)?;
        best = best.min(t0.elapsed().as_secs_f64());
        corpus = Some(c);
    }
    let corpus = corpus.expect("three runs");
    let audio = corpus.duration_secs();
    println!(
        "generate: {:7.3} s for {} utterances, {:.1} s of audio ({:.0}x real time)",
        best,
        corpus.utterances.len(),
        audio,
        audio / best
    );
    let dir = tempfile::tempdir()?;
    let t0 = Instant::now();
    let summary = synth::write_corpus(&corpus, &dir.path().join("corpus"), false)?;
    let write_secs = t0.elapsed().as_secs_f64();
    println!("write:    {:7.3} s for {} files ({:.1} MB)", write_secs, summary.files, summary.bytes as f64 / 1e6);
    println!("target: generation < 5 s on one core: {}", if best < 5.0 { "met" } else { "NOT met" });
    Ok(())
}
