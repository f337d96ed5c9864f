//! `talkface export`: a model's estimates (or measured tracks) as an
//! animated glTF, ARKit curves, marker files or a video with its sound.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Args;
use nalgebra::DMatrix;

use talkface::animate::blendshapes::BlendPoser;
use talkface::animate::rig::{MarkerLayout, RigOptions};
use talkface::animate::{Animator, DeformMode, Pose};
use talkface::corpus::{Corpus, Track};
use talkface::export::arkit::{self, ArkitCurves};
use talkface::export::gltf_anim::{self, AnimatedMesh, BasisRow};
use talkface::export::{Motion, markers};
use talkface::features::FrameTimes;
use talkface::mesh::CpuMesh;
use talkface::mesh::io::gltf::ExportOptions;
use talkface::mesh::io::landmarks::Landmarks;
use talkface::model::{Estimator, FaceModel};
use talkface::synth::default_face;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// The face with its motion as a glTF 2.0 animation (morph targets + weights).
    Glb,
    /// ARKit blendshape curves in Live Link Face's CSV layout.
    ArkitCsv,
    /// ARKit blendshape curves as Audio2Face's JSON (one weight array per frame).
    ArkitJson,
    /// A video (H.264 + AAC) of the render layout with the speech.
    Mp4,
    /// Markers as C3D (float), for mocap tools.
    C3d,
    /// Markers as OpenSim's TRC.
    Trc,
    /// Markers as a frames x 3N float32 NPY, column names in NAME.json beside it.
    Npy,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Trained model (from `talkface train`): with --audio, exports its estimates.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Speech to drive the face with (needs --model).
    #[arg(long, group = "motion")]
    pub audio: Option<PathBuf>,
    /// Measured tracks (FORMAT.md CSV or C3D) to export instead of estimates.
    #[arg(long, group = "motion")]
    pub tracks: Option<PathBuf>,
    /// The model's estimator to export (one the model holds).
    #[arg(long, value_name = "NAME", default_value = "neural")]
    pub estimator: String,
    /// Face mesh (.glb/.gltf) for glb, arkit-* and mp4; default: the built-in face.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Marker sites on the mesh; default: <mesh>.landmarks.toml or landmarks.toml beside it.
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// How markers move the mesh (glb): markers exports motion modes as
    /// morph targets, morph the NNLS weights of the mesh's own targets.
    #[arg(long, value_enum, default_value_t = DeformMode::default().into())]
    pub deform: super::config_args::DeformArg,
    #[arg(long, value_enum)]
    pub format: Format,
    /// Output file.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Replace outputs that exist.
    #[arg(long)]
    pub force: bool,
    /// Ignore the corpus's rig file (<corpus>/rig/<mesh stem>.toml): the automatic placement.
    #[arg(long)]
    pub no_rig_file: bool,
    /// Video size WIDTHxHEIGHT (mp4).
    #[arg(long, default_value = "1280x720")]
    pub size: String,
}

/// The motion to export and what it came from.
struct Source {
    motion: Motion,
    model: Option<FaceModel>,
    /// The estimator's smoothed PCA coefficients (frames × K) when the
    /// motion is a model's estimate.
    estimate: bool,
    corpus: Option<Corpus>,
}

pub fn run(args: ExportArgs) -> anyhow::Result<ExitCode> {
    check_args(&args)?;
    if args.format == Format::Mp4 {
        return mp4(&args);
    }
    super::refuse_overwrite(&args.out, args.force)?;
    if args.format == Format::Npy {
        super::refuse_overwrite(&args.out.with_extension("json"), args.force)?;
    }
    let src = load_source(&args)?;
    let m = &src.motion;
    match args.format {
        Format::C3d => markers::write_c3d(m, &args.out)?,
        Format::Trc => markers::write_trc(m, &args.out)?,
        Format::Npy => markers::write_npy(m, &args.out)?,
        Format::Glb => {
            let animated = animated_mesh(&args, &src)?;
            let bytes = gltf_anim::to_glb(&animated, &ExportOptions::default())?;
            talkface::io::write_bytes_atomic(&args.out, &bytes).with_context(|| format!("{}: cannot write", args.out.display()))?;
            eprintln!("talkface: {}", animated.how);
        }
        Format::ArkitCsv | Format::ArkitJson => {
            let curves = arkit_curves(&args, &src)?;
            if args.format == Format::ArkitCsv {
                arkit::write_live_link_csv(&curves, &args.out)?;
            } else {
                arkit::write_a2f_json(&curves, &m.source, &args.out)?;
            }
            let n = curves.present.iter().filter(|&&p| p).count();
            eprintln!("talkface: {n} of the 52 ARKit shapes from the mesh's targets (the others 0)");
        }
        Format::Mp4 => unreachable!(),
    }
    println!("{}: {} frames at {} frames/s ({})", args.out.display(), m.frames(), m.frame_rate_hz, m.source);
    Ok(ExitCode::SUCCESS)
}

