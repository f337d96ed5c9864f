//! Snapshot tests of the GPU renderer (headless; lavapipe in CI, and a second
//! pass on llvmpipe through wgpu's GL backend with `WGPU_BACKEND=gl`): neutral
//! face, a jaw-open frame, measured | neural | linear side by side, markers
//! alone, wireframe — on the project's default face and on the ICT face; and
//! the paths a lesser adapter takes (sRGB encoded in the shader, no GPU
//! deformation, no MSAA) against the same goldens.
#![cfg(feature = "viewer")]

use crate::common;
use crate::snapshot;

use std::path::Path;

use talkface::mesh::io::{gltf, landmarks::Landmarks};
use talkface::mesh::CpuMesh;
use talkface::render::{Camera, ColorPath, GpuContext, MarkerCloud, MeshPose, Palette, Pane, RenderError, Renderer, Scene};

/// A renderer on a software adapter, or None (skipped) when there is none.
/// `TALKFACE_REQUIRE_RENDER=1` (set by .ci/run) turns a missing adapter into a failure.
fn renderer(test: &str) -> Option<Renderer> {
    let required = std::env::var("TALKFACE_REQUIRE_RENDER").is_ok_and(|v| v == "1");
    match Renderer::headless(4) {
        Ok(r) if r.ctx.is_software() => Some(r),
        Ok(r) => {
            assert!(!required, "{test}: snapshots are made on lavapipe, but the adapter is {}", r.ctx.adapter_name());
            eprintln!("{test}: SKIPPED: goldens are lavapipe renders; this adapter is {}", r.ctx.adapter_name());
            None
        }
        Err(e) => {
            assert!(!required, "{test}: {e}");
            eprintln!("{test}: SKIPPED: {e}");
            None
        }
    }
}

/// Marker sites of the landmarks file, on a (possibly morphed) mesh.
fn sites(mesh: &CpuMesh, lm: &Landmarks) -> Vec<[f32; 3]> {
    lm.markers.iter().map(|m| mesh.primitives[m.primitive].positions_m[m.vertex as usize]).collect()
}

fn pose(mesh: &CpuMesh) -> MeshPose {
    MeshPose::Cpu {
        positions: mesh.primitives.iter().map(|p| p.positions_m.clone()).collect(),
        normals: mesh.primitives.iter().map(|p| p.normals.clone()).collect(),
    }
}

fn morphed(mesh: &CpuMesh, pairs: &[(&str, f32)]) -> CpuMesh {
    let pairs: Vec<(String, f32)> = pairs.iter().map(|(n, w)| (n.to_string(), *w)).collect();
    mesh.apply_morph_weights(&mesh.weights_from_pairs(&pairs).unwrap()).unwrap()
}

