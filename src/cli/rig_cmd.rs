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
    /// Overwrite an existing --json file.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: RigArgs) -> anyhow::Result<ExitCode> {
    if let Some(j) = &args.json {
        super::refuse_overwrite(j, args.force)?;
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
    Ok(ExitCode::SUCCESS)
}
