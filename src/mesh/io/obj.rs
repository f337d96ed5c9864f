//! Wavefront OBJ import: a neutral head plus blendshape OBJs sharing its
//! topology, into a [`CpuMesh`] with morph targets.
//!
//! Read: `v x y z [r g b]` (vertex colours when every `v` has them), `vt u v`,
//! `vn x y z`, `f` with `v`, `v/vt`, `v//vn` and `v/vt/vn` corners (1-based or
//! negative = relative), polygons of any size (fan-triangulated), `usemtl`
//! (one primitive per material name, in order of first use). `o`, `g`, `s`,
//! `mtllib`, `l`, `p` and unknown statements are ignored. Vertices are split
//! where a position is used with different UVs or normals (as in ICT-FaceKit's
//! glTF); normals are the file's when every corner has one, otherwise smooth
//! area-weighted normals over the original positions (so UV seams do not show).
//! UV v is flipped (glTF's v runs down). Blendshape files need the same number
//! of `v` lines; a target's deltas are (shape − neutral) × unit scale and its
//! normal deltas the change of the smooth normals.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::mesh::{CpuMesh, Material, MeshError, MorphTarget, Primitive, smooth_normals};

/// Length unit of an OBJ file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Units {
    #[default]
    M,
    Cm,
    Mm,
}

impl Units {
    /// Metres per unit.
    pub fn scale(self) -> f32 {
        match self {
            Units::M => 1.0,
            Units::Cm => 0.01,
            Units::Mm => 0.001,
        }
    }
}

impl std::str::FromStr for Units {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "m" => Ok(Units::M),
            "cm" => Ok(Units::Cm),
            "mm" => Ok(Units::Mm),
            _ => Err(format!("`{s}`: expected m, cm or mm")),
        }
    }
}

/// A corner of a face: indices (0-based) into the file's v, vt and vn lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct Corner {
    v: usize,
    vt: Option<usize>,
    vn: Option<usize>,
}

/// The parsed contents of an OBJ file.
#[derive(Debug, Clone, Default)]
pub struct ObjData {
    pub positions: Vec<[f64; 3]>,
    pub colors: Vec<[f64; 3]>,
    pub uvs: Vec<[f64; 2]>,
    pub normals: Vec<[f64; 3]>,
    /// Material (usemtl) names; faces refer to them by index.
    pub materials: Vec<String>,
    faces: Vec<(usize, Vec<Corner>, usize)>,
}

impl ObjData {
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }
}

fn parse_floats<const N: usize>(words: &[&str], path: &Path, line: usize, what: &str, allow_more: bool) -> Result<[f64; N], MeshError> {
    let bad = |msg: String| MeshError::Obj { path: path.to_path_buf(), line, msg };
    if words.len() < N || (!allow_more && words.len() > N + 1) {
        return Err(bad(format!("`{what}` needs {N} numbers, found {}", words.len())));
    }
    let mut out = [0.0; N];
    for k in 0..N {
        let v: f64 = words[k].parse().map_err(|_| bad(format!("`{what}`: `{}` is not a number", words[k])))?;
        if !v.is_finite() {
            return Err(bad(format!("`{what}`: `{}` is not finite", words[k])));
        }
        out[k] = v;
    }
    Ok(out)
}

/// A face corner as written: v, vt, vn (1-based, negative = relative).
type RawCorner = (i64, Option<i64>, Option<i64>);
/// (line, corners as written, material, counts of v / vt / vn so far)
type RawFace = (usize, Vec<RawCorner>, usize, [usize; 3]);