fn check_args(args: &ExportArgs) -> anyhow::Result<()> {
    if args.audio.is_none() && args.tracks.is_none() {
        bail!("nothing to export: give --audio (with --model) or --tracks");
    }
    if args.audio.is_some() && args.model.is_none() {
        bail!("--audio needs --model (the estimates come from a trained model)");
    }
    Ok(())
}

/// The motion: the model's estimate of --audio (smoothed as `predict`
/// does), or the measured --tracks.
fn load_source(args: &ExportArgs) -> anyhow::Result<Source> {
    let model = args.model.as_deref().map(FaceModel::load).transpose()?;
    if let (Some(audio), Some(m)) = (&args.audio, &model) {
        let est = estimator(m, &args.estimator)?;
        let f = talkface::features::features_of_wav(audio, 0, &m.meta.features, &FrameTimes::Fixed)?;
        let inputs = DMatrix::from_row_slice(f.frames(), f.dims(), &f.data);
        let x = talkface::pipeline::estimate(m, &inputs, est).with_context(|| format!("{}", audio.display()))?;
        let data = (0..x.nrows()).flat_map(|r| x.row(r).iter().copied().collect::<Vec<_>>()).collect();
        let motion = Motion {
            columns: m.meta.columns.clone(),
            units: m.meta.units.clone(),
            frame_rate_hz: m.meta.features.frame_rate_hz,
            times_s: f.times_s.clone(),
            data,
            source: format!("{} estimate of {} by {}", est.name(), audio.display(), args.model.as_deref().unwrap_or(Path::new("")).display()),
        };
        motion.check()?;
        return Ok(Source { motion, model, estimate: true, corpus: None });
    }
    let path = args.tracks.as_deref().expect("check_args");
    let track = super::inputs::load_tracks(path)?;
    let corpus = super::inputs::corpus_of_tracks(path);
    let units = corpus.as_ref().map(|c| c.units.clone()).or_else(|| model.as_ref().map(|m| m.meta.units.clone())).unwrap_or_else(|| "mm".into());
    let motion = Motion {
        columns: track.columns.clone(),
        units,
        frame_rate_hz: frame_rate_of(&track, corpus.as_ref())?,
        times_s: track.times_s.clone(),
        data: track.data.clone(),
        source: format!("measured {}", path.display()),
    };
    motion.check()?;
    Ok(Source { motion, model, estimate: false, corpus })
}

fn estimator(m: &FaceModel, name: &str) -> anyhow::Result<Estimator> {
    let est = Estimator::parse(name).map_err(|_| anyhow::anyhow!("--estimator {name}: not an estimator (the model holds: {})", Estimator::names(&m.estimators())))?;
    if !m.estimators().contains(&est) {
        bail!("--estimator {name}: the model holds no such estimator (it has: {})", Estimator::names(&m.estimators()));
    }
    Ok(est)
}

/// The corpus's frame rate, else the tracks' median frame step.
fn frame_rate_of(track: &Track, corpus: Option<&Corpus>) -> anyhow::Result<f64> {
    if let Some(hz) = corpus.map(|c| c.frame_rate_hz).filter(|hz| hz.is_finite() && *hz > 0.0) {
        return Ok(hz);
    }
    let mut steps: Vec<f64> = track.times_s.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    match steps.get(steps.len() / 2) {
        Some(&dt) if dt > 0.0 => Ok(1.0 / dt),
        _ => bail!("{}: cannot tell its frame rate (fewer than two increasing frame times)", track.path.display()),
    }
}

fn load_face(args: &ExportArgs) -> anyhow::Result<(CpuMesh, Option<Landmarks>, String)> {
    super::inputs::load_face(args.mesh.as_deref(), args.landmarks.as_deref())
}

fn is_blendshape_motion(src: &Source) -> bool {
    talkface::corpus::blendshapes::is_weight_units(&src.motion.units)
}

