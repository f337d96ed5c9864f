//! Marker sites and landmarks on a face mesh: the TOML format of
//! `../shared/meshes/ict-face/landmarks.toml`.
//!
//! ```toml
//! [meta]
//! glb = "face.glb"        # the mesh file, relative to this file (optional)
//! mesh = 0                # glTF mesh index (optional, default 0)
//! primitive = 0           # primitive the vertex indices refer to (default 0)
//! primitive_part = "skin" # its name (optional)
//! units = "m"             # m, cm or mm: the unit of `position`
//!
//! [[marker]]              # a motion-capture marker site
//! name = "chin_lower"
//! region = "chin"
//! vertex = 966            # vertex index in that primitive
//! position = [0.0, -0.07567, 0.10432]
//! # primitive = 0         # optional, overrides meta.primitive
//! # aliases = ["CHIN2"]   # optional: other marker names for this site (any case)
//!
//! [[landmark]]            # optional, e.g. iBUG-68 points (same keys, `ibug` instead of `region`)
//! ```
//!
//! Other tables (`[[primitive]]` notes and the like) are ignored.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::mesh::{CpuMesh, MeshError};

/// A marker site: where a motion-capture marker sits on the mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub name: String,
    /// Region it is scored in (chin, upper_lip, lower_lip, lip_corner, cheek, ...).
    pub region: String,
    /// Primitive index within the flattened [`CpuMesh`].
    pub primitive: usize,
    /// Vertex index within that primitive.
    pub vertex: usize,
    /// Neutral position in metres.
    pub position_m: [f32; 3],
    /// Other marker names that mean this site (matched in any case).
    pub aliases: Vec<String>,
}

/// A landmark (e.g. iBUG-68) on the mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmark {
    pub name: String,
    pub ibug: Option<u32>,
    pub primitive: usize,
    pub vertex: usize,
    pub position_m: [f32; 3],
    /// Other marker names that mean this site (matched in any case).
    pub aliases: Vec<String>,
}

/// A parsed landmarks file.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmarks {
    pub path: PathBuf,
    /// `meta.glb`: the mesh file the indices refer to, relative to `path`.
    pub glb: Option<String>,
    pub mesh: usize,
    pub primitive: usize,
    pub primitive_part: Option<String>,
    /// Unit of the positions in the file (they are converted to metres).
    pub units: String,
    pub markers: Vec<Marker>,
    pub landmarks: Vec<Landmark>,
}

#[derive(Deserialize)]
struct RawFile {
    meta: Spanned<RawMeta>,
    #[serde(default)]
    marker: Vec<Spanned<RawSite>>,
    #[serde(default)]
    landmark: Vec<Spanned<RawSite>>,
}

#[derive(Deserialize)]
struct RawMeta {
    glb: Option<String>,
    #[serde(default)]
    mesh: usize,
    #[serde(default)]
    primitive: usize,
    primitive_part: Option<String>,
    units: String,
}

#[derive(Deserialize)]
struct RawSite {
    name: String,
    region: Option<String>,
    ibug: Option<u32>,
    primitive: Option<usize>,
    vertex: usize,
    position: Vec<f64>,
    #[serde(default)]
    aliases: Vec<String>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().trim().replace('\n', " ");
    match e.span() {
        Some(span) => format!("line {}: {msg}", line_of(text, span.start)),
        None => msg,
    }
}

/// Metres per unit of a units name.
pub fn unit_scale(units: &str) -> Option<f64> {
    match units {
        "m" => Some(1.0),
        "cm" => Some(0.01),
        "mm" => Some(0.001),
        _ => None,
    }
}

impl Landmarks {
    /// Reads and checks a landmarks file: UTF-8 text, TOML syntax, `[meta]` with `units`
    /// (m, cm or mm), every site with a name, a vertex and a 3-number finite
    /// position, markers with a region, names unique within each list.
    pub fn load(path: &Path) -> Result<Landmarks, MeshError> {
        let bytes = std::fs::read(path).map_err(|e| MeshError::io(path, e))?;
        let text = std::str::from_utf8(&bytes).map_err(|e| MeshError::Landmarks {
            path: path.to_path_buf(),
            msg: crate::io::not_utf8_message(&bytes, &e),
        })?;
        Self::parse(text, path)
    }

