//! `cargo bench --bench deform`: the cost of the marker-driven deformation
//! on the CPU — precompute (rig + sparse geodesic RBF weights) and
//! per-frame deformation (positions, then positions and normals) with 1, 2
//! and all threads, plus the morph mode (NNLS fit + target blend) where the
//! mesh has targets. The 12 markers are the synthetic corpus's
//! (`synth::MARKERS`, neutral `synth::NEUTRAL_MM`), driven by a smooth
//! made-up motion of a few mm. The mesh: `$TALKFACE_BENCH_MESH`, else the
//! shared ICT face, else the built-in face (`support::bench_face`); its
//! landmarks are `<stem>.landmarks.toml` or `landmarks.toml` beside it.

#[path = "support/mod.rs"]
mod support;

use std::time::Instant;

use anyhow::bail;

use talkface::mesh::CpuMesh;
use talkface::animate::deform::{DeformOptions, Deformer, MorphFitOptions, MorphFitter};
use talkface::mesh::io::landmarks::Landmarks;
use talkface::animate::rig::{MarkerLayout, Rig, RigOptions, RigState};
use talkface::synth::{MARKERS, NEUTRAL_MM};

fn main() {
    divan::main();
    support::report("bench deform", || {
        let (mesh, landmarks, name) = support::bench_face()?;
        bench_deform(&mesh, landmarks.as_ref(), &name)
    });
}

/// The synthetic corpus's 12 markers and their neutral (mm).
fn synth_layout() -> anyhow::Result<(MarkerLayout, Vec<[f64; 3]>)> {
    let names: Vec<String> = MARKERS.iter().map(|s| s.to_string()).collect();
    let cols = (0..names.len()).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let layout = MarkerLayout::new(names, cols, 3 * MARKERS.len(), Some("mm"))?;
    Ok((layout, NEUTRAL_MM.to_vec()))
}

/// One frame of positions and normals, all threads (divan's statistics).
#[divan::bench(sample_count = 50)]
fn apply_with_normals(b: divan::Bencher) {
    let (mesh, landmarks, _) = support::bench_face().expect("a face");
    let (layout, neutral) = synth_layout().expect("layout");
    let rig = Rig::new(&layout, &neutral, &mesh, landmarks.as_ref(), &RigOptions::default()).expect("rig");
    let deformer = Deformer::new(&mesh, &rig, &DeformOptions::default()).expect("deformer");
    let mut state = RigState::new(&rig);
    let disp = rig.displacements_m(&motion_row(7), &mut state).expect("frame");
    let mut pos = vec![Vec::new(); mesh.primitives.len()];
    let mut nrm = vec![Vec::new(); mesh.primitives.len()];
    b.bench_local(|| deformer.apply_with_normals(&disp, &mut pos, &mut nrm).expect("apply"));
}

/// Frames timed per configuration.
const FRAMES: usize = 200;
/// Untimed frames first (caches, thread start-up).
const WARMUP: usize = 10;