/// An animator for the motion's markers on the face (the corpus's
/// orientation, `[markers]` and rig file apply as in `render`).
fn animator(args: &ExportArgs, src: &Source, mode: DeformMode) -> anyhow::Result<(Animator, Vec<f64>)> {
    let (mesh, landmarks, mesh_name) = load_face(args)?;
    let rig_options = src.corpus.as_ref().map(RigOptions::for_corpus).unwrap_or_default().with_rig_file(&mesh, &mesh_name, !args.no_rig_file)?;
    let (layout, neutral) = match (&src.model, src.estimate) {
        (Some(m), true) => (MarkerLayout::from_model(m)?, MarkerLayout::from_model(m)?.model_mean(m)?),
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
    let animator = Animator::with_options(mesh, &layout, &neutral, landmarks.as_ref(), mode, &rig_options)
        .with_context(|| format!("the markers on {mesh_name}"))?;
    Ok((animator, origin))
}

/// The glTF's mesh and animation for the source (see
/// [`talkface::export::gltf_anim`]).
fn animated_mesh(args: &ExportArgs, src: &Source) -> anyhow::Result<AnimatedMesh> {
    let m = &src.motion;
    if is_blendshape_motion(src) {
        let weights = blend_weights(args, src)?;
        let (mesh, ..) = load_face(args)?;
        return Ok(gltf_anim::from_target_weights(&mesh, &weights.0, &m.times_s, "the mesh's own targets, weighted by the blendshape channels")?);
    }
    let mode: DeformMode = args.deform.into();
    if mode == DeformMode::Morph {
        let (weights, mesh) = nnls_weights(args, src)?;
        return Ok(gltf_anim::from_target_weights(&mesh, &weights, &m.times_s, "the mesh's own targets, NNLS weights fitted to the markers per frame")?);
    }
    let (mut animator, origin) = animator(args, src, DeformMode::Markers)?;
    let (basis, coefficients, how) = match (&src.model, src.estimate) {
        (Some(model), true) => pca_basis(model, m)?,
        _ => column_basis(&animator, &origin, m)?,
    };
    let animated = gltf_anim::from_row_basis(&mut animator, &origin_for(&src.model, src.estimate, origin), &basis, &coefficients, &m.times_s, &how)?;
    report_deviation(&animated, &mut animator, m)?;
    Ok(animated)
}

/// Says where the file's linear targets differ from talkface's own
/// deformation (the tongue's palate clamp), by how much.
fn report_deviation(animated: &AnimatedMesh, animator: &mut Animator, m: &Motion) -> anyhow::Result<()> {
    let worst = gltf_anim::deviation_m(animated, animator, &m.data, m.columns.len())?;
    let size_m = animated.mesh.bounds().map_or(1.0, |b| (0..3).map(|k| ((b.max[k] - b.min[k]) as f64).powi(2)).sum::<f64>().sqrt());
    for (p, w) in worst.iter().enumerate() {
        if *w > 1e-5 * size_m {
            eprintln!(
                "talkface: note: primitive `{}` differs from talkface's own deformation by up to {:.1} mm (the tongue's palate clamp is not linear; morph targets cannot hold it); every other primitive equals it",
                animated.mesh.primitives[p].name,
                w * 1000.0
            );
        }
    }
    Ok(())
}

/// A model's estimates start from its PCA mean; measured tracks from their neutral frame.
fn origin_for(model: &Option<FaceModel>, estimate: bool, neutral_row: Vec<f64>) -> Vec<f64> {
    match (model, estimate) {
        (Some(m), true) => m.pca.mean.clone(),
        _ => neutral_row,
    }
}

/// The K PCA components, each scaled to one standard deviation, and the
/// smoothed estimate's coefficients on them.
fn pca_basis(model: &FaceModel, m: &Motion) -> anyhow::Result<(Vec<BasisRow>, Vec<f64>, String)> {
    let pca = &model.pca;
    let sd: Vec<f64> = (0..pca.k).map(|i| pca.eigenvalues[i].max(0.0).sqrt()).map(|s| if s > 0.0 { s } else { 1.0 }).collect();
    let basis = (0..pca.k)
        .map(|i| BasisRow { name: format!("pca_{}", i + 1), row: pca.component(i).iter().map(|u| u * sd[i]).collect() })
        .collect();
    let x = DMatrix::from_row_slice(m.frames(), m.columns.len(), &m.data);
    let p = pca.project(&x);
    let coefficients = (0..m.frames()).flat_map(|r| (0..pca.k).map(move |i| (r, i))).map(|(r, i)| p[(r, i)] / sd[i]).collect();
    let how = format!("{} PCA modes of the model as morph targets (weights in standard deviations)", pca.k);
    Ok((basis, coefficients, how))
}

/// One target per marker coordinate (a column's standard deviation), the
/// frames' displacements from the neutral on them; a missing marker holds
/// its last good position (its neutral before the first), as the renderer
/// does.
fn column_basis(animator: &Animator, origin: &[f64], m: &Motion) -> anyhow::Result<(Vec<BasisRow>, Vec<f64>, String)> {
    let width = m.columns.len();
    let mut filled = m.data.clone();
    let mut last: Vec<[f64; 3]> = animator.rig.markers.iter().map(|r| r.neutral).collect();
    for f in 0..m.frames() {
        let row = &mut filled[f * width..(f + 1) * width];
        for (j, r) in animator.rig.markers.iter().enumerate() {
            let x = talkface::animate::rig::marker_xyz(&r.columns, row);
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
    Ok((basis, coefficients, how))
}

/// Per-frame NNLS weights of the mesh's own targets fitted to the markers.
fn nnls_weights(args: &ExportArgs, src: &Source) -> anyhow::Result<(Vec<f32>, CpuMesh)> {
    let (mut animator, _) = animator(args, src, DeformMode::Morph)?;
    let mut state = animator.state();
    let mut pose = Pose::default();
    let mut weights = Vec::with_capacity(src.motion.frames() * animator.mesh.target_names.len());
    for f in 0..src.motion.frames() {
        animator.pose_into(src.motion.row(f), &mut state, &mut pose)?;
        weights.extend_from_slice(animator.morph_weights());
    }
    Ok((weights, animator.mesh))
}

/// A blendshape motion's weights on the mesh's targets, per frame.
fn blend_weights(args: &ExportArgs, src: &Source) -> anyhow::Result<(Vec<f32>, Vec<String>)> {
    let (mesh, _, mesh_name) = load_face(args)?;
    let empty = BTreeMap::new();
    let overrides = src.corpus.as_ref().map(|c| &c.blendshapes).unwrap_or(&empty);
    let mut poser = BlendPoser::new(mesh, &src.motion.columns, overrides).with_context(|| format!("blendshape channels on {mesh_name}"))?;
    let (mut pos, mut nrm) = (Vec::new(), Vec::new());
    let mut weights = Vec::new();
    for f in 0..src.motion.frames() {
        poser.pose_into(src.motion.row(f), &mut pos, &mut nrm)?;
        weights.extend_from_slice(poser.weights());
    }
    Ok((weights, poser.mesh.target_names.clone()))
}

fn arkit_curves(args: &ExportArgs, src: &Source) -> anyhow::Result<ArkitCurves> {
    let mesh_name = args.mesh.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| default_face::NAME.into());
    let (weights, names) = if is_blendshape_motion(src) {
        blend_weights(args, src)?
    } else {
        let (mesh, ..) = load_face(args)?;
        if mesh.target_names.is_empty() {
            bail!("{mesh_name}: the mesh has no morph targets; ARKit curves need a mesh whose targets carry ARKit names (e.g. the ICT face)");
        }
        // Refuse before the fit when no target is an ARKit shape.
        ArkitCurves::from_targets(&mesh_name, &mesh.target_names, &[], src.motion.frame_rate_hz)?;
        let (w, mesh) = nnls_weights(args, src)?;
        (w, mesh.target_names)
    };
    let k = names.len().max(1);
    let frames: Vec<Vec<f32>> = weights.chunks(k).map(|c| c.to_vec()).collect();
    Ok(ArkitCurves::from_targets(&mesh_name, &names, &frames, src.motion.frame_rate_hz)?)
}

#[cfg(feature = "viewer")]
fn mp4(args: &ExportArgs) -> anyhow::Result<ExitCode> {
    if args.out.extension().is_none_or(|e| !e.eq_ignore_ascii_case("mp4")) {
        bail!("{}: --format mp4 writes an .mp4 file; name the output NAME.mp4", args.out.display());
    }
    let render = super::render_cmd::RenderArgs {
        mesh: args.mesh.clone(),
        landmarks: args.landmarks.clone(),
        model: args.model.clone(),
        audio: args.audio.clone(),
        tracks: args.tracks.clone(),
        frame: None,
        time: None,
        all: true,
        layout: super::render_cmd::Layout::Side,
        size: args.size.clone(),
        deform: args.deform,
        wireframe: false,
        no_mesh: false,
        no_markers: false,
        cutaway: false,
        out: args.out.clone(),
        force: args.force,
        no_rig_file: args.no_rig_file,
    };
    super::render_cmd::run(render)
}

#[cfg(not(feature = "viewer"))]
fn mp4(_: &ExportArgs) -> anyhow::Result<ExitCode> {
    bail!("--format mp4 needs the renderer: build talkface with its default features (`viewer`)");
}
