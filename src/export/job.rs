//! One export from motion in memory: what `talkface export` and the
//! viewer's File menu both run. The callers load the motion (a model's
//! smoothed estimate, or measured tracks) and the face; [`write`] makes the
//! file and returns notes for the user.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::DMatrix;

use super::arkit::{self, ArkitCurves};
use super::gltf_anim::{self, AnimatedMesh, BasisRow};
use super::{ExportError, Motion, markers};
use crate::animate::blendshapes::BlendPoser;
use crate::animate::rig::{MarkerLayout, RigOptions};
use crate::animate::{Animator, DeformMode, Pose};
use crate::corpus::Track;
use crate::corpus::blendshapes::Override;
use crate::mesh::CpuMesh;
use crate::mesh::io::gltf::ExportOptions;
use crate::mesh::io::landmarks::Landmarks;
use crate::model::FaceModel;

/// The export formats. All but [`Format::Mp4`] are made from motion alone
/// by [`write`]; the video is rendered above the core (the CLI's `render`,
/// the viewer's export panel), its face posed by [`video_animator`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Glb,
    ArkitCsv,
    ArkitJson,
    C3d,
    Trc,
    Npy,
    Mp4,
}

impl Format {
    pub const ALL: [Format; 7] = [Format::Glb, Format::ArkitCsv, Format::ArkitJson, Format::C3d, Format::Trc, Format::Npy, Format::Mp4];
    /// The name `--format` takes.
    pub fn name(self) -> &'static str {
        match self {
            Format::Glb => "glb",
            Format::ArkitCsv => "arkit-csv",
            Format::ArkitJson => "arkit-json",
            Format::C3d => "c3d",
            Format::Trc => "trc",
            Format::Npy => "npy",
            Format::Mp4 => "mp4",
        }
    }
    /// The file extension of its output.
    pub fn extension(self) -> &'static str {
        match self {
            Format::ArkitCsv => "csv",
            Format::ArkitJson => "json",
            f => f.name(),
        }
    }
    /// True when the format poses a face (needs [`Request::face`]).
    pub fn needs_face(self) -> bool {
        matches!(self, Format::Glb | Format::ArkitCsv | Format::ArkitJson | Format::Mp4)
    }
}

/// The face the motion is put on: the mesh, its marker sites, its name
/// for messages, and how markers land on it (a corpus's orientation,
/// `[markers]` and rig file) or how blendshape channels map to its targets.
#[derive(Debug, Clone)]
pub struct Face {
    pub mesh: CpuMesh,
    pub landmarks: Option<Landmarks>,
    pub name: String,
    pub rig_options: RigOptions,
    pub blendshapes: BTreeMap<String, Override>,
}

/// What to export.
pub struct Request<'a> {
    pub motion: &'a Motion,
    /// The model, when the motion is its estimate (its PCA modes become
    /// the glTF's targets, its mean face the neutral).
    pub model: Option<&'a FaceModel>,
    pub deform: DeformMode,
    /// Called with (frames done, frames) during the per-frame work.
    pub progress: &'a (dyn Fn(usize, usize) + Sync),
}

/// Writes `format` of the request to `path` (atomically); the notes say
/// what the file holds and where it differs from talkface's own face.
pub fn write(req: &Request, face: Option<&Face>, format: Format, path: &Path) -> Result<Vec<String>, ExportError> {
    req.motion.check()?;
    let mut notes = Vec::new();
    let face = || face.ok_or_else(|| ExportError::Usage(format!("--format {} needs a face mesh", format.name())));
    match format {
        Format::C3d => markers::write_c3d(req.motion, path)?,
        Format::Trc => markers::write_trc(req.motion, path)?,
        Format::Npy => markers::write_npy(req.motion, path)?,
        Format::Mp4 => return Err(ExportError::Usage("--format mp4 is rendered (talkface render --all --out X.mp4), not written from motion alone".into())),
        Format::Glb => {
            let animated = animated_mesh(face()?, req, &mut notes)?;
            let bytes = gltf_anim::to_glb(&animated, &ExportOptions::default())?;
            crate::io::write_bytes_atomic(path, &bytes).map_err(|error| ExportError::Io { path: path.to_path_buf(), error })?;
            notes.insert(0, animated.how);
        }
        Format::ArkitCsv | Format::ArkitJson => {
            let curves = arkit_curves(face()?, req)?;
            if format == Format::ArkitCsv {
                arkit::write_live_link_csv(&curves, path)?;
            } else {
                arkit::write_a2f_json(&curves, &req.motion.source, path)?;
            }
            let n = curves.present.iter().filter(|&&p| p).count();
            notes.push(format!("{n} of the 52 ARKit shapes from the mesh's targets (the others 0)"));
        }
    }
    (req.progress)(req.motion.frames(), req.motion.frames());
    Ok(notes)
}

fn is_blendshape_motion(src: &Request) -> bool {
    crate::corpus::blendshapes::is_weight_units(&src.motion.units)
}

