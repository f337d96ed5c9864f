use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};

use talkface::mesh::io::{gltf, gltf_check, obj};
use talkface::mesh::CpuMesh;
use talkface::preview;

#[derive(Debug, Args)]
pub struct MeshArgs {
    #[command(subcommand)]
    pub command: MeshCommand,
}

#[derive(Debug, Subcommand)]
pub enum MeshCommand {
    /// Write the project's procedural head: a GLB with ARKit-named mouth morph
    /// targets and its marker sites (landmarks TOML).
    Procedural(ProceduralArgs),
    /// Convert a Wavefront OBJ head (plus blendshape OBJs) or a glTF file into a GLB with morph targets.
    Import(ImportArgs),
    /// Render a mesh on the CPU into a PNG (front view by default).
    Preview(PreviewArgs),
    /// Print a mesh's primitives, counts, bounds and morph targets, and check its glTF structure.
    Info(InfoArgs),
}

#[derive(Debug, Args)]
pub struct ProceduralArgs {
    /// Output GLB (written atomically).
    #[arg(long, short, value_name = "FILE.glb", default_value = "assets/default_face.glb")]
    pub out: PathBuf,
    /// Output landmarks TOML (default: beside --out, FILE.landmarks.toml).
    #[arg(long, value_name = "FILE.toml")]
    pub landmarks: Option<PathBuf>,
    /// Replace outputs that exist.
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Args)]
pub struct ImportArgs {
    /// Neutral head as Wavefront OBJ (quads, n-gons or triangles; v/vt/vn faces).
    #[arg(long, value_name = "NEUTRAL.obj", conflicts_with = "gltf", required_unless_present = "gltf")]
    pub obj: Option<PathBuf>,
    /// A blendshape OBJ with the neutral's topology, as NAME=FILE (repeatable).
    #[arg(long = "morph", value_name = "NAME=SHAPE.obj", value_parser = parse_name_path, requires = "obj")]
    pub morphs: Vec<(String, PathBuf)>,
    /// Length unit of the OBJ files (scaled to metres).
    #[arg(long, default_value = "m", value_name = "m|cm|mm")]
    pub units: obj::Units,
    /// Or: a .gltf / .glb file to flatten (node transforms applied) and re-export.
    #[arg(long, value_name = "FILE.gltf")]
    pub gltf: Option<PathBuf>,
    /// Output GLB (written atomically).
    #[arg(long, short, value_name = "FILE.glb")]
    pub out: PathBuf,
    /// Replace outputs that exist.
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Args)]
pub struct PreviewArgs {
    /// Mesh to render (.glb or .gltf).
    pub mesh: PathBuf,
    /// Output PNG (written atomically).
    #[arg(long, short, value_name = "FILE.png")]
    pub out: PathBuf,
    /// Replace outputs that exist.
    #[arg(long)]
    pub force: bool,
    /// Morph weight as NAME=WEIGHT (repeatable), e.g. jawOpen=1.0.
    #[arg(long = "morph", value_name = "NAME=WEIGHT", value_parser = parse_name_weight)]
    pub morphs: Vec<(String, f32)>,
    /// Camera azimuth in degrees (0 = front, 90 = from the subject's left); several
    /// comma-separated values render the views side by side.
    #[arg(long, default_value = "0", value_delimiter = ',', allow_negative_numbers = true, value_name = "DEG")]
    pub yaw: Vec<f32>,
    /// Camera elevation in degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_name = "DEG")]
    pub pitch: f32,
    /// Width of each view in pixels.
    #[arg(long, default_value_t = 512)]
    pub width: u32,
    /// Height in pixels.
    #[arg(long, default_value_t = 512)]
    pub height: u32,
    /// Vertical field of view in degrees.
    #[arg(long, default_value_t = 25.0)]
    pub fov: f32,
    /// Frame the face (the front of the head) instead of the whole mesh.
    #[arg(long)]
    pub face: bool,
    /// Point to look at, X,Y,Z in metres (overrides --face).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, value_name = "X,Y,Z")]
    pub target: Option<Vec<f32>>,
    /// Camera distance from the target in metres.
    #[arg(long, value_name = "M")]
    pub distance: Option<f32>,
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Mesh (.glb or .gltf).
    pub mesh: PathBuf,
}

