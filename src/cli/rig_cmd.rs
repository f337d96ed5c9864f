//! `talkface rig`: where a corpus's markers land on a face, as a table and
//! as JSON (see the README's "The rig and the deformation").

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use talkface::corpus::Corpus;
use talkface::mesh::default_face;
use talkface::mesh::rig::{Rig, RigMethod, RigOptions, SpeakerNeutral};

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
}

pub fn run(args: RigArgs) -> anyhow::Result<ExitCode> {
    for p in [&args.json, &args.out].into_iter().flatten() {
        super::refuse_overwrite(p, args.force)?;
    }
    let (mesh, landmarks, mesh_name) = match &args.mesh {
        Some(p) => {
            let (m, l) = default_face::load_mesh(p, args.landmarks.as_deref())?;
            (m, l, p.display().to_string())
        }
        None => {
            let (m, l) = default_face::load()?;
            let l = match &args.landmarks {
                Some(p) => talkface::mesh::landmarks::Landmarks::load(p)?,
                None => l,
            };
            (m, Some(l), default_face::NAME.to_string())
        }
    };
    let corpus = Corpus::open(&args.corpus)?;
    let sn = SpeakerNeutral::of_corpus(&corpus, args.speaker.as_deref()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let rig = Rig::new(&sn.layout, &sn.neutral, &mesh, landmarks.as_ref(), &RigOptions::for_corpus(&corpus))
        .with_context(|| format!("{} speaker {} on {mesh_name}", corpus.root.display(), sn.speaker))?;
    let method = match &rig.method {
        RigMethod::Sites { fit, anchors, rms_m, .. } => {
            format!("sites: {fit} fit on {} ({:.2} mm RMS)", anchors.join(", "), rms_m * 1000.0)
        }
        RigMethod::Landmarks { .. } => "every marker named in the landmarks file".into(),
        RigMethod::Procrustes { matched, .. } => format!("similarity on {} named markers, the rest snapped", matched.len()),
        RigMethod::Cloud => "cloud alignment without names (last resort)".into(),
    };
    println!("{}: speaker {} on {mesh_name}", corpus.name, sn.speaker);
    println!("placement: {method}");
    for n in &rig.notes {
        println!("note: {n}");
    }
    for a in &sn.absent {
        println!("note: marker `{a}`: no finite value in any of the speaker's takes: left out");
    }
    let report = rig.report(landmarks.as_ref());
    println!("{:<8} {:<18} {:<10} {:>9}  {:>28}", "marker", "site", "placement", "dist mm", "mesh position (mm)");
    for m in &report {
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
    if let Some(j) = &args.json {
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
        let doc = serde_json::json!({
            "mesh": mesh_name,
            "speaker": sn.speaker,
            "units": "m",
            "markers": markers,
            "absent": absent,
            "notes": rig.notes,
        });
        std::fs::write(j, serde_json::to_string_pretty(&doc)? + "\n").with_context(|| format!("{}: cannot write", j.display()))?;
    }
    if let Some(out) = &args.out {
        #[cfg(feature = "viewer")]
        {
            draw(&args, &mesh, &rig, out)?;
            println!("{}: front and profile views", out.display());
        }
        #[cfg(not(feature = "viewer"))]
        anyhow::bail!("{}: --out needs talkface built with the `viewer` feature (the renderer)", out.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Front and profile views of the neutral face with the rig's markers, side by side.
#[cfg(feature = "viewer")]
fn draw(args: &RigArgs, mesh: &talkface::mesh::CpuMesh, rig: &Rig, out: &std::path::Path) -> anyhow::Result<()> {
    use talkface::render::{Camera, MarkerCloud, MeshPose, Palette, Pane, Renderer, Scene};
    let (w, h) = super::render_cmd::parse_size(&args.size)?;
    let renderer = Renderer::headless(4)?;
    let gpu = renderer.upload(mesh, 1, None)?;
    let target = renderer.target(w, h)?;
    let skin: Vec<[f32; 3]> = rig.sites_m();
    let off: Vec<[f32; 3]> = rig.off_skin.iter().map(|m| m.position_m.map(|v| v as f32)).collect();
    let mut camera = Camera::framing_face(mesh, &skin);
    let mut images = Vec::new();
    for yaw in [0.0f32, 90f32.to_radians()] {
        camera.yaw = yaw;
        let mut markers = vec![MarkerCloud { positions_m: skin.clone(), style: Palette::MEASURED }];
        if !off.is_empty() {
            markers.push(MarkerCloud { positions_m: off.clone(), style: Palette::for_source("off-skin", 0) });
        }
        let scene = Scene {
            panes: vec![Pane { pose: MeshPose::Neutral, markers }],
            camera,
            show_mesh: true,
            show_wireframe: false,
            show_markers: true,
            background: [0.92, 0.92, 0.92],
            cutaway: None,
        };
        images.push(renderer.render_image(Some(&gpu), &scene, &target)?);
    }
    let mut rgba = Vec::with_capacity((8 * w * h) as usize);
    for row in 0..h as usize {
        for im in &images {
            let stride = 4 * im.width as usize;
            rgba.extend_from_slice(&im.rgba[row * stride..(row + 1) * stride]);
        }
    }
    talkface::render::Image { width: 2 * w, height: h, rgba }.write_png(out)?;
    Ok(())
}