/// An animator for the motion's markers on the face (the corpus's
/// orientation, `[markers]` and rig file apply as in `render`).
fn animator(face: &Face, src: &Request, mode: DeformMode) -> Result<(Animator, Vec<f64>), ExportError> {
    let (mesh, landmarks, mesh_name) = (face.mesh.clone(), face.landmarks.as_ref(), face.name.as_str());
    let (layout, neutral) = match src.model {
        Some(m) => (MarkerLayout::from_model(m)?, MarkerLayout::from_model(m)?.model_mean(m)?),
        _ => {
            let track = Track::from_columns(PathBuf::new(), src.motion.times_s.clone(), src.motion.columns.clone(), src.motion.data.clone());
            let layout = MarkerLayout::from_track(&track, Some(src.motion.units.as_str()))?;
            let neutral = layout.mean_frame(&track.data)?;
            (layout, neutral)
        }
    };
    let mut origin = vec![0.0; layout.width];
    for (c, n) in layout.columns.iter().zip(&neutral) {
        for k in 0..3 {
            if let Some(o) = origin.get_mut(c[k]) {
                *o = n[k];
            }
        }
    }
    let animator = Animator::with_options(mesh, &layout, &neutral, landmarks, mode, &face.rig_options)
        .map_err(|e| ExportError::Usage(format!("the markers on {mesh_name}: {e}")))?;
    Ok((animator, origin))
}

/// The animator that poses an mp4's panes of `motion` (a model's estimate
/// with `model`, else measured tracks) on `face`: the markers land as for
/// every other format (the corpus's orientation, `[markers]`, rig file).
pub fn video_animator(face: &Face, motion: &Motion, model: Option<&FaceModel>) -> Result<Animator, ExportError> {
    motion.check()?;
    if crate::corpus::blendshapes::is_weight_units(&motion.units) {
        return Err(ExportError::Usage("an mp4 of a blendshape take: use `talkface render --all --out X.mp4`".into()));
    }
    let req = Request { motion, model, deform: DeformMode::Markers, progress: &|_, _| {} };
    Ok(animator(face, &req, DeformMode::Markers)?.0)
}

/// The glTF's mesh and animation for the source (see
/// [`super::gltf_anim`]).
fn animated_mesh(face: &Face, src: &Request, notes: &mut Vec<String>) -> Result<AnimatedMesh, ExportError> {
    let m = src.motion;
    if is_blendshape_motion(src) {
        let weights = blend_weights(face, src)?;
        return gltf_anim::from_target_weights(&face.mesh, &weights.0, &m.times_s, "the mesh's own targets, weighted by the blendshape channels");
    }
    if src.deform == DeformMode::Morph {
        let (weights, mesh) = nnls_weights(face, src)?;
        return gltf_anim::from_target_weights(&mesh, &weights, &m.times_s, "the mesh's own targets, NNLS weights fitted to the markers per frame");
    }
    let (mut animator, origin) = animator(face, src, DeformMode::Markers)?;
    let (basis, coefficients, how, origin) = match src.model {
        Some(model) => {
            let (b, c, h) = pca_basis(model, m);
            (b, c, h, model.pca.mean.clone())
        }
        None => {
            let (b, c, h) = column_basis(&animator, &origin, m);
            (b, c, h, origin.clone())
        }
    };
    let animated = gltf_anim::from_row_basis(&mut animator, &origin, &basis, &coefficients, &m.times_s, &how)?;
    notes.extend(deviation_notes(&animated, &mut animator, m)?);
    Ok(animated)
}

/// Where the file's linear targets differ from talkface's own
/// deformation (the tongue's palate clamp), by how much.
fn deviation_notes(animated: &AnimatedMesh, animator: &mut Animator, m: &Motion) -> Result<Vec<String>, ExportError> {
    let worst = gltf_anim::deviation_m(animated, animator, &m.data, m.columns.len())?;
    let size_m = animated.mesh.bounds().map_or(1.0, |b| (0..3).map(|k| ((b.max[k] - b.min[k]) as f64).powi(2)).sum::<f64>().sqrt());
    Ok(worst
        .iter()
        .enumerate()
        .filter(|(_, w)| **w > 1e-5 * size_m)
        .map(|(p, w)| {
            format!(
                "primitive `{}` differs from talkface's own deformation by up to {:.1} mm (the tongue's palate clamp is not linear; morph targets cannot hold it); every other primitive equals it",
                animated.mesh.primitives[p].name,
                w * 1000.0
            )
        })
        .collect())
}

/// The K PCA components, each scaled to one standard deviation, and the
/// smoothed estimate's coefficients on them.
fn pca_basis(model: &FaceModel, m: &Motion) -> (Vec<BasisRow>, Vec<f64>, String) {
    let pca = &model.pca;
    let sd: Vec<f64> = (0..pca.k).map(|i| pca.eigenvalues[i].max(0.0).sqrt()).map(|s| if s > 0.0 { s } else { 1.0 }).collect();
    let basis = (0..pca.k)
        .map(|i| BasisRow { name: format!("pca_{}", i + 1), row: pca.component(i).iter().map(|u| u * sd[i]).collect() })
        .collect();
    let x = DMatrix::from_row_slice(m.frames(), m.columns.len(), &m.data);
    let p = pca.project(&x);
    let coefficients = (0..m.frames()).flat_map(|r| (0..pca.k).map(move |i| (r, i))).map(|(r, i)| p[(r, i)] / sd[i]).collect();
    let how = format!("{} PCA modes of the model as morph targets (weights in standard deviations)", pca.k);
    (basis, coefficients, how)
}