/// Parses OBJ text; `path` names it in errors.
pub fn parse_obj(text: &str, path: &Path) -> Result<ObjData, MeshError> {
    let mut d = ObjData::default();
    let mut material = 0usize;
    let mut colors_ok = true;
    let mut raw_faces: Vec<RawFace> = Vec::new();
    let mut material_index: HashMap<String, usize> = HashMap::new();
    for (i, raw_line) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw_line.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let mut words = content.split_whitespace();
        let key = words.next().unwrap_or("");
        let rest: Vec<&str> = words.collect();
        match key {
            "v" => {
                d.positions.push(parse_floats::<3>(&rest, path, line, "v", true)?);
                if rest.len() >= 6 {
                    d.colors.push(parse_floats::<3>(&rest[3..], path, line, "v colour", true)?);
                } else {
                    colors_ok = false;
                }
            }
            "vt" => d.uvs.push(parse_floats::<2>(&rest, path, line, "vt", true)?),
            "vn" => d.normals.push(parse_floats::<3>(&rest, path, line, "vn", false)?),
            "f" => {
                let corners = parse_face(&rest, &|msg| MeshError::Obj { path: path.to_path_buf(), line, msg })?;
                raw_faces.push((line, corners, material, [d.positions.len(), d.uvs.len(), d.normals.len()]));
            }
            "usemtl" => material = material_id(&mut material_index, &mut d.materials, rest.join(" ")),
            _ => {}
        }
    }
    if !colors_ok {
        d.colors.clear();
    }
    if d.materials.is_empty() {
        d.materials.push(String::new());
    }
    let totals = [d.positions.len(), d.uvs.len(), d.normals.len()];
    for (line, corners, mat, counts) in raw_faces {
        let cs = resolve_face(corners, counts, totals, &|msg| MeshError::Obj { path: path.to_path_buf(), line, msg })?;
        d.faces.push((line, cs, mat));
    }
    Ok(d)
}

/// The index of material `name`, added to `materials` when new.
fn material_id(index: &mut HashMap<String, usize>, materials: &mut Vec<String>, name: String) -> usize {
    match index.get(&name) {
        Some(&i) => i,
        None => {
            index.insert(name.clone(), materials.len());
            materials.push(name);
            materials.len() - 1
        }
    }
}

/// The corners of an `f` line (3 or more `v`, `v/vt`, `v//vn` or `v/vt/vn`).
fn parse_face(words: &[&str], bad: &dyn Fn(String) -> MeshError) -> Result<Vec<RawCorner>, MeshError> {
    if words.len() < 3 {
        return Err(bad(format!("a face needs at least 3 corners, found {}", words.len())));
    }
    let mut corners = Vec::with_capacity(words.len());
    for w in words {
        let parts: Vec<&str> = w.split('/').collect();
        if parts.len() > 3 {
            return Err(bad(format!("face corner `{w}` has more than v/vt/vn")));
        }
        let num = |s: &str, what: &str| -> Result<Option<i64>, MeshError> {
            if s.is_empty() {
                return Ok(None);
            }
            let v: i64 = s.parse().map_err(|_| bad(format!("face corner `{w}`: {what} index `{s}` is not an integer")))?;
            if v == 0 {
                return Err(bad(format!("face corner `{w}`: {what} index 0 (OBJ indices start at 1)")));
            }
            Ok(Some(v))
        };
        let v = num(parts[0], "vertex")?.ok_or_else(|| bad(format!("face corner `{w}` has no vertex index")))?;
        let vt = match parts.get(1) {
            Some(s) => num(s, "texture")?,
            None => None,
        };
        let vn = match parts.get(2) {
            Some(s) => num(s, "normal")?,
            None => None,
        };
        corners.push((v, vt, vn));
    }
    Ok(corners)
}

/// 0-based corners: positive indices count from the file's start, negative
/// ones back from `counts` (the v / vt / vn defined before the face); each
/// must be below `totals`.
fn resolve_face(corners: Vec<RawCorner>, counts: [usize; 3], totals: [usize; 3], bad: &dyn Fn(String) -> MeshError) -> Result<Vec<Corner>, MeshError> {
    let resolve = |i: i64, k: usize, what: &str| -> Result<usize, MeshError> {
        let idx = if i > 0 { i - 1 } else { counts[k] as i64 + i };
        if idx < 0 || idx as usize >= totals[k] {
            return Err(bad(format!("{what} index {i} is out of range ({} defined)", if i > 0 { totals[k] } else { counts[k] })));
        }
        Ok(idx as usize)
    };
    let mut cs = Vec::with_capacity(corners.len());
    for (v, vt, vn) in corners {
        cs.push(Corner {
            v: resolve(v, 0, "vertex")?,
            vt: vt.map(|t| resolve(t, 1, "texture")).transpose()?,
            vn: vn.map(|n| resolve(n, 2, "normal")).transpose()?,
        });
    }
    Ok(cs)
}

