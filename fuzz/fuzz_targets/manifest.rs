//! `Corpus::from_manifest_str` (the manifest checks of `Corpus::open`,
//! without the disk) on arbitrary text: errors name the manifest; an
//! accepted manifest has a positive rate, ids that stay inside the corpus
//! folder, and a split for every utterance.
#![no_main]

use std::path::{Component, Path};

use libfuzzer_sys::fuzz_target;
use talkface::corpus::{Corpus, HoldOut};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let dir = Path::new("/fuzz/corpus");
    match Corpus::from_manifest_str(text, dir) {
        Ok(c) => {
            assert!(c.frame_rate_hz.is_finite() && c.frame_rate_hz > 0.0);
            assert!(!c.utterances.is_empty());
            for u in &c.utterances {
                for p in [&u.audio_path, &u.track_path] {
                    assert!(p.starts_with(dir), "{p:?} leaves the corpus");
                    assert!(p.components().all(|c| matches!(c, Component::RootDir | Component::Normal(_))), "{p:?}");
                    assert_eq!(p.components().count(), dir.components().count() + 2, "{p:?}");
                }
                assert!(u.take >= 1);
            }
            for h in [HoldOut::Largest, HoldOut::Smallest, HoldOut::Take(2)] {
                assert_eq!(c.split(h).len(), c.utterances.len());
            }
            let _ = c.speakers();
        }
        Err(e) => assert!(e.to_string().contains("/fuzz/corpus/corpus.toml"), "error does not name the manifest: {e}"),
    }
});