fn suite(r: &Renderer, tag: &str, mesh: &CpuMesh, lm: &Landmarks) {
    let neutral_sites = sites(mesh, lm);
    let camera = Camera::framing_face(mesh, &neutral_sites);
    let gpu = r.upload(mesh, 3, None).unwrap();
    let base = Scene {
        panes: vec![Pane { pose: MeshPose::Neutral, markers: vec![] }],
        camera,
        show_mesh: true,
        show_wireframe: false,
        show_markers: true,
        background: [0.92, 0.92, 0.92],
        cutaway: None,
    };
    let square = r.target(360, 400).unwrap();
    snapshot::check(&format!("{tag}_neutral"), &r.render_image(Some(&gpu), &base, &square).unwrap());

    let open = morphed(mesh, &[("jawOpen", 0.8)]);
    let jaw = Scene { panes: vec![Pane { pose: pose(&open), markers: vec![] }], ..base.clone() };
    snapshot::check(&format!("{tag}_jaw_open"), &r.render_image(Some(&gpu), &jaw, &square).unwrap());

    // Measured | neural | linear: three different mouths with their markers.
    let neural = morphed(mesh, &[("jawOpen", 0.5), ("mouthFunnel", 0.3)]);
    let linear = morphed(mesh, &[("jawOpen", 0.3), ("mouthSmile_L", 0.4), ("mouthSmile_R", 0.4)]);
    let cloud = |m: &CpuMesh, style| MarkerCloud { positions_m: sites(m, lm), style };
    let side = Scene {
        panes: vec![
            Pane { pose: pose(&open), markers: vec![cloud(&open, Palette::MEASURED)] },
            Pane { pose: pose(&neural), markers: vec![cloud(&neural, Palette::NEURAL)] },
            Pane { pose: pose(&linear), markers: vec![cloud(&linear, Palette::LINEAR)] },
        ],
        ..base.clone()
    };
    let wide = r.target(900, 400).unwrap();
    snapshot::check(&format!("{tag}_side_by_side"), &r.render_image(Some(&gpu), &side, &wide).unwrap());

    // Markers alone, the three clouds overlaid.
    let alone = Scene {
        panes: vec![Pane {
            pose: MeshPose::Hidden,
            markers: vec![cloud(&open, Palette::MEASURED), cloud(&neural, Palette::NEURAL), cloud(&linear, Palette::LINEAR)],
        }],
        ..base.clone()
    };
    let img = r.render_image(Some(&gpu), &alone, &square).unwrap();
    // Only markers: most pixels are background.
    let bg = img.rgba.chunks_exact(4).filter(|p| p[0] > 220 && p[1] > 220).count();
    assert!(bg > img.rgba.len() / 4 * 9 / 10, "markers-alone image is mostly not background");
    snapshot::check(&format!("{tag}_markers_alone"), &img);

    let wire = Scene { show_wireframe: true, panes: vec![Pane { pose: MeshPose::Neutral, markers: vec![cloud(mesh, Palette::MEASURED)] }], ..base };
    snapshot::check(&format!("{tag}_wireframe"), &r.render_image(Some(&gpu), &wire, &square).unwrap());
}

#[test]
fn default_face_snapshots() {
    let Some(r) = renderer("default_face_snapshots") else { return };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mesh = gltf::load(&root.join("assets/default_face.glb")).unwrap();
    let lm = Landmarks::load(&root.join("assets/default_face.landmarks.toml")).unwrap();
    suite(&r, "default", &mesh, &lm);
}

#[test]
fn ict_face_snapshots() {
    let Some(shared) = common::shared_dir("ict_face_snapshots") else { return };
    let Some(r) = renderer("ict_face_snapshots") else { return };
    let dir = shared.join("meshes/ict-face");
    let mesh = gltf::load(&dir.join("face.glb")).unwrap();
    let lm = Landmarks::load(&dir.join("landmarks.toml")).unwrap();
    suite(&r, "ict", &mesh, &lm);
}

#[test]
fn snapshot_comparison_catches_changes() {
    // The tolerance accepts the same image and rejects a visible change.
    let Some(r) = renderer("snapshot_comparison_catches_changes") else { return };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mesh = gltf::load(&root.join("assets/default_face.glb")).unwrap();
    let lm = Landmarks::load(&root.join("assets/default_face.landmarks.toml")).unwrap();
    let gpu = r.upload(&mesh, 1, None).unwrap();
    let scene = Scene {
        panes: vec![Pane { pose: MeshPose::Neutral, markers: vec![] }],
        camera: Camera::framing_face(&mesh, &sites(&mesh, &lm)),
        show_mesh: true,
        show_wireframe: false,
        show_markers: true,
        background: [0.92, 0.92, 0.92],
        cutaway: None,
    };
    let t = r.target(200, 220).unwrap();
    let a = r.render_image(Some(&gpu), &scene, &t).unwrap();
    let b = r.render_image(Some(&gpu), &scene, &t).unwrap();
    assert_eq!(a, b, "the same frame rendered twice differs");
    let open = morphed(&mesh, &[("jawOpen", 0.6)]);
    let c = r.render_image(Some(&gpu), &Scene { panes: vec![Pane { pose: pose(&open), markers: vec![] }], ..scene }, &t).unwrap();
    let (mean, p995, _) = snapshot::compare(&a, &c).unwrap();
    assert!(mean > snapshot::MEAN_TOL || p995 > snapshot::P995_TOL, "an open jaw passes as the neutral face: mean {mean}, p99.5 {p995}");
}

