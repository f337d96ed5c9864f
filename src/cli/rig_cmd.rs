//! `talkface rig`: where a corpus's markers land on a face, as a table and
//! as JSON (see the README's "The rig and the deformation").

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use talkface::corpus::Corpus;
use talkface::animate::rig::{ReportMarker, Rig, RigMethod, RigOptions, SpeakerNeutral};

#[derive(Debug, Args)]
pub struct RigArgs {
    /// Corpus folder (FORMAT.md; its `orientation` and `[markers]` are used when given).
    #[arg(long)]
    pub corpus: PathBuf,
    /// Speaker whose neutral (mean frame over all of the speaker's takes) is placed; default: the first.
    #[arg(long)]
    pub speaker: Option<String>,
    /// Face mesh (.glb/.gltf); default: the built-in face.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Marker sites on the mesh; default: <mesh>.landmarks.toml or landmarks.toml beside it.
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// Also write the placement as JSON: {"mesh", "speaker", "markers": [...]}, positions in metres.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also draw the placement: the neutral face from the front and in
    /// profile, skin markers black, off-skin ones (tongue, references) blue
    /// (seen only where the skin does not hide them). No labels yet.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Image size of each view, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x640")]
    pub size: String,
    /// Overwrite an existing --json or --out file.
    #[arg(long)]
    pub force: bool,
    /// Ignore the corpus's rig file (<corpus>/rig/<mesh stem>.toml): show the automatic placement.
    #[arg(long)]
    pub no_rig_file: bool,
}