    /// [`Landmarks::load`] of text already read; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Landmarks, MeshError> {
        let err = |msg: String| MeshError::Landmarks { path: path.to_path_buf(), msg };
        let raw: RawFile = toml::from_str(text).map_err(|e| err(toml_message(text, &e)))?;
        let meta_line = line_of(text, raw.meta.span().start);
        let meta = raw.meta.into_inner();
        let scale = unit_scale(&meta.units)
            .ok_or_else(|| err(format!("line {meta_line}: units = \"{}\": expected m, cm or mm", meta.units)))?;
        let mut markers: Vec<Marker> = Vec::new();
        let mut landmarks: Vec<Landmark> = Vec::new();
        for (kind, list) in [("marker", raw.marker), ("landmark", raw.landmark)] {
            for s in list {
                let line = line_of(text, s.span().start);
                let s = s.into_inner();
                if s.name.trim().is_empty() {
                    return Err(err(format!("line {line}: {kind} with an empty name")));
                }
                if s.position.len() != 3 || s.position.iter().any(|v| !v.is_finite()) {
                    return Err(err(format!("line {line}: {kind} `{}`: position must be 3 finite numbers", s.name)));
                }
                let position_m = [0, 1, 2].map(|k| (s.position[k] * scale) as f32);
                if let Some(a) = s.aliases.iter().find(|a| a.trim().is_empty() || a.eq_ignore_ascii_case(&s.name)) {
                    return Err(err(format!("line {line}: {kind} `{}`: alias `{a}` is empty or its own name", s.name)));
                }
                let aliases = s.aliases;
                let primitive = s.primitive.unwrap_or(meta.primitive);
                if kind == "marker" {
                    let region = s
                        .region
                        .filter(|r| !r.trim().is_empty())
                        .ok_or_else(|| err(format!("line {line}: marker `{}` has no region", s.name)))?;
                    if markers.iter().any(|m| m.name == s.name) {
                        return Err(err(format!("line {line}: marker `{}` appears twice", s.name)));
                    }
                    markers.push(Marker { name: s.name, region, primitive, vertex: s.vertex, position_m, aliases });
                } else {
                    if landmarks.iter().any(|m| m.name == s.name) {
                        return Err(err(format!("line {line}: landmark `{}` appears twice", s.name)));
                    }
                    landmarks.push(Landmark { name: s.name, ibug: s.ibug, primitive, vertex: s.vertex, position_m, aliases });
                }
            }
        }
        Ok(Landmarks {
            path: path.to_path_buf(),
            glb: meta.glb,
            mesh: meta.mesh,
            primitive: meta.primitive,
            primitive_part: meta.primitive_part,
            units: meta.units,
            markers,
            landmarks,
        })
    }

    /// A marker by name.
    pub fn marker(&self, name: &str) -> Option<&Marker> {
        self.markers.iter().find(|m| m.name == name)
    }

    /// The mesh file named by `meta.glb`, resolved against this file's folder.
    pub fn mesh_path(&self) -> Option<PathBuf> {
        self.glb.as_ref().map(|g| self.path.parent().unwrap_or(Path::new("")).join(g))
    }

    /// Checks every marker and landmark against `mesh`: the primitive and
    /// vertex exist and the vertex lies within `tolerance_m` of `position`.
    pub fn check_against(&self, mesh: &CpuMesh, tolerance_m: f32) -> Result<(), MeshError> {
        let err = |msg: String| MeshError::Landmarks { path: self.path.clone(), msg };
        let sites = self
            .markers
            .iter()
            .map(|m| ("marker", &m.name, m.primitive, m.vertex, m.position_m))
            .chain(self.landmarks.iter().map(|m| ("landmark", &m.name, m.primitive, m.vertex, m.position_m)));
        for (kind, name, prim, vertex, pos) in sites {
            let p = mesh
                .primitives
                .get(prim)
                .ok_or_else(|| err(format!("{kind} `{name}`: primitive {prim} does not exist ({} primitives)", mesh.primitives.len())))?;
            let v = p.positions_m.get(vertex).ok_or_else(|| {
                err(format!("{kind} `{name}`: vertex {vertex} is out of range (primitive {prim} has {})", p.positions_m.len()))
            })?;
            let d = ((v[0] - pos[0]).powi(2) + (v[1] - pos[1]).powi(2) + (v[2] - pos[2]).powi(2)).sqrt();
            if d > tolerance_m {
                return Err(err(format!(
                    "{kind} `{name}`: vertex {vertex} is at {v:?}, {:.2} mm from the file's position {pos:?}",
                    d * 1000.0
                )));
            }
        }
        Ok(())
    }

    /// The file in the same format (positions in metres, 5 decimals as in
    /// the ICT file, or more when `precise`), with `header` as leading comment lines.
    pub fn to_toml_string(&self, header: &str, precise: bool) -> String {
        let mut s = String::new();
        for line in header.lines() {
            s.push_str(&format!("# {line}\n").replace("# \n", "#\n"));
        }
        if !header.is_empty() {
            s.push('\n');
        }
        s.push_str("[meta]\n");
        if let Some(g) = &self.glb {
            s.push_str(&format!("glb = {}\n", toml_str(g)));
        }
        s.push_str(&format!("mesh = {}\nprimitive = {}\n", self.mesh, self.primitive));
        if let Some(p) = &self.primitive_part {
            s.push_str(&format!("primitive_part = {}\n", toml_str(p)));
        }
        s.push_str("units = \"m\"\n");
        let fmt = |p: [f32; 3]| {
            let f = |v: f32| if precise { format!("{v:.7}") } else { format!("{v:.5}") };
            format!("[{}, {}, {}]", f(p[0]), f(p[1]), f(p[2]))
        };
        for l in &self.landmarks {
            s.push_str("\n[[landmark]]\n");
            if let Some(i) = l.ibug {
                s.push_str(&format!("ibug = {i}\n"));
            }
            s.push_str(&format!("name = {}\n", toml_str(&l.name)));
            push_aliases(&mut s, &l.aliases);
            if l.primitive != self.primitive {
                s.push_str(&format!("primitive = {}\n", l.primitive));
            }
            s.push_str(&format!("vertex = {}\nposition = {}\n", l.vertex, fmt(l.position_m)));
        }
        for m in &self.markers {
            s.push_str("\n[[marker]]\n");
            s.push_str(&format!("name = {}\nregion = {}\n", toml_str(&m.name), toml_str(&m.region)));
            push_aliases(&mut s, &m.aliases);
            if m.primitive != self.primitive {
                s.push_str(&format!("primitive = {}\n", m.primitive));
            }
            s.push_str(&format!("vertex = {}\nposition = {}\n", m.vertex, fmt(m.position_m)));
        }
        s
    }
}

fn push_aliases(s: &mut String, aliases: &[String]) {
    if !aliases.is_empty() {
        let list: Vec<String> = aliases.iter().map(|a| toml_str(a)).collect();
        s.push_str(&format!("aliases = [{}]\n", list.join(", ")));
    }
}

fn toml_str(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_utf8_landmarks_are_a_landmarks_error_with_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("face.landmarks.toml");
        std::fs::write(&p, b"[meta]\nunits = \"m\"\n[[marker]]\nname = \"l\xe8vre\"\n").unwrap();
        let e = Landmarks::load(&p).unwrap_err();
        assert!(matches!(e, MeshError::Landmarks { .. }), "{e:?}");
        assert!(e.to_string().ends_with("face.landmarks.toml: line 4: not UTF-8 text (byte 40 is 0xe8)"), "{e}");
    }
}