/// Reads and parses an OBJ file.
pub fn read_obj(path: &Path) -> Result<ObjData, MeshError> {
    let bytes = crate::mesh::io::gltf::read_limited(path, crate::mesh::io::gltf::ImportLimits::default().max_file_bytes)
        .map_err(|e| match e {
            MeshError::Gltf { path, msg } => MeshError::ObjFile { path, msg },
            other => other,
        })?;
    let text = String::from_utf8_lossy(&bytes);
    parse_obj(&text, path)
}

/// Imports `neutral` with blendshapes `(name, file)` as morph targets,
/// scaling positions by `units` to metres.
pub fn import_obj(neutral: &Path, morphs: &[(String, PathBuf)], units: Units) -> Result<CpuMesh, MeshError> {
    let base = read_obj(neutral)?;
    let mut shapes = Vec::with_capacity(morphs.len());
    for (name, file) in morphs {
        if name.trim().is_empty() {
            return Err(MeshError::Usage(format!("{}: morph target with an empty name", file.display())));
        }
        if morphs.iter().filter(|(n, _)| n == name).count() > 1 {
            return Err(MeshError::Usage(format!("morph target `{name}` is given twice")));
        }
        let s = read_obj(file)?;
        if s.positions.len() != base.positions.len() {
            return Err(MeshError::ObjFile {
                path: file.clone(),
                msg: format!(
                    "blendshape `{name}` has {} vertices but {} has {}: it must share the neutral topology",
                    s.positions.len(),
                    neutral.display(),
                    base.positions.len()
                ),
            });
        }
        shapes.push(s);
    }
    let name = neutral.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "mesh".into());
    build_mesh(&base, &shapes, morphs.iter().map(|(n, _)| n.clone()).collect(), units.scale(), &name)
        .map_err(|msg| MeshError::ObjFile { path: neutral.to_path_buf(), msg })
}

fn build_mesh(base: &ObjData, shapes: &[ObjData], target_names: Vec<String>, scale: f32, name: &str) -> Result<CpuMesh, String> {
    if base.faces.is_empty() {
        return Err("no faces (`f` lines)".into());
    }
    let scale64 = f64::from(scale);
    let to32 = |p: [f64; 3]| p.map(|x| (x * scale64) as f32);
    // Smooth normals over the original positions (neutral and each shape).
    let tris_by_v: Vec<u32> = base
        .faces
        .iter()
        .flat_map(|(_, c, _)| (1..c.len() - 1).flat_map(move |i| [c[0].v as u32, c[i].v as u32, c[i + 1].v as u32]))
        .collect();
    let neutral32: Vec<[f32; 3]> = base.positions.iter().map(|&p| to32(p)).collect();
    let shape32: Vec<Vec<[f32; 3]>> = shapes.iter().map(|s| s.positions.iter().map(|&p| to32(p)).collect()).collect();
    let v = VertexData {
        smooth_neutral: smooth_normals(&neutral32, &tris_by_v),
        smooth_shapes: shape32.iter().map(|p| smooth_normals(p, &tris_by_v)).collect(),
        neutral32,
        shape32,
        file_normals: base.faces.iter().all(|(_, c, _)| c.iter().all(|k| k.vn.is_some())),
        has_uv: base.faces.iter().all(|(_, c, _)| c.iter().all(|k| k.vt.is_some())),
    };
    let mut mesh = CpuMesh { name: name.to_string(), default_weights: vec![0.0; target_names.len()], target_names, ..Default::default() };
    // The faces of each material, in file order (one pass, whatever the number of materials).
    let mut faces_of: Vec<Vec<&Vec<Corner>>> = vec![Vec::new(); base.materials.len()];
    for (_, c, m) in &base.faces {
        faces_of[*m].push(c);
    }
    for (mat_name, faces) in base.materials.iter().zip(faces_of) {
        if faces.is_empty() {
            continue;
        }
        let pname = if mat_name.is_empty() { name.to_string() } else { mat_name.clone() };
        mesh.primitives.push(v.primitive(base, &faces, pname));
    }
    mesh.validate().map_err(|e| e.to_string())?;
    Ok(mesh)
}

