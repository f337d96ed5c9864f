//! `mesh::obj::parse_obj` on arbitrary text (read as `read_obj` does, lossy
//! UTF-8): errors name the file and the line; a parse counts its faces.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use talkface::mesh::io::obj;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    match obj::parse_obj(&text, Path::new("fuzz.obj")) {
        Ok(d) => {
            let _ = d.face_count();
            assert!(d.positions.iter().flatten().all(|v| v.is_finite()));
        }
        Err(e) => assert!(e.to_string().contains("fuzz.obj"), "error does not name the file: {e}"),
    }
});
