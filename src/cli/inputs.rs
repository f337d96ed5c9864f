//! Inputs several commands read the same way: the face (mesh and marker
//! sites), measured tracks (CSV or C3D) and the corpus they belong to.

use std::path::Path;

use talkface::corpus::{Corpus, Track, tracks};
use talkface::mesh::CpuMesh;
use talkface::mesh::io::landmarks::Landmarks;
use talkface::synth::default_face;

/// The face mesh, its marker sites and its name for messages: `mesh` (with
/// `landmarks` or the file beside it), else the built-in face (its own
/// landmarks unless `landmarks`).
pub(crate) fn load_face(mesh: Option<&Path>, landmarks: Option<&Path>) -> anyhow::Result<(CpuMesh, Option<Landmarks>, String)> {
    Ok(match mesh {
        Some(p) => {
            let (m, l) = default_face::load_mesh(p, landmarks)?;
            (m, l, p.display().to_string())
        }
        None => {
            let (m, l) = default_face::load()?;
            let l = match landmarks {
                Some(p) => Landmarks::load(p)?,
                None => l,
            };
            (m, Some(l), default_face::NAME.to_string())
        }
    })
}

/// Measured tracks: a C3D by its extension, else a FORMAT.md CSV.
pub(crate) fn load_tracks(path: &Path) -> anyhow::Result<Track> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("c3d")) {
        Ok(talkface::corpus::c3d::read_c3d(path)?.0)
    } else {
        Ok(tracks::read_csv(path)?)
    }
}

/// The corpus of a `<corpus>/tracks/<id>.csv` path, from its manifest alone
/// (`None` when there is none or it does not parse).
pub(crate) fn corpus_of_tracks(tracks: &Path) -> Option<Corpus> {
    let dir = tracks.parent().filter(|d| d.file_name().is_some_and(|n| n == "tracks"))?.parent()?;
    let text = std::fs::read_to_string(dir.join("corpus.toml")).ok()?;
    Corpus::from_manifest_str(&text, dir).ok()
}