/// Per file vertex: neutral and shape positions (metres) and their smooth
/// normals; whether every corner has a normal and a texture coordinate.
struct VertexData {
    neutral32: Vec<[f32; 3]>,
    smooth_neutral: Vec<[f32; 3]>,
    shape32: Vec<Vec<[f32; 3]>>,
    smooth_shapes: Vec<Vec<[f32; 3]>>,
    file_normals: bool,
    has_uv: bool,
}

/// The distinct corners of `faces` (v, and vt / vn where every corner has
/// them) in order of first use, and the fan triangulation over them.
fn weld_corners(faces: &[&Vec<Corner>], has_uv: bool, file_normals: bool) -> (Vec<Corner>, Vec<u32>) {
    let mut map: HashMap<Corner, u32> = HashMap::new();
    let mut corners: Vec<Corner> = Vec::new();
    let mut indices = Vec::new();
    for f in faces {
        let ids: Vec<u32> = f
            .iter()
            .map(|c| {
                let key = Corner { v: c.v, vt: if has_uv { c.vt } else { None }, vn: if file_normals { c.vn } else { None } };
                *map.entry(key).or_insert_with(|| {
                    corners.push(key);
                    (corners.len() - 1) as u32
                })
            })
            .collect();
        for i in 1..ids.len() - 1 {
            indices.extend_from_slice(&[ids[0], ids[i], ids[i + 1]]);
        }
    }
    (corners, indices)
}

impl VertexData {
    /// The primitive of one material's faces.
    fn primitive(&self, base: &ObjData, faces: &[&Vec<Corner>], pname: String) -> Primitive {
        let (corners, indices) = weld_corners(faces, self.has_uv, self.file_normals);
        let positions_m: Vec<[f32; 3]> = corners.iter().map(|c| self.neutral32[c.v]).collect();
        let normals: Vec<[f32; 3]> = corners
            .iter()
            .map(|c| match c.vn {
                Some(n) => crate::mesh::normalize_or(base.normals[n].map(|x| x as f32), self.smooth_neutral[c.v]),
                None => self.smooth_neutral[c.v],
            })
            .collect();
        let uvs = self.has_uv.then(|| {
            corners
                .iter()
                .map(|c| {
                    let t = base.uvs[c.vt.unwrap_or(0)];
                    [t[0] as f32, 1.0 - t[1] as f32]
                })
                .collect()
        });
        let colors = (!base.colors.is_empty()).then(|| {
            corners.iter().map(|c| {
                let k = base.colors[c.v];
                [k[0] as f32, k[1] as f32, k[2] as f32, 1.0]
            }).collect()
        });
        let targets = self.shape32.iter().zip(&self.smooth_shapes).map(|(sp, sn)| self.target(&corners, sp, sn)).collect();
        let material = Material { name: pname.clone(), base_color: [0.8, 0.6, 0.5, 1.0], roughness: 0.6, metallic: 0.0, double_sided: false };
        Primitive { name: pname, positions_m, normals, uvs, colors, indices, material, targets }
    }