#[test]
fn gpu_deformation_matches_cpu_deformation() {
    use talkface::animate::deform::{DeformOptions, Deformer};
    use talkface::animate::rig::{MarkerLayout, Rig, RigOptions, RigState};
    let Some(r) = renderer("gpu_deformation_matches_cpu_deformation") else { return };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mesh = gltf::load(&root.join("assets/default_face.glb")).unwrap();
    let lm = Landmarks::load(&root.join("assets/default_face.landmarks.toml")).unwrap();
    let names: Vec<String> = lm.markers.iter().map(|m| m.name.clone()).collect();
    let neutral: Vec<[f64; 3]> = lm.markers.iter().map(|m| m.position_m.map(|v| v as f64 * 1000.0)).collect();
    let layout = MarkerLayout::new(names.clone(), (0..names.len()).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect(), 3 * names.len(), Some("mm")).unwrap();
    let rig = Rig::new(&layout, &neutral, &mesh, Some(&lm), &RigOptions::default()).unwrap();
    let deformer = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    // Open the jaw by 8 mm through the chin and lower-lip markers.
    let row: Vec<f64> = neutral
        .iter()
        .zip(&names)
        .flat_map(|(p, n)| if n.contains("chin") || n.contains("lower_lip") { [p[0], p[1] - 8.0, p[2] - 2.0] } else { *p })
        .collect();
    let mut state = RigState::new(&rig);
    let disp = rig.displacements_m(&row, &mut state).unwrap();
    let (mut pos, mut nrm) = (vec![Vec::new(); mesh.primitives.len()], vec![Vec::new(); mesh.primitives.len()]);
    deformer.apply_with_normals(&disp, &mut pos, &mut nrm).unwrap();
    let gpu = r.upload(&mesh, 1, Some(&deformer.gpu_influences(12))).unwrap();
    let scene = |pose| Scene {
        panes: vec![Pane { pose, markers: vec![] }],
        camera: Camera::framing_face(&mesh, &rig.sites_m()),
        show_mesh: true,
        show_wireframe: false,
        show_markers: true,
        background: [0.92, 0.92, 0.92],
        cutaway: None,
    };
    let t = r.target(240, 260).unwrap();
    let cpu_img = r.render_image(Some(&gpu), &scene(MeshPose::Cpu { positions: pos, normals: nrm }), &t).unwrap();
    let gpu_img = r.render_image(Some(&gpu), &scene(MeshPose::Gpu { displacements_m: disp }), &t).unwrap();
    let neutral_img = r.render_image(Some(&gpu), &scene(MeshPose::Neutral), &t).unwrap();
    // Same geometry (12 influences = exact); the GPU path keeps the neutral
    // normals, so the shading differs a little where the skin bends.
    let (mean, _, _) = snapshot::compare(&cpu_img, &gpu_img).unwrap();
    let (moved, _, _) = snapshot::compare(&cpu_img, &neutral_img).unwrap();
    assert!(mean < 0.6 && moved > 3.0 * mean, "cpu vs gpu {mean}, cpu vs neutral {moved}");
}

