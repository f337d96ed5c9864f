//! File → Export motion: the shown take's motion (the first estimate, else
//! the measured tracks) on the face shown, written by the same export as
//! `talkface export` ([`crate::export::job`]) on a worker thread, with a
//! progress bar under the transport. The mp4 is `talkface render --all`'s
//! layout (measured | each estimate) with the take's audio, rendered on the
//! viewer's own GPU device (a headless one where egui has none).

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use crate::animate::DeformMode;
use crate::export::job::{self, Face, Format};
use crate::export::Motion;
use crate::model::FaceModel;
use crate::render::GpuContext;
use crate::session::UtteranceView;

/// The File menu's label of a format.
pub fn label(format: Format) -> &'static str {
    match format {
        Format::Glb => "glTF animation (.glb)…",
        Format::ArkitCsv => "ARKit curves, Live Link Face CSV…",
        Format::ArkitJson => "ARKit curves, Audio2Face JSON…",
        Format::C3d => "Markers as C3D…",
        Format::Trc => "Markers as TRC (OpenSim)…",
        Format::Npy => "Markers as NPY…",
        Format::Mp4 => "Video with sound (.mp4)…",
    }
}

/// A running export: its progress and, once done, its outcome.
pub struct ExportJob {
    pub path: PathBuf,
    done: Arc<AtomicUsize>,
    total: usize,
    outcome: Arc<Mutex<Option<Result<Vec<String>, String>>>>,
}

impl ExportJob {
    /// Starts writing `format` of `view` to `path`: the first estimate
    /// (with `model`, whose PCA modes the glTF uses), else the measured
    /// tracks; `face` for the formats that pose one.
    /// `gpu`: the device the mp4 renders on (None: a headless one);
    /// `video_size`: its width × height.
    pub fn start(
        view: &UtteranceView,
        model: Option<&FaceModel>,
        face: Option<Face>,
        format: Format,
        path: PathBuf,
        gpu: Option<GpuContext>,
        video_size: (u32, u32),
    ) -> Result<ExportJob, String> {
        let (motion, model) = motion_of(view, model)?;
        if format == Format::Mp4 {
            let face = face.ok_or("the mp4 needs the face")?;
            return Ok(video::start(view, motion, model, face, path, gpu, video_size));
        }
        let total = motion.frames();
        let done = Arc::new(AtomicUsize::new(0));
        let outcome = Arc::new(Mutex::new(None));
        let (d, o, p) = (done.clone(), outcome.clone(), path.clone());
        std::thread::Builder::new()
            .name("talkface-export".into())
            .spawn(move || {
                let progress = |k: usize, _: usize| d.store(k, Ordering::Relaxed);
                let request = job::Request { motion: &motion, model: model.as_ref(), deform: DeformMode::Markers, progress: &progress };
                let r = job::write(&request, face.as_ref(), format, &p).map_err(|e| format!("{}: {e}", p.display()));
                *o.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
            })
            .map_err(|e| format!("cannot start the export: {e}"))?;
        Ok(ExportJob { path, done, total, outcome })
    }

    /// The progress bar; `Some(outcome)` once the export has finished.
    pub fn ui(&mut self, ui: &mut egui::Ui) -> Option<Result<Vec<String>, String>> {
        let finished = self.outcome.lock().unwrap_or_else(|e| e.into_inner()).take();
        if finished.is_some() {
            return finished;
        }
        let frac = self.done.load(Ordering::Relaxed) as f32 / self.total.max(1) as f32;
        let name = self.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        ui.add(egui::ProgressBar::new(frac).desired_width(240.0).text(format!("exporting {name}: {:.0}%", 100.0 * frac)));
        ui.ctx().request_repaint();
        None
    }
}

/// The motion of `view`: its first estimate (and the model it came from),
/// else its measured tracks.
fn motion_of(view: &UtteranceView, model: Option<&FaceModel>) -> Result<(Motion, Option<FaceModel>), String> {
    let (data, source, model) = match (view.estimates.first(), model) {
        (Some(e), Some(m)) => (&e.data, format!("{} estimate of {}", e.estimator.name(), view.audio_path.display()), Some(m.clone())),
        _ => match &view.measured {
            Some(x) => (x, format!("measured {}", view.id), None),
            None => return Err("nothing to export: the take has no estimate and no measured tracks".into()),
        },
    };
    let motion = Motion {
        columns: view.columns.clone(),
        units: view.marker_units.clone().or_else(|| model.as_ref().map(|m| m.meta.units.clone())).unwrap_or_else(|| "mm".into()),
        frame_rate_hz: view.frame_rate_hz,
        times_s: view.times_s.clone(),
        data: (0..data.nrows()).flat_map(|r| data.row(r).iter().copied().collect::<Vec<_>>()).collect(),
        source,
    };
    Ok((motion, model))
}

/// The mp4: every frame at 60 frames/s as `talkface render --all --out
/// X.mp4` draws it (measured | each estimate, at the File menu's video size,
/// 1280×720 unless changed; 4× MSAA), piped to
/// ffmpeg with the take's WAV.
mod video {
    use super::*;
    use crate::animate::Pose;
    use crate::corpus::Track;
    use crate::image::Image;
    use crate::render::{Camera, FramePipeline, MarkerCloud, MeshPose, Palette, Pane, Renderer, Scene};
    use crate::video::{FrameQueue, VideoError, VideoParams, VideoWriter, FPS};

