//! `audio::read_wav_from` on arbitrary bytes: never a panic, a hang or an
//! allocation the data does not justify; every error names the file; a
//! success is finite, non-empty audio at a positive rate.
#![no_main]

use std::io::Cursor;
use std::path::Path;

use libfuzzer_sys::fuzz_target;
use talkface::audio;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.wav");
    for channel in [0, 1] {
        match audio::read_wav_from(Cursor::new(data), path, channel) {
            Ok(s) => {
                assert!(s.sample_rate_hz > 0);
                assert!(!s.samples.is_empty());
                assert!(s.samples.iter().all(|v| v.is_finite()));
            }
            Err(e) => assert!(e.to_string().contains("fuzz.wav"), "error does not name the file: {e}"),
        }
    }
});