/// The paths of an adapter without view formats or vertex-stage storage
/// buffers (GLES 3, WebGL 2), forced on whatever adapter is here: the same
/// goldens within the same tolerance, and GPU deformation refused with a
/// clear error instead of a wgpu panic.
#[test]
fn downlevel_paths_match_the_goldens() {
    let Some(probe) = renderer("downlevel_paths_match_the_goldens") else { return };
    drop(probe);
    let mut ctx = GpuContext::new_headless().unwrap();
    ctx.caps.color = ColorPath::ShaderEncoded;
    ctx.caps.vertex_storage = false;
    let r = Renderer::new(ctx, 4).unwrap();
    assert!(!r.gpu_deformation());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mesh = gltf::load(&root.join("assets/default_face.glb")).unwrap();
    let lm = Landmarks::load(&root.join("assets/default_face.landmarks.toml")).unwrap();
    suite(&r, "default", &mesh, &lm);

    use talkface::animate::deform::{DeformOptions, Deformer};
    use talkface::animate::rig::{MarkerLayout, Rig, RigOptions};
    let names: Vec<String> = lm.markers.iter().map(|m| m.name.clone()).collect();
    let neutral: Vec<[f64; 3]> = lm.markers.iter().map(|m| m.position_m.map(|v| v as f64 * 1000.0)).collect();
    let layout = MarkerLayout::new(names.clone(), (0..names.len()).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect(), 3 * names.len(), Some("mm")).unwrap();
    let rig = Rig::new(&layout, &neutral, &mesh, Some(&lm), &RigOptions::default()).unwrap();
    let deformer = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    match r.upload(&mesh, 1, Some(&deformer.gpu_influences(8))) {
        Err(RenderError::Unsupported(m)) => assert!(m.contains("CPU deformation"), "{m}"),
        Err(e) => panic!("GPU deformation without vertex storage: {e}"),
        Ok(_) => panic!("GPU deformation accepted without vertex-stage storage buffers"),
    }
}

/// An adapter without 4x MSAA gets a 1-sample renderer that still draws.
#[test]
fn no_msaa_adapter_renders_single_sampled() {
    let Some(probe) = renderer("no_msaa_adapter_renders_single_sampled") else { return };
    drop(probe);
    let mut ctx = GpuContext::new_headless().unwrap();
    ctx.caps.max_samples = 1;
    let r = Renderer::new(ctx, 4).unwrap();
    assert_eq!(r.samples(), 1);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mesh = gltf::load(&root.join("assets/default_face.glb")).unwrap();
    let lm = Landmarks::load(&root.join("assets/default_face.landmarks.toml")).unwrap();
    let gpu = r.upload(&mesh, 1, None).unwrap();
    let scene = Scene {
        panes: vec![Pane { pose: MeshPose::Neutral, markers: vec![] }],
        camera: Camera::framing_face(&mesh, &sites(&mesh, &lm)),
        show_mesh: true,
        show_wireframe: false,
        show_markers: true,
        background: [0.92, 0.92, 0.92],
        cutaway: None,
    };
    let img = r.render_image(Some(&gpu), &scene, &r.target(360, 400).unwrap()).unwrap();
    let golden = talkface::image::Image::read_png(&root.join("tests/snapshots/default_neutral.png")).unwrap();
    // Without MSAA only the edges change: far below the difference of an
    // open jaw (snapshot_comparison_catches_changes), above zero.
    let (mean, _, _) = snapshot::compare(&img, &golden).unwrap();
    assert!(mean < 3.0, "1-sample render differs from the 4x golden by {mean}");
}

/// wgpu's errors come back as values: inside an error scope as
/// RenderError::Gpu naming what was being done, outside one recorded by the
/// context's handler instead of wgpu's default panic.
#[test]
fn wgpu_errors_are_errors_not_panics() {
    let Some(r) = renderer("wgpu_errors_are_errors_not_panics") else { return };
    let ctx = &r.ctx;
    let bad = || {
        ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("talkface test: 3 samples is invalid"),
            size: wgpu::Extent3d { width: 4, height: 4, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 3,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8Unorm,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
    };
    match ctx.scoped("make a test texture", bad) {
        Err(RenderError::Gpu { what, detail }) => {
            assert_eq!(what, "make a test texture");
            assert!(!detail.contains('\n') && detail.contains("sample"), "{detail}");
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("an invalid texture was accepted"),
    }
    // Outside a scope: recorded, not a panic; the next scoped call reports it.
    let _ = bad();
    let _ = ctx.device.poll(wgpu::PollType::wait_indefinitely());
    let err = ctx.scoped("do nothing", || ()).unwrap_err().to_string();
    assert!(err.contains("sample"), "{err}");
    assert!(ctx.scoped("do nothing", || ()).is_ok(), "the recorded error was reported twice");
}
