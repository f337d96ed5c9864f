//! `talkface rig` for a blendshape corpus (`units = "weight"`): which morph
//! target of the mesh each channel drives, with its factor, or why it drives
//! none ([`talkface::animate::blendshapes`]).

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;

use talkface::corpus::Corpus;
use talkface::animate::blendshapes::BlendMap;
use talkface::mesh::CpuMesh;

/// Prints the table (and writes it as JSON to `json`).
pub fn run(corpus: &Corpus, mesh: &CpuMesh, mesh_name: &str, speaker: Option<&str>, json: Option<&Path>, out: Option<&Path>) -> anyhow::Result<ExitCode> {
    if let Some(o) = out {
        anyhow::bail!("{}: --out draws marker placements; {} is a blendshape corpus (units = \"{}\") and has no markers", o.display(), corpus.root.display(), corpus.units);
    }
    let u = corpus
        .utterances
        .iter()
        .find(|u| speaker.is_none_or(|s| u.speaker == s))
        .with_context(|| format!("{}: no utterance of speaker `{}`", corpus.manifest_path.display(), speaker.unwrap_or("")))?;
    let channels = corpus.load_track(u)?.columns;
    let map = BlendMap::for_mesh_with(&channels, &mesh.target_names, &corpus.blendshapes);
    let driven: std::collections::BTreeSet<usize> = map.mapped.iter().map(|m| m.target).collect();
    let undriven: Vec<&String> = mesh.target_names.iter().enumerate().filter(|(i, _)| !driven.contains(i)).map(|(_, n)| n).collect();
    println!(
        "{}: {} channels (of {}) on {mesh_name}: {} mapped onto {} of its {} morph targets, {} unmapped",
        corpus.name,
        channels.len(),
        u.id,
        map.mapped.len(),
        driven.len(),
        mesh.target_names.len(),
        map.unmapped.len()
    );
    println!("{:<28} {:<18} {:>6}  rule", "channel", "target", "factor");
    for (c, ch) in channels.iter().enumerate() {
        if let Some(m) = map.mapped.iter().find(|m| m.column == c) {
            println!("{:<28} {:<18} {:>6.2}  {}", ch, m.target_name, m.factor, m.rule);
        } else if let Some(un) = map.unmapped.iter().find(|m| m.column == c) {
            println!("{:<28} unmapped: {}", ch, un.reason);
        }
    }
    if !undriven.is_empty() {
        println!("targets no channel drives: {}", undriven.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", "));
    }
    for k in &map.unused_overrides {
        println!("note: [blendshapes]: `{k}` is not a channel of the tracks: ignored");
    }
    if let Some(j) = json {
        let doc = serde_json::json!({
            "corpus": corpus.name,
            "mesh": mesh_name,
            "take": u.id,
            "mapped": map.mapped,
            "unmapped": map.unmapped,
            "undriven_targets": undriven,
            "unused_overrides": map.unused_overrides,
        });
        let text = serde_json::to_string_pretty(&doc)? + "\n";
        talkface::io::write_bytes_atomic(j, text.as_bytes()).with_context(|| format!("{}: cannot write", j.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
