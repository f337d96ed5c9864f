//! `corpus::c3d::read_c3d_bytes` on arbitrary bytes: errors name the file;
//! an accepted file has a positive rate and a full frames × 3·points table.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use talkface::corpus::c3d;

fuzz_target!(|data: &[u8]| {
    match c3d::read_c3d_bytes(data, Path::new("fuzz.c3d")) {
        Ok((t, info)) => {
            assert!(info.frame_rate_hz.is_finite() && info.frame_rate_hz > 0.0);
            assert!(t.frames() >= 1 && t.width() >= 3 && t.width() % 3 == 0);
            assert_eq!(t.data.len(), t.frames() * t.width());
            assert!(t.data.iter().all(|v| !v.is_infinite()));
            assert!(t.times_s.windows(2).all(|w| w[1] > w[0]));
        }
        Err(e) => assert!(e.to_string().contains("fuzz.c3d"), "error does not name the file: {e}"),
    }
});