fn parse_name_path(s: &str) -> Result<(String, PathBuf), String> {
    let (n, p) = s.split_once('=').ok_or_else(|| format!("`{s}`: expected NAME=FILE"))?;
    if n.is_empty() || p.is_empty() {
        return Err(format!("`{s}`: expected NAME=FILE"));
    }
    Ok((n.to_string(), PathBuf::from(p)))
}

fn parse_name_weight(s: &str) -> Result<(String, f32), String> {
    let (n, w) = s.split_once('=').ok_or_else(|| format!("`{s}`: expected NAME=WEIGHT"))?;
    let w: f32 = w.parse().map_err(|_| format!("`{s}`: `{w}` is not a number"))?;
    if n.is_empty() || !w.is_finite() {
        return Err(format!("`{s}`: expected NAME=WEIGHT"));
    }
    Ok((n.to_string(), w))
}

pub fn run(args: MeshArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        MeshCommand::Procedural(a) => procedural(a),
        MeshCommand::Import(a) => import(a),
        MeshCommand::Preview(a) => preview_cmd(a),
        MeshCommand::Info(a) => info(a),
    }
}

fn summary(mesh: &CpuMesh) -> String {
    format!(
        "{} primitives, {} vertices, {} triangles, {} morph targets",
        mesh.primitives.len(),
        mesh.vertex_count(),
        mesh.triangle_count(),
        mesh.target_names.len()
    )
}

fn procedural(a: ProceduralArgs) -> anyhow::Result<ExitCode> {
    let t = std::time::Instant::now();
    let landmarks = a.landmarks.clone().unwrap_or_else(|| landmarks_path_for(&a.out));
    super::refuse_overwrite(&a.out, a.force)?;
    super::refuse_overwrite(&landmarks, a.force)?;
    let head = talkface::synth::procedural::write(&a.out, &landmarks)?;
    let size = std::fs::metadata(&a.out).map(|m| m.len()).unwrap_or(0);
    eprintln!("{}: {}, {} bytes ({:.1} s)", a.out.display(), summary(&head.mesh), size, t.elapsed().as_secs_f64());
    for m in &head.landmarks.markers {
        let target = talkface::synth::procedural::MARKER_SITES.iter().find(|s| s.0 == m.name).map(|s| s.2).unwrap_or(m.position_m);
        let d: f32 = (0..3).map(|k| (m.position_m[k] - target[k]).powi(2)).sum::<f32>().sqrt();
        eprintln!("  marker {:<18} vertex {:>6}  {:.1} mm from the ICT site", m.name, m.vertex, d * 1000.0);
    }
    eprintln!("{}: {} markers, {} landmarks", landmarks.display(), head.landmarks.markers.len(), head.landmarks.landmarks.len());
    Ok(ExitCode::SUCCESS)
}

fn import(a: ImportArgs) -> anyhow::Result<ExitCode> {
    super::refuse_overwrite(&a.out, a.force)?;
    let mesh = match (&a.obj, &a.gltf) {
        (Some(o), _) => obj::import_obj(o, &a.morphs, a.units)?,
        (None, Some(g)) => gltf::load(g)?,
        (None, None) => bail!("give --obj or --gltf"),
    };
    gltf::write_glb(&mesh, &a.out, &gltf::ExportOptions::default())?;
    let report = gltf_check::check_file(&a.out)?;
    if !report.is_ok() {
        bail!("{}: the written file fails the structural check: {}", a.out.display(), report.errors.join("; "));
    }
    eprintln!("{}: {}", a.out.display(), summary(&mesh));
    Ok(ExitCode::SUCCESS)
}