    /// A blendshape as deltas at the corners (normal deltas under 1e-5 are zero).
    fn target(&self, corners: &[Corner], sp: &[[f32; 3]], sn: &[[f32; 3]]) -> MorphTarget {
        MorphTarget {
            position_deltas_m: corners.iter().map(|c| crate::mesh::sub3(sp[c.v], self.neutral32[c.v])).collect(),
            normal_deltas: Some(
                corners
                    .iter()
                    .map(|c| {
                        let d = crate::mesh::sub3(sn[c.v], self.smooth_neutral[c.v]);
                        if d.iter().all(|x| x.abs() < 1e-5) { [0.0; 3] } else { d }
                    })
                    .collect(),
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Negative indices count back from the elements defined before the
    /// face; out of range is an error saying how many there are.
    #[test]
    fn face_indices_resolve_relative_and_absolute() {
        let bad = |msg: String| MeshError::Usage(msg);
        let cs = resolve_face(vec![(1, None, None), (-1, Some(-2), None), (3, None, Some(1))], [2, 2, 1], [4, 2, 1], &bad).unwrap();
        assert_eq!(cs[0], Corner { v: 0, vt: None, vn: None });
        assert_eq!(cs[1], Corner { v: 1, vt: Some(0), vn: None });
        assert_eq!(cs[2], Corner { v: 2, vt: None, vn: Some(0) });
        let e = resolve_face(vec![(5, None, None)], [2, 0, 0], [4, 0, 0], &bad).unwrap_err();
        assert_eq!(e.to_string(), "vertex index 5 is out of range (4 defined)");
        assert_eq!(parse_face(&["1/2/3", "2//1", "3"], &bad).unwrap(), vec![(1, Some(2), Some(3)), (2, None, Some(1)), (3, None, None)]);
        assert!(parse_face(&["1", "2"], &bad).is_err());
        let mut index = HashMap::new();
        let mut names = Vec::new();
        assert_eq!([material_id(&mut index, &mut names, "a".into()), material_id(&mut index, &mut names, "b".into()), material_id(&mut index, &mut names, "a".into())], [0, 1, 0]);
    }

    /// Corners shared between faces are one vertex; a quad is two triangles (a fan).
    #[test]
    fn welded_corners_and_fan() {
        let c = |v| Corner { v, vt: None, vn: None };
        let quad = vec![c(0), c(1), c(2), c(3)];
        let tri = vec![c(2), c(1), c(4)];
        let (corners, indices) = weld_corners(&[&quad, &tri], false, false);
        assert_eq!(corners.len(), 5);
        assert_eq!(indices, vec![0, 1, 2, 0, 2, 3, 2, 1, 4]);
    }

    /// Found by review, confirmed by timing: 50,000 `usemtl` names (a 1 MB
    /// file) took 7.6 s to import, each name searched among all the earlier
    /// ones and each material scanning every face.
    #[test]
    fn many_materials_are_linear() {
        let mut text = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\n");
        for i in 0..200_000 {
            text.push_str(&format!("usemtl m{i}\nf 1 2 3\n"));
        }
        text.push_str("usemtl m7\nf 3 2 1\n");
        let t0 = std::time::Instant::now();
        let d = parse_obj(&text, Path::new("t.obj")).unwrap();
        let m = build_mesh(&d, &[], vec![], 1.0, "t").unwrap();
        assert!(t0.elapsed().as_secs_f64() < 5.0, "{:?}", t0.elapsed());
        assert_eq!(d.materials.len(), 200_000);
        assert_eq!(m.primitives.len(), 200_000);
        assert_eq!(m.primitives[7].name, "m7");
        assert_eq!(m.primitives[7].indices, vec![0, 1, 2, 2, 1, 0]);
    }

    #[test]
    fn negative_indices_and_quads() {
        let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n";
        let d = parse_obj(text, Path::new("t.obj")).unwrap();
        let m = build_mesh(&d, &[], vec![], 1.0, "t").unwrap();
        assert_eq!(m.primitives[0].indices, vec![0, 1, 2, 0, 2, 3]);
        assert_eq!(m.primitives[0].normals[0], [0.0, 0.0, 1.0]);
        let e = parse_obj("v 0 0 0\nf 1 2 x\n", Path::new("t.obj")).unwrap_err().to_string();
        assert!(e.contains("t.obj, line 2"), "{e}");
    }
}
