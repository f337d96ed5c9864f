//! `cargo bench --bench render`: frame time at 1280×720 of a face with 18
//! markers, deformed on the CPU (rig + sparse weights + normals, uploaded)
//! against on the GPU (the vertex shader sums the weighted displacements),
//! on whatever adapter wgpu opens (lavapipe on the project's CI machine).
//! The face: `$TALKFACE_BENCH_MESH`, else the shared ICT face, else the
//! built-in face; `$TALKFACE_BENCH_FRAMES` frames each (default 60). A
//! whole frame waits for the GPU, so this is a report of its own, not a
//! divan loop.

#[path = "support/mod.rs"]
mod support;

use std::time::Instant;

use anyhow::Context;

use talkface::animate::deform::{DeformOptions, Deformer};
use talkface::mesh::io::landmarks::Landmarks;
use talkface::animate::rig::{MarkerLayout, Rig, RigOptions, RigState};
use talkface::mesh::CpuMesh;
use talkface::render::{Camera, MarkerCloud, MeshPose, Palette, Pane, Renderer, Scene};

const WARMUP: usize = 5;

/// 18 markers: the file's 12 marker sites and 6 more of its landmarks.
fn eighteen(lm: &Landmarks) -> (MarkerLayout, Vec<[f64; 3]>) {
    let mut names: Vec<String> = lm.markers.iter().map(|m| m.name.clone()).collect();
    let mut neutral: Vec<[f64; 3]> = lm.markers.iter().map(|m| m.position_m.map(|v| v as f64 * 1000.0)).collect();
    for l in lm.landmarks.iter().filter(|l| l.name.contains("nose") || l.name.contains("lip") || l.name.contains("jaw")).take(18usize.saturating_sub(names.len())) {
        if names.contains(&l.name) {
            continue;
        }
        names.push(l.name.clone());
        neutral.push(l.position_m.map(|v| v as f64 * 1000.0));
    }
    let cols = (0..names.len()).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let width = 3 * names.len();
    (MarkerLayout::new(names, cols, width, Some("mm")).expect("valid layout"), neutral)
}

fn frame_row(neutral: &[[f64; 3]], k: usize) -> Vec<f64> {
    let t = k as f64 / 60.0;
    neutral
        .iter()
        .enumerate()
        .flat_map(|(i, p)| {
            let a = (2.0 * std::f64::consts::PI * (3.0 + 0.1 * i as f64) * t).sin();
            [p[0] + 0.5 * a, p[1] - 3.0 * a.abs() * if p[1] < -40.0 { 1.0 } else { 0.2 }, p[2] + 0.7 * a]
        })
        .collect()
}

fn main() {
    support::report("bench render", || {
        let frames = match std::env::var("TALKFACE_BENCH_FRAMES") {
            Ok(v) => v.parse().with_context(|| format!("TALKFACE_BENCH_FRAMES={v}: not a count"))?,
            Err(_) => 60,
        };
        let (mesh, lm, name) = support::bench_face()?;
        let lm = lm.with_context(|| format!("{name}: no landmarks file beside it"))?;
        bench_render(&mesh, &lm, &name, frames)
    });
}

