//! `corpus::tracks::read_csv_from` on arbitrary bytes: errors name the
//! file; an accepted track has strictly increasing finite times, a full
//! frames × columns table without infinities, and resamples.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use talkface::corpus::tracks;

fuzz_target!(|data: &[u8]| {
    match tracks::read_csv_from(data, Path::new("fuzz.csv")) {
        Ok(t) => {
            assert!(t.frames() >= 1 && t.width() >= 1);
            assert_eq!(t.data.len(), t.frames() * t.width());
            assert!(t.times_s.iter().all(|v| v.is_finite()));
            assert!(t.times_s.windows(2).all(|w| w[1] > w[0]));
            assert!(t.data.iter().all(|v| !v.is_infinite()));
            let covered: usize = t.sources.iter().map(|s| s.columns.len()).sum();
            assert_eq!(covered, t.width());
            let (a, b) = (t.times_s[0], t.times_s[t.frames() - 1]);
            let r = t.resample_at(&[a - 1.0, a, 0.5 * (a + b), b, b + 1.0]);
            assert_eq!(r.data.len(), 5 * t.width());
        }
        Err(e) => assert!(e.to_string().contains("fuzz.csv"), "error does not name the file: {e}"),
    }
});