fn preview_cmd(a: PreviewArgs) -> anyhow::Result<ExitCode> {
    super::refuse_overwrite(&a.out, a.force)?;
    let mesh = gltf::load(&a.mesh)?;
    let weights = preview_weights(&mesh, &a.morphs).with_context(|| a.mesh.display().to_string())?;
    let posed = mesh.apply_morph_weights(&weights)?;
    let (mut target, mut distance) = if a.face { face_framing(&mesh) } else { (None, None) };
    if let Some(t) = &a.target {
        if t.len() != 3 {
            bail!("--target needs 3 numbers X,Y,Z, got {}", t.len());
        }
        target = Some([t[0], t[1], t[2]]);
    }
    if a.distance.is_some() {
        distance = a.distance;
    }
    let mut views = Vec::new();
    for &yaw in &a.yaw {
        let opts = preview::PreviewOptions {
            width: a.width,
            height: a.height,
            yaw_deg: yaw,
            pitch_deg: a.pitch,
            fov_y_deg: a.fov,
            target_m: target,
            distance_m: distance,
            ..Default::default()
        };
        views.push(preview::render(&posed, &opts));
    }
    let image = talkface::image::Image::side_by_side(&views);
    image.write_png(&a.out)?;
    eprintln!("{}: {}x{} ({} view{})", a.out.display(), image.width, image.height, views.len(), if views.len() == 1 { "" } else { "s" });
    Ok(ExitCode::SUCCESS)
}

/// The mesh's default weights (glTF `mesh.weights`), with the `--morph` pairs set over them.
fn preview_weights(mesh: &CpuMesh, pairs: &[(String, f32)]) -> Result<Vec<f32>, talkface::mesh::MeshError> {
    let given = mesh.weights_from_pairs(pairs)?;
    let mut w = mesh.default_weights.clone();
    w.resize(given.len(), 0.0);
    for (name, _) in pairs {
        if let Some(i) = mesh.target_index(name) {
            w[i] = given[i];
        }
    }
    Ok(w)
}

/// Target and distance that frame the front of the head (the upper 60% of the
/// bounds' height, centred on the bounds in x and z).
fn face_framing(mesh: &CpuMesh) -> (Option<[f32; 3]>, Option<f32>) {
    match mesh.bounds() {
        Some(b) => {
            let c = b.center();
            let s = b.size();
            let y = b.max[1] - 0.38 * s[1];
            (Some([c[0], y, c[2]]), Some(2.9 * s[0].max(0.6 * s[1])))
        }
        None => (None, None),
    }
}

fn info(a: InfoArgs) -> anyhow::Result<ExitCode> {
    let mesh = gltf::load(&a.mesh)?;
    println!("{}: mesh `{}`: {}", a.mesh.display(), mesh.name, summary(&mesh));
    for (i, p) in mesh.primitives.iter().enumerate() {
        let b = p.bounds().map(|b| format!("{:.4?}..{:.4?}", b.min, b.max)).unwrap_or_default();
        println!(
            "  primitive {i} `{}`: {} vertices, {} triangles{}{}, base colour {:?}, bounds {b}",
            p.name,
            p.vertex_count(),
            p.triangle_count(),
            if p.uvs.is_some() { ", uv" } else { "" },
            if p.colors.is_some() { ", colours" } else { "" },
            p.material.base_color
        );
    }
    if !mesh.target_names.is_empty() {
        println!("  morph targets: {}", mesh.target_names.join(", "));
    }
    let report = gltf_check::check_file(&a.mesh)?;
    for w in &report.warnings {
        println!("  warning: {w}");
    }
    for e in &report.errors {
        println!("  error: {e}");
    }
    Ok(if report.is_ok() {
        println!("  structure: ok");
        ExitCode::SUCCESS
    } else {
        println!("  structure: {} errors", report.errors.len());
        ExitCode::from(1)
    })
}

fn landmarks_path_for(out: &Path) -> PathBuf {
    let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "face".into());
    out.with_file_name(format!("{stem}.landmarks.toml"))
}