/// Times the deformation of `mesh` by the synthetic corpus's 12 markers
/// and prints the figures.
fn bench_deform(mesh: &CpuMesh, landmarks: Option<&Landmarks>, mesh_name: &str) -> anyhow::Result<()> {
    let (layout, neutral) = synth_layout()?;

    // Precompute, best of 5.
    let mut rig_secs = f64::INFINITY;
    let mut def_secs = f64::INFINITY;
    let mut rig = None;
    let mut deformer = None;
    for _ in 0..5 {
        let t0 = Instant::now();
        let r = Rig::new(&layout, &neutral, mesh, landmarks, &RigOptions::default())?;
        rig_secs = rig_secs.min(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        let d = Deformer::new(mesh, &r, &DeformOptions::default())?;
        def_secs = def_secs.min(t0.elapsed().as_secs_f64());
        rig = Some(r);
        deformer = Some(d);
    }
    let (Some(rig), Some(deformer)) = (rig, deformer) else { bail!("no precompute run") };
    let stats = deformer.stats();
    let method = match &rig.method {
        talkface::animate::rig::RigMethod::Landmarks { path } => format!("landmarks {}", path.display()),
        talkface::animate::rig::RigMethod::Procrustes { matched, .. } => format!("Procrustes on {} names", matched.len()),
        talkface::animate::rig::RigMethod::Cloud => "cloud alignment".to_string(),
        talkface::animate::rig::RigMethod::Sites { fit, anchors, .. } => format!("sites ({fit} on {} anchors)", anchors.len()),
        talkface::animate::rig::RigMethod::RigFile { markers, .. } => format!("rig file ({} markers)", markers.len()),
    };
    println!(
        "bench deform: {} — {} vertices, {} triangles, {} primitives; {} markers (rig: {method})",
        mesh_name,
        mesh.vertex_count(),
        mesh.triangle_count(),
        mesh.primitives.len(),
        rig.len()
    );
    println!(
        "precompute (best of 5, {} rayon threads): rig {:.2} ms, deformer {:.2} ms — {} weights, at most {} per vertex, \
         {} vertices move, {} normals recomputed per frame",
        rayon::current_num_threads(),
        rig_secs * 1e3,
        def_secs * 1e3,
        stats.nonzeros,
        stats.max_per_vertex,
        stats.moving_vertices,
        stats.normal_vertices
    );

    // The frames: marker rows in mm, through the rig to mesh-space displacements.
    let mut state = RigState::new(&rig);
    let mut frames = Vec::with_capacity(FRAMES + WARMUP);
    let t0 = Instant::now();
    for f in 0..FRAMES + WARMUP {
        let row = motion_row(f);
        frames.push(rig.displacements_m(&row, &mut state)?);
    }
    let rig_frame_secs = t0.elapsed().as_secs_f64() / (FRAMES + WARMUP) as f64;

    let n = mesh.primitives.len();
    let mut pos = vec![Vec::new(); n];
    let mut nrm = vec![Vec::new(); n];
    let all = std::thread::available_parallelism().map(|p| p.get()).unwrap_or(1);
    let mut threads = vec![1, 2];
    if all > 2 {
        threads.push(all);
    }
    println!(
        "CPU deformation, mean of {FRAMES} frames ({WARMUP} untimed first); rig frame -> displacements {:.4} ms",
        rig_frame_secs * 1e3
    );
    println!("  threads   positions ms/frame   positions + normals ms/frame");
    for &t in &threads {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
        let (p_secs, pn_secs) = pool.install(|| -> anyhow::Result<(f64, f64)> {
            for d in &frames[..WARMUP] {
                deformer.apply_with_normals(d, &mut pos, &mut nrm)?;
            }
            let t0 = Instant::now();
            for d in &frames[WARMUP..] {
                deformer.apply(d, &mut pos)?;
                std::hint::black_box(&pos);
            }
            let p = t0.elapsed().as_secs_f64() / FRAMES as f64;
            let t0 = Instant::now();
            for d in &frames[WARMUP..] {
                deformer.apply_with_normals(d, &mut pos, &mut nrm)?;
                std::hint::black_box((&pos, &nrm));
            }
            Ok((p, t0.elapsed().as_secs_f64() / FRAMES as f64))
        })?;
        println!("  {t:>7}   {:>18.3}   {:>28.3}", p_secs * 1e3, pn_secs * 1e3);
    }
    // For scale: the full smooth-normal recomputation of every primitive.
    let t0 = Instant::now();
    let mut copy = mesh.clone();
    for (p, q) in copy.primitives.iter_mut().zip(&pos) {
        p.positions_m.clone_from(q);
    }
    let clone_secs = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    copy.compute_normals();
    println!(
        "  (for comparison: CpuMesh::compute_normals on every vertex {:.3} ms, one thread; mesh copy {:.3} ms)",
        t0.elapsed().as_secs_f64() * 1e3,
        clone_secs * 1e3
    );

    // Morph mode.
    if mesh.target_names.is_empty() {
        println!("morph mode: the mesh has no morph targets");
        return Ok(());
    }
    let mut fitter = MorphFitter::new(mesh, &rig, &MorphFitOptions::default())?;
    let mut w = vec![0.0f32; fitter.targets()];
    for d in &frames[..WARMUP] {
        fitter.fit(d, &mut w)?;
    }
    let t0 = Instant::now();
    let mut resid = 0.0;
    for d in &frames[WARMUP..] {
        resid += fitter.fit(d, &mut w)?.residual_rms_m;
    }
    let fit_secs = t0.elapsed().as_secs_f64() / FRAMES as f64;
    let t0 = Instant::now();
    for d in &frames[WARMUP..WARMUP + 50] {
        fitter.fit(d, &mut w)?;
        MorphFitter::apply(mesh, &w, &mut pos)?;
        std::hint::black_box(&pos);
    }
    let blend_secs = t0.elapsed().as_secs_f64() / 50.0;
    println!(
        "morph mode ({} targets): NNLS fit {:.4} ms/frame (mean marker residual {:.2} mm on this made-up motion), \
         fit + blend positions {:.3} ms/frame (one thread)",
        fitter.targets(),
        fit_secs * 1e3,
        resid / FRAMES as f64 * 1e3,
        blend_secs * 1e3
    );
    Ok(())
}

/// A frame of the 12 synthetic markers (mm): the neutral plus a jaw
/// opening (chin and lower lip down and back), lip spreading and rounding
/// at incommensurate rates, a few mm each.
fn motion_row(frame: usize) -> Vec<f64> {
    let t = frame as f64 / 60.0;
    let jaw = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * 3.1 * t).cos(); // 0..1
    let spread = (2.0 * std::f64::consts::PI * 1.3 * t).sin(); // -1..1
    let mut row = Vec::with_capacity(3 * MARKERS.len());
    for (name, p) in MARKERS.iter().zip(NEUTRAL_MM) {
        let side = p[0].signum();
        let (jaw_gain, lip) = match *name {
            n if n.starts_with("chin") => (1.0, 0.0),
            n if n.starts_with("lower_lip") => (0.85, 0.3),
            n if n.starts_with("upper_lip") => (0.03, 0.3),
            n if n.starts_with("lip_corner") => (0.45, 1.0),
            _ => (0.24, 0.3),
        };
        row.push(p[0] + side * 3.0 * lip * spread);
        row.push(p[1] - 12.0 * jaw_gain * jaw + 1.0 * lip * spread);
        row.push(p[2] - 4.0 * jaw_gain * jaw - 2.0 * lip * spread);
    }
    row
}
