//! The validation split (issue 13): on a corpus ordered adversarially (by
//! sentence, then by take, as the synthetic corpus and many real ones are)
//! the old tail block holds back whole sentences, the default keeps every
//! sentence in training and the nets beat the linear map; on the shared
//! corpora the default split validates on frames of the training takes
//! only and every training take keeps most of its frames for training.

use crate::common;

use talkface::corpus::{Corpus, HoldOut, Role};
use talkface::model::{Estimator, Quiet, Split, SplitParams, TrainParams, TrainSet, ValSplit};
use talkface::synth::{self, SynthParams};

/// Training frames per sentence and how many of them the split holds back.
fn per_sentence(set: &TrainSet, split: &Split) -> Vec<(String, usize, usize)> {
    let mut out: Vec<(String, usize, usize)> = Vec::new();
    let mut at = 0;
    for t in &set.takes {
        let held = split.val[at..at + t.frames].iter().filter(|v| **v).count();
        at += t.frames;
        match out.iter_mut().find(|(s, _, _)| *s == t.sentence) {
            Some(e) => {
                e.1 += t.frames;
                e.2 += held;
            }
            None => out.push((t.sentence.clone(), t.frames, held)),
        }
    }
    out
}

#[test]
fn adversarial_order_tail_drops_sentences_default_keeps_them() {
    let dir = tempfile::tempdir().unwrap();
    let params = SynthParams { speakers: 1, sentences: 8, takes: 5, ..SynthParams::default() };
    synth::write_corpus(&synth::generate(&params).unwrap(), dir.path(), false).unwrap();
    let corpus = Corpus::open(dir.path()).unwrap();
    // The adversarial order: by sentence, then by take.
    let order: Vec<(String, u32)> = corpus.utterances.iter().map(|u| (u.sentence.clone(), u.take)).collect();
    let mut sorted = order.clone();
    sorted.sort();
    assert_eq!(order, sorted, "the synthetic corpus is no longer ordered by sentence, then take");
    let mut features = talkface::features::FeatureConfig::default();
    features.frame_rate_hz = corpus.frame_rate_hz;
    let data = talkface::pipeline::SpeakerData::load(&corpus, "spk1", &features, HoldOut::Largest).unwrap();
    let set = data.train_set().unwrap();

    let tail = TrainParams { split: SplitParams { method: ValSplit::Tail, ..Default::default() }, ..Default::default() };
    let default = TrainParams::default();
    assert_ne!(default.split.method, ValSplit::Tail);
    let tail_split = tail.split_of(&set).unwrap();
    let default_split = default.split_of(&set).unwrap();
    // The tail: the last sentence's training takes are all held back.
    let worst = per_sentence(&set, &tail_split).into_iter().map(|(_, n, held)| n - held).min().unwrap();
    assert_eq!(worst, 0, "the tail left every sentence some training frames");
    // The default: every sentence keeps most of its frames for training.
    for (sentence, n, held) in per_sentence(&set, &default_split) {
        assert!(2 * held < n, "sentence {sentence}: {held} of {n} training frames held back");
    }
    assert!(default_split.val_frames() > 0);

    let score = |p: &TrainParams| {
        let model = p.fit(&set, &Quiet).unwrap();
        let results = talkface::pipeline::score(&model, &data).unwrap();
        let g = |e: Estimator| results.iter().find(|r| r.estimator == e).unwrap().global.unwrap().mean;
        (g(Estimator::Neural), g(Estimator::Linear))
    };
    let (n_tail, l) = score(&tail);
    let (n_default, _) = score(&default);
    eprintln!("held-out global r: neural {n_default:.3} (default split), {n_tail:.3} (tail), linear {l:.3}");
    assert!(n_default > l, "neural {n_default} <= linear {l} with the default split");
}

/// The default split on each shared corpus: validation frames from the
/// training takes only, every training take keeping at least half of its
/// frames for training, a model that trains and scores.
#[test]
fn default_split_on_the_shared_corpora() {
    let Some(shared) = common::shared_dir("default_split_on_the_shared_corpora") else { return };
    for name in ["vtl-synth", "facegood", "haskins-ieee"] {
        let corpus = Corpus::open(&shared.join("data").join(name)).unwrap();
        let roles = corpus.split(HoldOut::Largest);
        let mut features = talkface::features::FeatureConfig::default();
        features.frame_rate_hz = corpus.frame_rate_hz;
        let speaker = corpus.utterances.iter().zip(&roles).find(|(_, r)| **r == Role::Test).unwrap().0.speaker.clone();
        let data = talkface::pipeline::SpeakerData::load(&corpus, &speaker, &features, HoldOut::Largest).unwrap();
        let set = data.train_set().unwrap();
        let tests: Vec<&str> = data.test_utterances().map(|u| u.id.as_str()).collect();
        assert!(set.takes.iter().all(|t| !tests.contains(&t.id.as_str())), "{name}: a test take in the training set");
        let params = TrainParams::default();
        let split = params.split_of(&set).unwrap();
        let held = split.val_frames();
        eprintln!("{name}: {} of {} training frames validate ({:?}{})", held, split.val.len(), split.method, split.note.as_deref().map(|n| format!(": {n}")).unwrap_or_default());
        assert!(held > 0 && held < split.val.len() / 2, "{name}: {held} of {} frames validate", split.val.len());
        let mut at = 0;
        for t in &set.takes {
            let h = split.val[at..at + t.frames].iter().filter(|v| **v).count();
            at += t.frames;
            if split.method == ValSplit::Blocks {
                assert!(2 * h <= t.frames, "{name}: take {} holds back {h} of {} frames", t.id, t.frames);
            }
        }
        let model = params.fit(&set, &Quiet).unwrap();
        assert_eq!(model.training.val_frames, held);
        assert_eq!(model.training.val_split, Some(split.method));
        let results = talkface::pipeline::score(&model, &data).unwrap();
        assert!(results.iter().all(|r| r.global.is_some()), "{name}: a result without a score");
    }
}