/// One target per marker coordinate (a column's standard deviation), the
/// frames' displacements from the neutral on them; a missing marker holds
/// its last good position (its neutral before the first), as the renderer
/// does.
fn column_basis(animator: &Animator, origin: &[f64], m: &Motion) -> (Vec<BasisRow>, Vec<f64>, String) {
    let width = m.columns.len();
    let mut filled = m.data.clone();
    let mut last: Vec<[f64; 3]> = animator.rig.markers.iter().map(|r| r.neutral).collect();
    for f in 0..m.frames() {
        let row = &mut filled[f * width..(f + 1) * width];
        for (j, r) in animator.rig.markers.iter().enumerate() {
            let x = crate::animate::rig::marker_xyz(&r.columns, row);
            if x.iter().all(|v| v.is_finite()) {
                last[j] = x;
            } else {
                for k in 0..3 {
                    if let Some(v) = row.get_mut(r.columns[k]) {
                        *v = last[j][k];
                    }
                }
            }
        }
    }
    let used: Vec<usize> = (0..width).filter(|&c| animator.rig.markers.iter().any(|r| r.columns.contains(&c))).collect();
    let mut basis = Vec::new();
    let mut sds = Vec::new();
    for &c in &used {
        let vals: Vec<f64> = (0..m.frames()).map(|f| filled[f * width + c] - origin[c]).filter(|v| v.is_finite()).collect();
        let sd = (vals.iter().map(|v| v * v).sum::<f64>() / vals.len().max(1) as f64).sqrt();
        let sd = if sd > 0.0 { sd } else { 1.0 };
        let mut row = vec![0.0; width];
        row[c] = sd;
        basis.push(BasisRow { name: m.columns[c].clone(), row });
        sds.push(sd);
    }
    let coefficients = (0..m.frames())
        .flat_map(|f| used.iter().zip(&sds).map(move |(&c, sd)| (f, c, *sd)))
        .map(|(f, c, sd)| { let v = (filled[f * width + c] - origin[c]) / sd; if v.is_finite() { v } else { 0.0 } })
        .collect();
    let how = format!("{} marker coordinates as morph targets (weights in root-mean-square displacements)", used.len());
    (basis, coefficients, how)
}

/// Per-frame NNLS weights of the mesh's own targets fitted to the markers.
fn nnls_weights(face: &Face, src: &Request) -> Result<(Vec<f32>, CpuMesh), ExportError> {
    let (mut animator, _) = animator(face, src, DeformMode::Morph)?;
    let frames = src.motion.frames();
    let mut state = animator.state();
    let mut pose = Pose::default();
    let mut weights = Vec::with_capacity(src.motion.frames() * animator.mesh.target_names.len());
    for f in 0..src.motion.frames() {
        animator.pose_into(src.motion.row(f), &mut state, &mut pose)?;
        weights.extend_from_slice(animator.morph_weights());
        (src.progress)(f + 1, frames);
        (src.progress)(f + 1, frames);
    }
    Ok((weights, animator.mesh))
}

/// A blendshape motion's weights on the mesh's targets, per frame.
fn blend_weights(face: &Face, src: &Request) -> Result<(Vec<f32>, Vec<String>), ExportError> {
    let mut poser = BlendPoser::new(face.mesh.clone(), &src.motion.columns, &face.blendshapes)
        .map_err(|e| ExportError::Usage(format!("blendshape channels on {}: {e}", face.name)))?;
    let (mut pos, mut nrm) = (Vec::new(), Vec::new());
    let mut weights = Vec::new();
    for f in 0..src.motion.frames() {
        poser.pose_into(src.motion.row(f), &mut pos, &mut nrm).map_err(|e| ExportError::Usage(e.to_string()))?;
        weights.extend_from_slice(poser.weights());
    }
    Ok((weights, poser.mesh.target_names.clone()))
}

fn arkit_curves(face: &Face, src: &Request) -> Result<ArkitCurves, ExportError> {
    let mesh_name = face.name.as_str();
    let (weights, names) = if is_blendshape_motion(src) {
        blend_weights(face, src)?
    } else {
        if face.mesh.target_names.is_empty() {
            return Err(ExportError::Usage(format!(
                "{mesh_name}: the mesh has no morph targets; ARKit curves need a mesh whose targets carry ARKit names (e.g. the ICT face)"
            )));
        }
        // Refuse before the fit when no target is an ARKit shape.
        ArkitCurves::from_targets(mesh_name, &face.mesh.target_names, &[], src.motion.frame_rate_hz)?;
        let (w, mesh) = nnls_weights(face, src)?;
        (w, mesh.target_names)
    };
    let k = names.len().max(1);
    let frames: Vec<Vec<f32>> = weights.chunks(k).map(|c| c.to_vec()).collect();
    ArkitCurves::from_targets(mesh_name, &names, &frames, src.motion.frame_rate_hz)
}

