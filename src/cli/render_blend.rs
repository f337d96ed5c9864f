//! `talkface render` for a blendshape corpus (`units = "weight"`): the face
//! is posed by morph weights made from the channel values
//! ([`talkface::animate::blendshapes`]), measured and estimated alike, instead
//! of by the marker rig. No markers are drawn (there are none).

use std::collections::BTreeMap;
use std::process::ExitCode;

use anyhow::Context;

use talkface::corpus::{Corpus, Track};
use talkface::animate::blendshapes::BlendPoser;
use talkface::corpus::blendshapes::is_weight_units;
use talkface::mesh::CpuMesh;
use talkface::synth::default_face;
use talkface::model::FaceModel;
use talkface::render::{Camera, MeshPose, Pane, Renderer, Scene};

use super::render_cmd::{frame_times, sources_and_timeline, Frames, Layout, RenderArgs, Sequence};

/// True when the face should be posed by weights: the model's units are
/// weights, or (without a model) the corpus's are, or (without a corpus
/// manifest) the tracks hold scalar channels and no 3D marker.
pub(crate) fn applies(model: Option<&FaceModel>, measured: Option<&Track>, corpus: Option<&Corpus>) -> bool {
    match (model, corpus, measured) {
        (Some(m), _, _) => is_weight_units(&m.meta.units),
        (None, Some(c), _) => is_weight_units(&c.units),
        (None, None, Some(t)) => !t.sources.is_empty() && t.sources.iter().all(|s| !s.is_marker()),
        (None, None, None) => false,
    }
}

pub(crate) fn run(
    args: &RenderArgs,
    mesh: CpuMesh,
    model: Option<&FaceModel>,
    measured: Option<&Track>,
    corpus: Option<&Corpus>,
) -> anyhow::Result<ExitCode> {
    let (width, height) = super::parse_size(&args.size, 16)?;
    let columns = match (model, measured) {
        (Some(m), _) => m.meta.columns.clone(),
        (None, Some(t)) => t.columns.clone(),
        (None, None) => anyhow::bail!("nothing to draw: give --tracks and/or --model with --audio"),
    };
    let empty = BTreeMap::new();
    let overrides = corpus.map(|c| &c.blendshapes).unwrap_or(&empty);
    let mesh_name = args.mesh.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| default_face::NAME.into());
    let mut poser = BlendPoser::new(mesh, &columns, overrides).with_context(|| format!("blendshape channels on {mesh_name}"))?;
    for note in poser.map.notes() {
        eprintln!("talkface: note: {note}");
    }
    // The same sources as `render`'s (measured, then each estimator).
    let (sources, timeline) = sources_and_timeline(args, model, measured, &columns)?;
    let sources: Vec<(&str, Track)> = sources.into_iter().map(|s| (s.name, s.track)).collect();
    let times = frame_times(args, &timeline)?;
    let resampled: Vec<Track> = sources.iter().map(|(_, t)| t.resample_at(&times)).collect();
    let mut renderer = Renderer::headless(4)?;
    let panes_needed = if args.layout == Layout::Side { sources.len() } else { 1 };
    let gpu_mesh = renderer.upload(&poser.mesh, panes_needed, None)?;
    let camera = Camera::framing_face(&poser.mesh, &poser.moving_vertices_m(0.002));
    let cutaway = args.cutaway.then(|| talkface::render::CutAway::midsagittal(&poser.mesh));
    let scene_of = |panes| Scene {
        panes,
        camera,
        show_mesh: !args.no_mesh,
        show_wireframe: args.wireframe,
        show_markers: false,
        background: [0.92, 0.92, 0.92],
        cutaway,
    };
    let frames = Frames::open(args, times.len(), (width, height))?;
    let mut seq = Sequence::start(&mut renderer, &gpu_mesh, scene_of(vec![]), panes_needed, frames, (width, height))?;
    let (mut positions, mut normals) = (Vec::new(), Vec::new());
    for k in 0..times.len() {
        let start = std::time::Instant::now();
        let mut panes = Vec::new();
        for r in &resampled {
            poser.pose_into(r.row(k), &mut positions, &mut normals)?;
            panes.push(Pane { pose: MeshPose::Cpu { positions: positions.clone(), normals: normals.clone() }, markers: vec![] });
        }
        // Overlay: one face (measured if given, else the first estimate); weights have no markers to overlay.
        panes.truncate(panes_needed.max(1));
        seq.frame(&renderer, &gpu_mesh, &scene_of(panes), start)?;
    }
    seq.finish(&renderer, args)?;
    let what: Vec<&str> = sources.iter().map(|(n, _)| *n).collect();
    println!(
        "{}: {} frame(s) {width}x{height} of {} on {mesh_name} (morph weights of {} channels, {} unmapped)",
        args.out.display(),
        times.len(),
        what.join(" | "),
        poser.map.mapped.len(),
        poser.map.unmapped.len()
    );
    Ok(ExitCode::SUCCESS)
}
