//! `mesh::gltf::from_bytes` with the default limits, and the structural
//! checker on the same bytes: errors name the file; an imported mesh is
//! valid and can be posed with its default weights.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use talkface::mesh::io::{gltf, gltf_check};

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.glb");
    match gltf::from_bytes(data, None, path, &gltf::ImportLimits::default()) {
        Ok(mesh) => {
            mesh.validate().expect("an imported mesh is valid");
            let posed = mesh.apply_morph_weights(&mesh.default_weights).expect("default weights apply");
            assert_eq!(posed.vertex_count(), mesh.vertex_count());
        }
        Err(e) => assert!(e.to_string().contains("fuzz.glb"), "error does not name the file: {e}"),
    }
    if let Err(e) = gltf_check::check_bytes(data, None, path) {
        assert!(e.to_string().contains("fuzz.glb"), "checker error does not name the file: {e}");
    }
});
