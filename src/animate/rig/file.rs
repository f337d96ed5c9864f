//! The rig file: a corpus's marker placement on one face mesh, edited by
//! hand or in the viewer, saved as `<corpus>/rig/<mesh stem>.toml`.
//!
//! ```toml
//! # talkface rig file: where each marker of this corpus sits on the mesh
//! version = 1
//! mesh = "face.glb"          # the mesh's file name (the built-in face: default_face.glb)
//! skin_primitive = 0         # the primitive the vertices index
//! skin_vertices = 24947      # its vertex count: another mesh is refused
//!
//! [[marker]]
//! name = "UL"
//! vertex = 1733                           # a vertex of the skin primitive
//! position_m = [0.0, -0.0248, 0.1184]     # that vertex, for reading (checked: within 1 mm)
//!
//! [[marker]]
//! name = "TT"
//! placement = "intraoral"                 # or "reference", "unplaced": off the skin
//! ```
//!
//! A rig built with a rig file ([`RigOptions::with_rig_file`], then
//! [`Rig::new`]) is the automatic placement first; then every marker the file
//! names is put on the file's vertex (or taken off the skin with its
//! `placement`). The transform `mesh_from_markers` stays the automatic fit:
//! the file says where each marker sits on the mesh, not how the speaker's
//! axes and units map to it, and a single moved marker must not tilt the
//! motion of every other one. Names in the file that the rigged layout lacks
//! (a sensor absent for this speaker) are noted and ignored.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::mesh::CpuMesh;
use crate::synth::default_face;
use crate::animate::rig::{OffSkinKind, OffSkinMarker, Rig, RigMarker, RigMethod, RigOptions};
use crate::geometry::weld_representatives;

/// The rig file format version this build reads and writes.
pub const RIG_FILE_VERSION: u32 = 1;

/// How far (metres) a marker's `position_m` may be from its vertex.
pub const POSITION_TOLERANCE_M: f64 = 0.001;

/// The file stem used for the built-in face (its [`default_face::NAME`] is
/// not a file name): the asset's, `assets/default_face.glb`.
pub const BUILT_IN_STEM: &str = "default_face";

/// Errors of rig files; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum RigFileError {
    #[error("{path}: cannot read: {error}")]
    Read { path: PathBuf, error: std::io::Error },
    #[error("{path}: cannot write: {error}")]
    Write { path: PathBuf, error: std::io::Error },
    /// TOML syntax, a missing or unknown key, a value of the wrong type (line given where known).
    #[error("{path}: {msg}")]
    Syntax { path: PathBuf, msg: String },
    #[error("{path}: version {found}: this talkface reads rig files of version {RIG_FILE_VERSION}")]
    Version { path: PathBuf, found: u32 },
    /// The file was written for another mesh (name, skin primitive or vertex count).
    #[error("{path}: {msg}")]
    WrongMesh { path: PathBuf, msg: String },
    /// One `[[marker]]` entry is wrong (vertex out of range, duplicate, ...).
    #[error("{path}: marker `{name}`: {msg}")]
    Marker { path: PathBuf, name: String, msg: String },
}

/// One `[[marker]]` of a rig file: a skin vertex, or an off-skin placement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileMarker {
    pub name: String,
    /// The skin vertex the marker is tied to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertex: Option<usize>,
    /// That vertex's position (metres), for people reading the file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_m: Option<[f64; 3]>,
    /// Off the skin instead: `intraoral`, `reference` or `unplaced`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<OffSkinKind>,
}

/// A parsed (and, once loaded for a mesh, checked) rig file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigFile {
    pub version: u32,
    /// The mesh's file name.
    pub mesh: String,
    pub skin_primitive: usize,
    pub skin_vertices: usize,
    #[serde(default, rename = "marker")]
    pub markers: Vec<FileMarker>,
    /// Where it was read from or will be written to (not in the file).
    #[serde(skip)]
    pub path: PathBuf,
}

/// The file stem of a mesh as the viewer and the CLI name it: the built-in
/// face's [`BUILT_IN_STEM`], else the path's stem.
pub fn mesh_stem(mesh_name: &str) -> String {
    if mesh_name == default_face::NAME {
        return BUILT_IN_STEM.to_string();
    }
    Path::new(mesh_name).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "mesh".into())
}