    pub(super) fn start(
        view: &UtteranceView,
        motion: Motion,
        model: Option<FaceModel>,
        face: Face,
        path: PathBuf,
        gpu: Option<GpuContext>,
        size: (u32, u32),
    ) -> ExportJob {
        let frames = ((view.audio.duration_secs() * FPS as f64).round() as usize).max(1);
        let times: Vec<f64> = (0..frames).map(|k| k as f64 / FPS as f64).collect();
        let mut sources: Vec<(&'static str, Track)> = Vec::new();
        let track = |data: &nalgebra::DMatrix<f64>| {
            let flat = (0..data.nrows()).flat_map(|r| data.row(r).iter().copied().collect::<Vec<_>>()).collect();
            Track::from_columns(view.audio_path.clone(), view.times_s.clone(), view.columns.clone(), flat).resample_at(&times)
        };
        if let Some(m) = &view.measured {
            sources.push(("measured", track(m)));
        }
        if model.is_some() {
            sources.extend(view.estimates.iter().map(|e| (e.estimator.name(), track(&e.data))));
        }
        let done = Arc::new(AtomicUsize::new(0));
        let outcome = Arc::new(Mutex::new(None));
        let (d, o, p, audio) = (done.clone(), outcome.clone(), path.clone(), view.audio_path.clone());
        let spawned = std::thread::Builder::new().name("talkface-export-mp4".into()).spawn(move || {
            let r = write(&face, &motion, model.as_ref(), &sources, (frames, size), audio, &p, gpu, &d).map_err(|e| format!("{}: {e}", p.display()));
            *o.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
        });
        if let Err(e) = spawned {
            *outcome.lock().unwrap_or_else(|e| e.into_inner()) = Some(Err(format!("cannot start the export: {e}")));
        }
        ExportJob { path, done, total: frames, outcome }
    }

    /// Renders and encodes every frame; the note on what the video shows.
    #[allow(clippy::too_many_arguments)]
    fn write(
        face: &Face,
        motion: &Motion,
        model: Option<&FaceModel>,
        sources: &[(&'static str, Track)],
        (frames, (width, height)): (usize, (u32, u32)),
        audio: PathBuf,
        path: &std::path::Path,
        gpu: Option<GpuContext>,
        done: &AtomicUsize,
    ) -> Result<Vec<String>, String> {
        let mut animator = job::video_animator(face, motion, model).map_err(|e| e.to_string())?;
        let ctx = match gpu {
            Some(g) => g,
            None => GpuContext::new_headless().map_err(|e| e.to_string())?,
        };
        let mut renderer = Renderer::new(ctx, 4).map_err(|e| e.to_string())?;
        let gpu_mesh = renderer.upload(&animator.mesh, sources.len().max(1), None).map_err(|e| e.to_string())?;
        let camera = Camera::framing_face(&animator.mesh, &animator.rig.sites_m());
        let scene_of = |panes| Scene {
            panes,
            camera,
            show_mesh: true,
            show_wireframe: false,
            show_markers: true,
            background: [0.92, 0.92, 0.92],
            cutaway: None,
        };
        let neutral = scene_of((0..sources.len().max(1)).map(|_| Pane { pose: MeshPose::Neutral, markers: vec![] }).collect());
        let target = renderer.target(width, height).map_err(|e| e.to_string())?;
        renderer.cull_back_faces_if_unseen(&gpu_mesh, &Scene { show_markers: false, ..neutral }, &target).map_err(|e| e.to_string())?;
        let mut pipeline = FramePipeline::new(&renderer, width, height, 2).map_err(|e| e.to_string())?;
        let params = VideoParams { width, height, frames, audio: Some(audio) };
        let mut queue = FrameQueue::spawn(3, vec![VideoWriter::create(path, params).map_err(|e| e.to_string())?]);
        let put = |k: usize, image: Image, q: &mut FrameQueue<VideoError>| {
            done.store(k + 1, Ordering::Relaxed);
            q.send(k, image).map_err(|e| e.to_string())
        };
        let mut states: Vec<_> = sources.iter().map(|_| animator.state()).collect();
        let mut pose = Pose::default();
        let mut out = 0;
        for k in 0..frames {
            let mut panes = Vec::new();
            for (i, (name, track)) in sources.iter().enumerate() {
                animator.pose_into(track.row(k), &mut states[i], &mut pose).map_err(|e| e.to_string())?;
                let cloud = MarkerCloud { positions_m: pose.markers_m.clone(), style: Palette::for_source(name, 0) };
                panes.push(Pane { pose: MeshPose::Cpu { positions: pose.positions.clone(), normals: pose.normals.clone() }, markers: vec![cloud] });
            }
            if let Some(image) = pipeline.push(&renderer, Some(&gpu_mesh), &scene_of(panes)).map_err(|e| e.to_string())? {
                put(out, image, &mut queue)?;
                out += 1;
            }
        }
        for image in pipeline.drain(&renderer).map_err(|e| e.to_string())? {
            put(out, image, &mut queue)?;
            out += 1;
        }
        queue.finish().map_err(|e| e.to_string())?;
        let names: Vec<&str> = sources.iter().map(|(n, _)| *n).collect();
        Ok(vec![format!("{frames} frames {width}x{height} at {FPS} frames/s of {} with the take's audio", names.join(" | "))])
    }
}
