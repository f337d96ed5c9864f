//! The project's default face (`assets/default_face.glb`, made by
//! `talkface mesh procedural`), embedded in the binary so that the demo and
//! the viewer need no file.

use std::path::Path;

use crate::mesh::io::landmarks::Landmarks;
use crate::mesh::io::gltf;
use crate::mesh::{CpuMesh, MeshError};

/// The committed GLB, byte for byte.
pub const GLB: &[u8] = include_bytes!("../../assets/default_face.glb");
/// Its marker sites.
pub const LANDMARKS: &str = include_str!("../../assets/default_face.landmarks.toml");

/// The name shown for the embedded mesh in messages.
pub const NAME: &str = "<built-in face>";

/// The default face and its landmarks.
pub fn load() -> Result<(CpuMesh, Landmarks), MeshError> {
    let mesh = gltf::from_bytes(GLB, None, Path::new(NAME), &gltf::ImportLimits::default())?;
    let landmarks = Landmarks::parse(LANDMARKS, Path::new("<built-in default_face.landmarks.toml>"))?;
    Ok((mesh, landmarks))
}

/// A mesh file and its landmarks: `landmarks` when given, else
/// `<stem>.landmarks.toml` or `landmarks.toml` beside the mesh when present.
pub fn load_mesh(path: &Path, landmarks: Option<&Path>) -> Result<(CpuMesh, Option<Landmarks>), MeshError> {
    let mesh = gltf::load(path)?;
    let guess = || {
        let dir = path.parent().unwrap_or(Path::new("."));
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        [dir.join(format!("{stem}.landmarks.toml")), dir.join("landmarks.toml")].into_iter().find(|p| p.is_file())
    };
    let lm = match landmarks.map(Path::to_path_buf).or_else(guess) {
        Some(p) => Some(Landmarks::load(&p)?),
        None => None,
    };
    Ok((mesh, lm))
}

#[cfg(test)]
mod tests {
    #[test]
    fn embedded_face_loads() {
        let (mesh, lm) = super::load().unwrap();
        assert!(mesh.vertex_count() > 10_000);
        assert_eq!(lm.markers.len(), 12);
    }
}