fn bench_render(mesh: &CpuMesh, lm: &Landmarks, mesh_name: &str, frames: usize) -> anyhow::Result<()> {
    let (layout, neutral) = eighteen(lm);
    let rig = Rig::new(&layout, &neutral, mesh, Some(lm), &RigOptions::default())?;
    let deformer = Deformer::new(mesh, &rig, &DeformOptions::default())?;
    let influences = deformer.gpu_influences(8);
    println!(
        "bench render: {} ({} vertices, {} triangles), {} markers, 1280x720, {} frames each",
        mesh_name,
        mesh.vertex_count(),
        mesh.triangle_count(),
        rig.len(),
        frames
    );
    let rows: Vec<Vec<f64>> = (0..frames + WARMUP).map(|k| frame_row(&neutral, k)).collect();
    for samples in [1u32, 4] {
        let renderer = Renderer::headless(samples)?;
        if samples == 1 {
            println!("adapter: {}", renderer.ctx.adapter_name());
        }
        let gpu_deform = renderer.gpu_deformation();
        let gpu_mesh = renderer.upload(mesh, 1, gpu_deform.then_some(&influences))?;
        let target = renderer.target(1280, 720)?;
        let camera = Camera::framing_face(mesh, &rig.sites_m());
        let scene_of = |pose: MeshPose, markers: Vec<[f32; 3]>| Scene {
            panes: vec![Pane { pose, markers: vec![MarkerCloud { positions_m: markers, style: Palette::MEASURED }] }],
            camera,
            show_mesh: true,
            show_wireframe: false,
            show_markers: true,
            background: [0.92, 0.92, 0.92],
            cutaway: None,
        };
        let mut state = RigState::new(&rig);
        let n = rig.len();
        let mut disp = vec![[0.0f32; 3]; n];
        let mut marks = vec![[0.0f32; 3]; n];
        let mut pos = vec![Vec::new(); mesh.primitives.len()];
        let mut nrm = vec![Vec::new(); mesh.primitives.len()];
        let wait = |r: &Renderer| r.ctx.device.poll(wgpu::PollType::wait_indefinitely()).map(|_| ()).map_err(|e| anyhow::anyhow!("{e}"));
        // CPU deformation.
        let mut cpu_deform = 0.0;
        let mut t0 = Instant::now();
        for (k, row) in rows.iter().enumerate() {
            if k == WARMUP {
                wait(&renderer)?;
                t0 = Instant::now();
                cpu_deform = 0.0;
            }
            let td = Instant::now();
            rig.pose_m_into(row, &mut state, Some(&mut disp), Some(&mut marks))?;
            deformer.apply_with_normals(&disp, &mut pos, &mut nrm)?;
            cpu_deform += td.elapsed().as_secs_f64();
            renderer.render(Some(&gpu_mesh), &scene_of(MeshPose::Cpu { positions: pos.clone(), normals: nrm.clone() }, marks.clone()), &target)?;
            wait(&renderer)?;
        }
        let cpu = t0.elapsed().as_secs_f64() / frames as f64;
        // The same with back faces culled, as `render` draws sequences
        // where that leaves the neutral face as it is.
        let mut renderer = renderer;
        let neutral = Scene { panes: vec![Pane { pose: MeshPose::Neutral, markers: vec![] }], show_markers: false, ..scene_of(MeshPose::Neutral, vec![]) };
        if renderer.cull_back_faces_if_unseen(&gpu_mesh, &neutral, &target)? {
            let mut t0 = Instant::now();
            for (k, row) in rows.iter().enumerate() {
                if k == WARMUP {
                    wait(&renderer)?;
                    t0 = Instant::now();
                }
                rig.pose_m_into(row, &mut state, Some(&mut disp), Some(&mut marks))?;
                deformer.apply_with_normals(&disp, &mut pos, &mut nrm)?;
                renderer.render(Some(&gpu_mesh), &scene_of(MeshPose::Cpu { positions: pos.clone(), normals: nrm.clone() }, marks.clone()), &target)?;
                wait(&renderer)?;
            }
            let culled = t0.elapsed().as_secs_f64() / frames as f64;
            println!("{}x MSAA: CPU deformation, back faces culled {:6.2} ms/frame ({:5.1} frames/s)", renderer.samples(), culled * 1e3, 1.0 / culled);
        } else {
            println!("{}x MSAA: back faces show on this mesh: not culled", renderer.samples());
        }
        let renderer = renderer;
        if !gpu_deform {
            println!(
                "{}x MSAA: CPU deformation {:6.2} ms/frame ({:5.1} frames/s; deform+normals {:.2} ms)   GPU deformation: unavailable on this adapter",
                renderer.samples(),
                cpu * 1e3,
                1.0 / cpu,
                cpu_deform / frames as f64 * 1e3
            );
            continue;
        }
        // GPU deformation.
        let mut t0 = Instant::now();
        for (k, row) in rows.iter().enumerate() {
            if k == WARMUP {
                wait(&renderer)?;
                t0 = Instant::now();
            }
            rig.pose_m_into(row, &mut state, Some(&mut disp), Some(&mut marks))?;
            renderer.render(Some(&gpu_mesh), &scene_of(MeshPose::Gpu { displacements_m: disp.clone() }, marks.clone()), &target)?;
            wait(&renderer)?;
        }
        let gpu = t0.elapsed().as_secs_f64() / frames as f64;
        println!(
            "{}x MSAA: CPU deformation {:6.2} ms/frame ({:5.1} frames/s; deform+normals {:.2} ms)   GPU deformation {:6.2} ms/frame ({:5.1} frames/s)   faster: {}",
            renderer.samples(),
            cpu * 1e3,
            1.0 / cpu,
            cpu_deform / frames as f64 * 1e3,
            gpu * 1e3,
            1.0 / gpu,
            if cpu < gpu { "CPU" } else { "GPU" }
        );
    }
    println!("target: >= 30 frames/s on lavapipe (2 cores), >= 500 on a GPU");
    Ok(())
}
