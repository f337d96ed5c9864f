//! The corpus reader on the real and simulated corpora of ../shared.

use crate::common;

use talkface::corpus::{Corpus, HoldOut, Role};
use talkface::features::FeatureConfig;

struct Expect {
    name: &'static str,
    utterances: usize,
    speakers: usize,
    test: usize,
    sources: usize,
    regions: &'static [&'static str],
}

fn check(e: Expect) {
    let Some(shared) = common::shared_dir(e.name) else { return };
    let corpus = Corpus::open(&shared.join("data").join(e.name)).unwrap();
    assert_eq!(corpus.utterances.len(), e.utterances);
    assert_eq!(corpus.speakers().len(), e.speakers);
    let roles = corpus.split(HoldOut::Largest);
    assert_eq!(roles.iter().filter(|r| **r == Role::Test).count(), e.test);
    assert_eq!(corpus.regions.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(), e.regions);
    let feature_frame = 1.0 / FeatureConfig::default().frame_rate_hz;
    let track_frame = 1.0 / corpus.frame_rate_hz;
    for u in &corpus.utterances {
        let audio = corpus.load_audio(u, 0).unwrap();
        let track = corpus.load_track(u).unwrap();
        assert_eq!(track.sources.len(), e.sources, "{}", u.id);
        assert!(track.sources.iter().all(|s| s.is_marker() == (corpus.units == "mm")), "{}", u.id);
        // The track spans the audio to within one frame (the longer of a
        // track frame and a 60 Hz feature frame).
        let span = track.frames() as f64 * track_frame;
        let gap = (span - audio.duration_secs()).abs();
        assert!(gap <= track_frame.max(feature_frame) + 1e-9, "{}: track {span:.3} s, audio {:.3} s", u.id, audio.duration_secs());
        // Resampled to the 60 Hz feature frames: every frame inside the track
        // with all neighbours present has a value.
        let times = FeatureConfig::default().fixed_times(audio.duration_secs());
        let at = track.resample_at(&times);
        let inside = times.iter().filter(|&&t| t <= track.times_s[track.frames() - 1]).count();
        let col0_present = (0..at.frames()).filter(|&f| !at.row(f)[0].is_nan()).count();
        let col0_missing_src = track.data.iter().step_by(track.width()).filter(|v| v.is_nan()).count();
        if col0_missing_src == 0 {
            assert_eq!(col0_present, inside, "{}", u.id);
        }
    }
}

#[test]
fn haskins_ieee() {
    check(Expect {
        name: "haskins-ieee",
        utterances: 4,
        speakers: 3,
        test: 1, // F01's fast take (take 2); M01 and M04 have one take each
        sources: 8,
        regions: &["upper_lip", "lower_lip", "lip_corner", "chin", "tongue"],
    });
}

#[test]
fn facegood() {
    check(Expect {
        name: "facegood",
        utterances: 7,
        speakers: 1,
        test: 2, // the manifest's split
        sources: 38,
        regions: &["jaw", "lips", "nose", "tongue", "tooth"],
    });
}

#[test]
fn vtl_synth() {
    check(Expect {
        name: "vtl-synth",
        utterances: 50,
        speakers: 1,
        test: 10, // take 5 of each of the 10 sentences
        sources: 8,
        regions: &["upper_lip", "lower_lip", "chin", "lip_corner", "tongue"],
    });
    let Some(shared) = common::shared_dir("vtl_synth") else { return };
    let corpus = Corpus::open(&shared.join("data/vtl-synth")).unwrap();
    let roles = corpus.split(HoldOut::Smallest);
    for (u, r) in corpus.utterances.iter().zip(&roles) {
        assert_eq!(*r == Role::Test, u.take == 1);
    }
}