pub fn run(args: RigArgs) -> anyhow::Result<ExitCode> {
    for p in [&args.json, &args.out].into_iter().flatten() {
        super::refuse_overwrite(p, args.force)?;
    }
    let (mesh, landmarks, mesh_name) = load_face(&args)?;
    let corpus = Corpus::open(&args.corpus)?;
    // A blendshape corpus has no markers to place: its channel -> morph target table instead.
    if talkface::corpus::blendshapes::is_weight_units(&corpus.units) {
        return super::blend_table::run(&corpus, &mesh, &mesh_name, args.speaker.as_deref(), args.json.as_deref(), args.out.as_deref());
    }
    let sn = SpeakerNeutral::of_corpus(&corpus, args.speaker.as_deref()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let opts = RigOptions::for_corpus(&corpus).with_rig_file(&mesh, &mesh_name, !args.no_rig_file)?;
    let rig = Rig::new(&sn.layout, &sn.neutral, &mesh, landmarks.as_ref(), &opts)
        .with_context(|| format!("{} speaker {} on {mesh_name}", corpus.root.display(), sn.speaker))?;
    println!("{}: speaker {} on {mesh_name}", corpus.name, sn.speaker);
    if let RigMethod::RigFile { path, markers, .. } = &rig.method {
        println!("rig file: {} ({} markers)", path.display(), markers.len());
    }
    println!("placement: {}", placement_line(&rig.method));
    for n in &rig.notes {
        println!("note: {n}");
    }
    for a in &sn.absent {
        println!("note: marker `{a}`: no finite value in any of the speaker's takes: left out");
    }
    let report = rig.report(landmarks.as_ref());
    print_table(&report);
    if let Some(j) = &args.json {
        let doc = report_json(&report, &mesh_name, &sn, &rig);
        std::fs::write(j, serde_json::to_string_pretty(&doc)? + "\n").with_context(|| format!("{}: cannot write", j.display()))?;
    }
    if let Some(out) = &args.out {
        #[cfg(feature = "viewer")]
        {
            draw(&args, &corpus, &sn, &mesh, &rig, out)?;
            println!("{}: neutral and widest-open face, front and profile, labelled", out.display());
        }
        #[cfg(not(feature = "viewer"))]
        anyhow::bail!("{}: --out needs talkface built with the `viewer` feature (the renderer)", out.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The face mesh, its marker sites and its name for messages.
fn load_face(args: &RigArgs) -> anyhow::Result<(talkface::mesh::CpuMesh, Option<talkface::mesh::io::landmarks::Landmarks>, String)> {
    super::inputs::load_face(args.mesh.as_deref(), args.landmarks.as_deref())
}

/// How the markers were placed, in words (for a rig file, how the
/// automatic placement it was checked against was made).
fn placement_line(method: &RigMethod) -> String {
    let automatic = match method {
        RigMethod::RigFile { automatic, .. } => automatic.as_ref(),
        m => m,
    };
    match automatic {
        RigMethod::Sites { fit, anchors, rms_m, .. } => {
            format!("sites: {fit} fit on {} ({:.2} mm RMS)", anchors.join(", "), rms_m * 1000.0)
        }
        RigMethod::Landmarks { .. } => "every marker named in the landmarks file".into(),
        RigMethod::Procrustes { matched, .. } => format!("similarity on {} named markers, the rest snapped", matched.len()),
        RigMethod::Cloud => "cloud alignment without names (last resort)".into(),
        RigMethod::RigFile { .. } => "rig file".into(),
    }
}

/// One line per marker: name, site, placement, distance to its site, mesh position (mm).
fn print_table(report: &[ReportMarker]) {
    println!("{:<8} {:<18} {:<10} {:>9}  {:>28}", "marker", "site", "placement", "dist mm", "mesh position (mm)");
    for m in report {
        let d = m.distance_to_site.map(|d| format!("{:.1}", d * 1000.0)).unwrap_or_else(|| "-".into());
        let p = m.mesh_position.map(|v| v * 1000.0);
        println!(
            "{:<8} {:<18} {:<10} {:>9}  {:>8.1} {:>8.1} {:>8.1}",
            m.name,
            m.site.as_deref().unwrap_or("-"),
            m.placement,
            d,
            p[0],
            p[1],
            p[2]
        );
    }
}

/// The --json document: every marker's placement (in m), the absent markers and the notes.
fn report_json(report: &[ReportMarker], mesh_name: &str, sn: &SpeakerNeutral, rig: &Rig) -> serde_json::Value {
    let markers: Vec<serde_json::Value> = report
        .iter()
        .map(|m| {
            serde_json::json!({
                "name": m.name,
                "site": m.site,
                "mesh_position": m.mesh_position,
                "intraoral": m.intraoral,
                "distance_to_site": m.distance_to_site,
                "placement": m.placement,
            })
        })
        .collect();
    let absent: Vec<&String> = sn.absent.iter().collect();
    serde_json::json!({
        "mesh": mesh_name,
        "speaker": sn.speaker,
        "units": "m",
        "markers": markers,
        "absent": absent,
        "notes": rig.notes,
    })
}

/// The picture: the neutral face and the frame of largest jaw opening, each
/// from the front and in profile, every marker labelled where it is.
#[cfg(feature = "viewer")]
fn draw(args: &RigArgs, corpus: &Corpus, sn: &SpeakerNeutral, mesh: &talkface::mesh::CpuMesh, rig: &Rig, out: &std::path::Path) -> anyhow::Result<()> {
    use talkface::animate::{Animator, DeformMode, Pose};
    use talkface::animate::rig::opening::OpeningSearch;
    use talkface::render::{Camera, CutAway, MeshPose, Renderer};
    use talkface::ui::rig_sheet::{SheetRow, rig_sheet_image};
    let (w, h) = super::parse_size(&args.size, 16)?;
    let renderer = Renderer::headless(4)?;
    let gpu = renderer.upload(mesh, 1, None)?;
    let target = renderer.target(w, h)?;
    let camera = Camera::framing_face(mesh, &rig.sites_m());
    // Front; profile cut open at the midline, so that the tongue and the intraoral sensors show.
    let cut = Some(CutAway::midsagittal(mesh));
    let shot = |pose: MeshPose, skin_m: Vec<[f32; 3]>, off_m: Vec<[f32; 3]>| -> anyhow::Result<Vec<talkface::ui::rig_sheet::SheetView>> {
        [(0.0f32, None), (90f32.to_radians(), cut)]
            .into_iter()
            .map(|(yaw, cut)| rig_view(&renderer, &gpu, &target, rig, (Camera { yaw, ..camera }, cut), pose.clone(), &skin_m, &off_m))
            .collect()
    };
    let mut animator = Animator::from_rig(mesh.clone(), rig.clone(), DeformMode::Markers)?;
    let neutral_positions: Vec<Vec<[f32; 3]>> = mesh.primitives.iter().map(|p| p.positions_m.clone()).collect();
    let mouth = animator.deformer.mouth();
    let neutral_pose = Pose { intraoral_m: mouth.sensors_m(&vec![[0.0; 3]; mouth.sensors.len()], &neutral_positions), ..Pose::default() };
    let off_neutral = off_skin_at(rig, &animator, &neutral_pose, None);
    let mut rows = vec![SheetRow {
        title: format!("{} speaker {}: neutral (mean frame), front and from the speaker's left", corpus.name, sn.speaker),
        views: shot(MeshPose::Neutral, rig.sites_m(), off_neutral)?,
    }];
    // The frame of largest jaw opening over the speaker's takes.
    let takes: Vec<_> = corpus.utterances.iter().filter(|u| u.speaker == sn.speaker).collect();
    if let Some(mut search) = OpeningSearch::new(rig) {
        for (i, u) in takes.iter().enumerate() {
            let t = corpus.load_track(u)?;
            if t.columns == sn.columns {
                search.scan(rig, i, &t.data)?;
            }
        }
        if let Some(best) = search.best() {
            let mut pose = Pose::default();
            let mut state = animator.state();
            animator.pose_into(&best.row, &mut state, &mut pose)?;
            let off = off_skin_at(rig, &animator, &pose, Some(&best.row));
            let u = takes[best.take];
            let time_s = corpus.load_track(u)?.times_s.get(best.frame).copied().unwrap_or(f64::NAN);
            println!("largest jaw opening: {} at {time_s:.2} s ({:.1} mm below neutral, relative to the upper lip)", u.id, best.opening_m * 1000.0);
            rows.push(SheetRow {
                title: format!("largest jaw opening: {} at {time_s:.2} s, {:.1} mm below neutral", u.id, best.opening_m * 1000.0),
                views: shot(MeshPose::Cpu { positions: pose.positions, normals: pose.normals }, pose.markers_m, off)?,
            });
        }
    } else {
        println!("note: no jaw or lower-lip marker: the picture has no jaw-opening row");
    }
    rig_sheet_image(&renderer.ctx, &rows)?.write_png(out)?;
    Ok(())
}

/// Where the off-skin markers are in a posed frame: the intraoral sensors
/// as the mouth drew them (on the tongue where tied), the others carried by
/// the rig's transform (their neutral when the frame misses them, or with no frame).
#[cfg(feature = "viewer")]
fn off_skin_at(rig: &Rig, animator: &talkface::animate::Animator, pose: &talkface::animate::Pose, row: Option<&[f64]>) -> Vec<[f32; 3]> {
    let sensors = &animator.deformer.mouth().sensors;
    rig.off_skin
        .iter()
        .map(|m| match sensors.iter().position(|s| s.name == m.name) {
            Some(i) if i < pose.intraoral_m.len() => pose.intraoral_m[i],
            _ => {
                let p = row.map(|r| talkface::animate::rig::marker_xyz(&m.columns, r)).filter(|p| p.iter().all(|v| v.is_finite()));
                let p = p.unwrap_or(m.neutral);
                rig.mesh_from_markers.apply_point(p).map(|v| v as f32)
            }
        })
        .collect()
}

/// One rendered view with its labels: skin markers black, off-skin ones
/// (tongue, incisors, references) blue.
#[cfg(feature = "viewer")]
#[allow(clippy::too_many_arguments)]
fn rig_view(
    renderer: &talkface::render::Renderer,
    gpu: &talkface::render::GpuMesh,
    target: &talkface::render::OffscreenTarget,
    rig: &Rig,
    (camera, cutaway): (talkface::render::Camera, Option<talkface::render::CutAway>),
    pose: talkface::render::MeshPose,
    skin_m: &[[f32; 3]],
    off_m: &[[f32; 3]],
) -> anyhow::Result<talkface::ui::rig_sheet::SheetView> {
    use talkface::render::{MarkerCloud, Palette, Pane, Scene, srgb_encode};
    use talkface::ui::rig_sheet::{SheetLabel, SheetView};
    let off_style = Palette::for_source("off-skin", 0);
    let mut markers = vec![MarkerCloud { positions_m: skin_m.to_vec(), style: Palette::MEASURED }];
    if !off_m.is_empty() {
        markers.push(MarkerCloud { positions_m: off_m.to_vec(), style: off_style });
    }
    let scene = Scene {
        panes: vec![Pane { pose, markers }],
        camera,
        show_mesh: true,
        show_wireframe: false,
        show_markers: true,
        background: [0.92, 0.92, 0.92],
        cutaway,
    };
    let image = renderer.render_image(Some(gpu), &scene, target)?;
    let (w, h) = (image.width, image.height);
    let blue = off_style.color.map(|c| (srgb_encode(f64::from(c)) * 255.0).round() as u8);
    let mut labels = Vec::new();
    for (m, at) in rig.markers.iter().zip(skin_m) {
        if let Some(px) = camera.project(*at, [w as f32, h as f32]) {
            labels.push(SheetLabel { text: m.name.clone(), at_px: px, color: [0, 0, 0] });
        }
    }
    for (m, at) in rig.off_skin.iter().zip(off_m) {
        if let Some(px) = camera.project(*at, [w as f32, h as f32]) {
            labels.push(SheetLabel { text: m.name.clone(), at_px: px, color: [blue[0], blue[1], blue[2]] });
        }
    }
    Ok(SheetView { image, labels })
}