/// The mesh's file name as recorded in a rig file.
pub fn mesh_file_name(mesh_name: &str) -> String {
    if mesh_name == default_face::NAME {
        return format!("{BUILT_IN_STEM}.glb");
    }
    Path::new(mesh_name).file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| mesh_name.to_string())
}

/// `<corpus>/rig/<mesh stem>.toml`.
pub fn rig_file_path(corpus_root: &Path, mesh_name: &str) -> PathBuf {
    corpus_root.join("rig").join(format!("{}.toml", mesh_stem(mesh_name)))
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

fn round_um(v: f32) -> f64 {
    (f64::from(v) * 1e7).round() / 1e7
}

impl RigFile {
    /// Parses rig-file text (syntax and version only; see [`RigFile::check`]).
    pub fn parse(text: &str, path: &Path) -> Result<RigFile, RigFileError> {
        let mut f: RigFile = toml::from_str(text).map_err(|e| {
            let msg = e.message().trim().replace('\n', " ");
            let msg = match e.span() {
                Some(s) => format!("line {}: {msg}", line_of(text, s.start)),
                None => msg,
            };
            RigFileError::Syntax { path: path.to_owned(), msg }
        })?;
        f.path = path.to_owned();
        if f.version != RIG_FILE_VERSION {
            return Err(RigFileError::Version { path: f.path, found: f.version });
        }
        Ok(f)
    }

    /// Reads `path` and checks it against `mesh` (called `mesh_name`).
    pub fn load(path: &Path, mesh: &CpuMesh, mesh_name: &str) -> Result<RigFile, RigFileError> {
        let bytes = std::fs::read(path).map_err(|error| RigFileError::Read { path: path.to_owned(), error })?;
        let text = String::from_utf8(bytes).map_err(|e| RigFileError::Syntax {
            path: path.to_owned(),
            msg: format!("not UTF-8 (byte {} of line {})", e.utf8_error().valid_up_to(), line_of(&String::from_utf8_lossy(e.as_bytes()), e.utf8_error().valid_up_to())),
        })?;
        let f = Self::parse(&text, path)?;
        f.check(mesh, mesh_name)?;
        Ok(f)
    }

    /// Everything that can be checked without the markers' layout: the
    /// mesh (file name, skin primitive, vertex count), each entry (a vertex
    /// in range whose `position_m` matches, or a placement; not both), no
    /// name twice, no two markers on one vertex (UV-seam duplicates welded).
    pub fn check(&self, mesh: &CpuMesh, mesh_name: &str) -> Result<(), RigFileError> {
        let want = mesh_file_name(mesh_name);
        if self.mesh != want {
            return Err(RigFileError::WrongMesh { path: self.path.clone(), msg: format!("written for mesh `{}`, not `{want}`", self.mesh) });
        }
        self.check_entries(mesh)
    }

    /// [`RigFile::check`] without the mesh's name.
    fn check_entries(&self, mesh: &CpuMesh) -> Result<(), RigFileError> {
        let wrong = |msg: String| RigFileError::WrongMesh { path: self.path.clone(), msg };
        let want = &self.mesh;
        let Some(prim) = mesh.primitives.get(self.skin_primitive) else {
            return Err(wrong(format!("skin primitive {} does not exist ({want} has {})", self.skin_primitive, mesh.primitives.len())));
        };
        if prim.vertex_count() != self.skin_vertices {
            return Err(wrong(format!(
                "written for a skin primitive {} of {} vertices; {want}'s has {}: another mesh",
                self.skin_primitive,
                self.skin_vertices,
                prim.vertex_count()
            )));
        }
        let reps = weld_representatives(&prim.positions_m);
        let mut names = std::collections::HashSet::new();
        let mut owner: std::collections::HashMap<usize, &str> = std::collections::HashMap::new();
        for m in &self.markers {
            let bad = |msg: String| RigFileError::Marker { path: self.path.clone(), name: m.name.clone(), msg };
            if m.name.trim().is_empty() {
                return Err(bad("an empty name".into()));
            }
            if !names.insert(m.name.as_str()) {
                return Err(bad("appears twice".into()));
            }
            match (m.vertex, m.placement) {
                (Some(_), Some(p)) => return Err(bad(format!("has both a vertex and placement `{p:?}`: give one"))),
                (None, None) => return Err(bad("has neither a vertex nor a placement".into())),
                (None, Some(_)) if m.position_m.is_some() => return Err(bad("has a position_m but no vertex".into())),
                _ => {}
            }
            let Some(v) = m.vertex else { continue };
            let Some(p) = prim.positions_m.get(v) else {
                return Err(bad(format!("vertex {v} is out of range (the skin primitive has {} vertices)", prim.vertex_count())));
            };
            if let Some(q) = m.position_m {
                let d = (0..3).map(|k| (f64::from(p[k]) - q[k]).powi(2)).sum::<f64>().sqrt();
                if !(d <= POSITION_TOLERANCE_M) {
                    return Err(bad(format!(
                        "vertex {v} is at [{:.4}, {:.4}, {:.4}] m, {:.2} mm from the file's position_m: the file is for another mesh, \
                         or the vertex was edited without its position",
                        p[0],
                        p[1],
                        p[2],
                        d * 1000.0
                    )));
                }
            }
            if let Some(o) = owner.insert(reps[v], m.name.as_str()) {
                return Err(bad(format!("vertex {v} is marker `{o}`'s too (two markers on one vertex)")));
            }
        }
        Ok(())
    }

    /// The placement of `rig` on `mesh` (called `mesh_name`) as a rig file
    /// at `path`: every marker, on the skin with its vertex, off it with its placement.
    pub fn from_rig(rig: &Rig, mesh: &CpuMesh, mesh_name: &str, path: &Path) -> RigFile {
        let prim = &mesh.primitives[rig.skin_primitive];
        let mut markers: Vec<FileMarker> = rig
            .markers
            .iter()
            .map(|m| FileMarker {
                name: m.name.clone(),
                vertex: Some(m.vertex),
                position_m: Some(prim.positions_m[m.vertex].map(round_um)),
                placement: None,
            })
            .collect();
        markers.extend(rig.off_skin.iter().map(|m| FileMarker { name: m.name.clone(), vertex: None, position_m: None, placement: Some(m.kind) }));
        RigFile {
            version: RIG_FILE_VERSION,
            mesh: mesh_file_name(mesh_name),
            skin_primitive: rig.skin_primitive,
            skin_vertices: prim.vertex_count(),
            markers,
            path: path.to_owned(),
        }
    }

    /// Puts marker `name` on skin vertex `vertex` of `mesh` (adding it when absent).
    pub fn set_vertex(&mut self, name: &str, vertex: usize, mesh: &CpuMesh) {
        let position_m = mesh.primitives.get(self.skin_primitive).and_then(|p| p.positions_m.get(vertex)).map(|p| p.map(round_um));
        let entry = FileMarker { name: name.to_string(), vertex: Some(vertex), position_m, placement: None };
        match self.markers.iter_mut().find(|m| m.name == name) {
            Some(m) => *m = entry,
            None => self.markers.push(entry),
        }
    }

    /// The file's text: a comment line, then the TOML.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).expect("a rig file serialises");
        format!("# talkface rig file: where each marker of this corpus sits on the mesh (README: the rig file)\n{body}")
    }

    /// Writes the file to [`RigFile::path`] (a temporary file renamed over
    /// it; the `rig/` folder is made when missing).
    pub fn save(&self) -> Result<(), RigFileError> {
        let err = |error| RigFileError::Write { path: self.path.clone(), error };
        if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(err)?;
        }
        let text = self.to_toml();
        crate::io::write_atomic(&self.path, |w| std::io::Write::write_all(w, text.as_bytes())).map_err(err)
    }

    /// `rig` (the automatic placement on `mesh`) with this file's markers
    /// applied (see the module documentation).
    pub(crate) fn apply(&self, mut rig: Rig, mesh: &CpuMesh) -> Result<Rig, RigFileError> {
        self.check_entries(mesh)?;
        let bad = |name: &str, msg: String| RigFileError::Marker { path: self.path.clone(), name: name.to_string(), msg };
        if rig.skin_primitive != self.skin_primitive {
            return Err(RigFileError::WrongMesh {
                path: self.path.clone(),
                msg: format!("its skin primitive is {}, the rig's is {}", self.skin_primitive, rig.skin_primitive),
            });
        }
        let skin_pos = &mesh.primitives[rig.skin_primitive].positions_m;
        let t = rig.mesh_from_markers;
        let mut applied = Vec::new();
        for fm in &self.markers {
            let on = rig.markers.iter().position(|m| m.name == fm.name);
            let off = rig.off_skin.iter().position(|m| m.name == fm.name);
            match (fm.vertex, fm.placement, on, off) {
                (Some(v), _, Some(i), _) => {
                    let m = &mut rig.markers[i];
                    m.vertex = v;
                    m.site_m = skin_pos[v];
                    m.residual_m = dist(t.apply_point(m.neutral), skin_pos[v]);
                    m.named_site = true;
                }
                (Some(v), _, None, Some(j)) => {
                    let o = rig.off_skin.remove(j);
                    rig.markers.push(RigMarker {
                        name: o.name,
                        columns: o.columns,
                        vertex: v,
                        site_m: skin_pos[v],
                        neutral: o.neutral,
                        residual_m: dist(o.position_m, skin_pos[v]),
                        named_site: true,
                        site: o.site,
                    });
                }
                (None, Some(kind), Some(i), _) => {
                    let m = rig.markers.remove(i);
                    let position_m = t.apply_point(m.neutral);
                    rig.off_skin.push(OffSkinMarker { name: m.name, columns: m.columns, site: m.site, kind, neutral: m.neutral, position_m, distance_to_site_m: None });
                }
                (None, Some(kind), None, Some(j)) => rig.off_skin[j].kind = kind,
                _ => {
                    rig.notes.push(format!("rig file {}: marker `{}` is not among the rigged markers: ignored", self.path.display(), fm.name));
                    continue;
                }
            }
            applied.push(fm.name.clone());
        }
        if rig.markers.is_empty() {
            return Err(RigFileError::WrongMesh { path: self.path.clone(), msg: "takes every marker off the skin: nothing would drive the face".into() });
        }
        // Two markers on one (welded) vertex would make the interpolation singular.
        let reps = weld_representatives(skin_pos);
        let mut owner = std::collections::HashMap::new();
        for m in &rig.markers {
            if let Some(o) = owner.insert(reps[m.vertex], m.name.clone()) {
                return Err(bad(&m.name, format!("its vertex {} is marker `{o}`'s (placed automatically) too", m.vertex)));
            }
        }
        rig.markers.sort_by_key(|m| m.columns[0]);
        rig.notes.push(format!("rig file {}: {} placed from it ({})", self.path.display(), applied.len(), applied.join(", ")));
        let automatic = std::mem::replace(&mut rig.method, RigMethod::Cloud);
        rig.method = RigMethod::RigFile { path: self.path.clone(), markers: applied, automatic: Box::new(automatic) };
        Ok(rig)
    }
}

fn dist(a: [f64; 3], b: [f32; 3]) -> f64 {
    (0..3).map(|k| (a[k] - f64::from(b[k])).powi(2)).sum::<f64>().sqrt()
}

impl RigOptions {
    /// The one way a corpus's rig finds its rig file: with `use_file` and a
    /// corpus ([`RigOptions::for_corpus`]), `<corpus>/rig/<mesh stem>.toml`
    /// when it exists, loaded and checked against `mesh`; else the options
    /// as they are. Every caller (`talkface rig`, `render`, the viewer and
    /// its export) builds its rig through this.
    pub fn with_rig_file(mut self, mesh: &CpuMesh, mesh_name: &str, use_file: bool) -> Result<RigOptions, RigFileError> {
        self.rig_file = None;
        let Some(root) = self.corpus_root.as_ref().filter(|_| use_file) else { return Ok(self) };
        let path = rig_file_path(root, mesh_name);
        if path.is_file() {
            self.rig_file = Some(RigFile::load(&path, mesh, mesh_name)?);
        }
        Ok(self)
    }
}

