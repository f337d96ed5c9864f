//! `talkface render`: PNG frames of the face driven by measured and
//! estimated markers, with no display.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Args;
use nalgebra::DMatrix;

use talkface::animate::{Animator, DeformMode, Pose};
use talkface::corpus::Track;
use talkface::features::FrameTimes;
use talkface::animate::rig::{MarkerLayout, RigOptions, RigState};
use talkface::mesh::CpuMesh;
use talkface::synth::default_face;
use talkface::model::FaceModel;
use talkface::render::{Camera, CutAway, FramePipeline, GpuMesh, MarkerCloud, MeshPose, Palette, Pane, Renderer, Scene};
use talkface::video::{FrameQueue, FrameSink, VideoParams, VideoWriter};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Layout {
    /// measured | neural | linear side by side (those available).
    Side,
    /// One face (measured if given, else neural) with every marker cloud on it.
    Overlay,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Face mesh (.glb/.gltf); default: the built-in face.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// Marker sites on the mesh; default: <mesh>.landmarks.toml or landmarks.toml beside it
    /// (without one, the markers are aligned to the face automatically).
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// Trained model: with --audio, draws its neural and linear estimates.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Speech for the model's estimates.
    #[arg(long)]
    pub audio: Option<PathBuf>,
    /// Draw only this estimate of the model (neural, linear, ...; default: every
    /// estimator the model holds): measured | NAME with --tracks, NAME alone without.
    #[arg(long, value_name = "NAME")]
    pub estimator: Option<String>,
    /// Measured tracks (FORMAT.md CSV or C3D) of the same utterance.
    #[arg(long)]
    pub tracks: Option<PathBuf>,
    /// Render frame N of the timeline (the model's frames, else the tracks').
    #[arg(long, group = "which")]
    pub frame: Option<usize>,
    /// Render the frame at T seconds.
    #[arg(long, group = "which")]
    pub time: Option<f64>,
    /// Render every frame at 60 frames/s as OUT/frame_00000.png, ..., or, when OUT ends
    /// in .mp4, as an H.264 video with the --audio WAV as AAC (needs ffmpeg on PATH).
    #[arg(long, group = "which")]
    pub all: bool,
    #[arg(long, value_enum, default_value_t = Layout::Side)]
    pub layout: Layout,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// How markers move the mesh.
    #[arg(long, value_enum, default_value_t = DeformMode::default().into())]
    pub deform: super::config_args::DeformArg,
    #[arg(long)]
    pub wireframe: bool,
    #[arg(long)]
    pub no_mesh: bool,
    #[arg(long)]
    pub no_markers: bool,
    /// Cut the face open at the midsagittal plane and look from the speaker's left:
    /// the tongue, the teeth and the intraoral sensors (teal) show.
    #[arg(long)]
    pub cutaway: bool,
    /// Output PNG (or, with --all, a folder that receives frame_NNNNN.png, or an .mp4).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Replace output files that exist.
    #[arg(long)]
    pub force: bool,
    /// Ignore the corpus's rig file (<corpus>/rig/<mesh stem>.toml): the automatic placement.
    #[arg(long)]
    pub no_rig_file: bool,
}

/// One source of face vectors on its own timeline.
pub(super) struct Source {
    pub name: &'static str,
    pub track: Track,
}

pub(super) fn to_track(path: &Path, times: &[f64], columns: &[String], x: &DMatrix<f64>) -> Track {
    let data: Vec<f64> = (0..x.nrows()).flat_map(|r| x.row(r).iter().copied().collect::<Vec<_>>()).collect();
    Track::from_columns(path.to_owned(), times.to_vec(), columns.to_vec(), data)
}

/// The measured track restricted to (and ordered as) `columns`.
pub(super) fn select_columns(track: &Track, columns: &[String]) -> anyhow::Result<Track> {
    let missing: Vec<&String> = columns.iter().filter(|c| !track.columns.contains(c)).collect();
    if !missing.is_empty() {
        bail!(
            "{}: lacks the rig's columns {} (it has: {})",
            track.path.display(),
            missing.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", "),
            track.columns.join(", ")
        );
    }
    let idx: Vec<usize> = columns.iter().map(|c| track.columns.iter().position(|d| d == c).unwrap()).collect();
    let data = (0..track.frames()).flat_map(|f| idx.iter().map(move |&i| track.row(f)[i])).collect();
    Ok(Track::from_columns(track.path.clone(), track.times_s.clone(), columns.to_vec(), data))
}

use super::inputs::{corpus_of_tracks, load_tracks};

/// The frontal framing turned to the profile from the speaker's left
/// (+X), aimed at the mouth, for the cut-away view.
fn profile_camera(front: Camera, sites_m: &[[f32; 3]]) -> Camera {
    let mut c = front;
    c.yaw = std::f32::consts::FRAC_PI_2;
    let n = sites_m.len().max(1) as f32;
    let mean = |k: usize| sites_m.iter().map(|p| p[k]).sum::<f32>() / n;
    // The mouth and its 8 cm behind the lips fill the view.
    c.target_m = if sites_m.is_empty() { front.target_m } else { [mean(0), mean(1) + 0.01, mean(2) - 0.035] };
    c.distance_m = 0.32;
    c
}

pub fn run(args: RenderArgs) -> anyhow::Result<ExitCode> {
    let (width, height) = super::parse_size(&args.size, 16)?;
    let (mesh, landmarks) = load_face(&args)?;
    let model = match &args.model {
        Some(p) => Some(FaceModel::load(p)?),
        None => None,
    };
    if args.audio.is_some() && model.is_none() {
        bail!("--audio needs --model (the estimates come from a trained model)");
    }
    if args.tracks.is_none() && args.audio.is_none() {
        bail!("nothing to draw: give --tracks (measured) and/or --model with --audio (estimates)");
    }
    let measured = match &args.tracks {
        Some(p) => Some(load_tracks(p)?),
        None => None,
    };
    // The corpus the tracks belong to (`<corpus>/tracks/<id>.csv`): its
    // units, `orientation` and `[markers]` place the markers (FORMAT.md v1.1).
    let corpus = args.tracks.as_deref().and_then(corpus_of_tracks);
    // A blendshape corpus (or a model trained on one) poses the face by morph weights.
    if super::render_blend::applies(model.as_ref(), measured.as_ref(), corpus.as_ref()) {
        return super::render_blend::run(&args, mesh, model.as_ref(), measured.as_ref(), corpus.as_ref());
    }
    let mesh_name = args.mesh.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| default_face::NAME.into());
    let rig_options = corpus.as_ref().map(RigOptions::for_corpus).unwrap_or_default().with_rig_file(&mesh, &mesh_name, !args.no_rig_file)?;
    let (columns, layout, neutral) = marker_layout(model.as_ref(), measured.as_ref(), corpus.as_ref())?;
    let (sources, timeline) = sources_and_timeline(&args, model.as_ref(), measured.as_ref(), &columns)?;
    let mut animator = Animator::with_options(mesh, &layout, &neutral, landmarks.as_ref(), args.deform.into(), &rig_options)?;
    print_rig_notes(&animator);
    let times = frame_times(&args, &timeline)?;
    let resampled: Vec<Track> = sources.iter().map(|s| s.track.resample_at(&times)).collect();
    let mut renderer = Renderer::headless(4)?;
    let panes_needed = if args.layout == Layout::Side { sources.len() } else { 1 };
    let gpu_mesh = renderer.upload(&animator.mesh, panes_needed, None)?;
    let mut camera = Camera::framing_face(&animator.mesh, &animator.rig.sites_m());
    if args.cutaway {
        camera = profile_camera(camera, &animator.rig.sites_m());
    }
    let cutaway = args.cutaway.then(|| CutAway::midsagittal(&animator.mesh));
    let scene_of = |panes| Scene {
        panes,
        camera,
        show_mesh: !args.no_mesh,
        show_wireframe: args.wireframe,
        show_markers: !args.no_markers,
        background: [0.92, 0.92, 0.92],
        cutaway,
    };
    let frames = Frames::open(&args, times.len(), (width, height))?;
    let mut seq = Sequence::start(&mut renderer, &gpu_mesh, scene_of(vec![]), panes_needed, frames, (width, height))?;
    let mut states: Vec<_> = sources.iter().map(|_| animator.state()).collect();
    let mut pose = Pose::default();
    for k in 0..times.len() {
        let start = Instant::now();
        let rows: Vec<&[f64]> = resampled.iter().map(|t| t.row(k)).collect();
        let panes = frame_panes(&args, &mut animator, &sources, &rows, &mut states, &mut pose)?;
        seq.frame(&renderer, &gpu_mesh, &scene_of(panes), start)?;
    }
    seq.finish(&renderer, &args)?;
    report(&args, &sources, &states, times.len(), (width, height));
    Ok(ExitCode::SUCCESS)
}

/// The rig's notes and, when a rig file placed the markers, which.
fn print_rig_notes(animator: &Animator) {
    for note in &animator.rig.notes {
        eprintln!("talkface: note: {note}");
    }
    if let talkface::animate::rig::RigMethod::RigFile { path, markers, .. } = &animator.rig.method {
        eprintln!("talkface: rig file: {} ({} markers)", path.display(), markers.len());
    }
}

/// The face mesh and its marker sites (see [`super::inputs::load_face`]).
fn load_face(args: &RenderArgs) -> anyhow::Result<(CpuMesh, Option<talkface::mesh::io::landmarks::Landmarks>)> {
    let (mesh, landmarks, _) = super::inputs::load_face(args.mesh.as_deref(), args.landmarks.as_deref())?;
    Ok((mesh, landmarks))
}

/// The marker layout and its neutral pose: the model's columns and mean
/// face when there is a model, else the measured track's (a sensor absent
/// from the take, all-NaN columns, is left out of the face, with a note).
fn marker_layout(
    model: Option<&FaceModel>,
    measured: Option<&Track>,
    corpus: Option<&talkface::corpus::Corpus>,
) -> anyhow::Result<(Vec<String>, MarkerLayout, Vec<[f64; 3]>)> {
    Ok(match (model, measured) {
        (Some(m), _) => (m.meta.columns.clone(), MarkerLayout::from_model(m)?, MarkerLayout::from_model(m)?.model_mean(m)?),
        (None, Some(t)) => {
            let full = MarkerLayout::from_track(t, corpus.map(|c| c.units.as_str()))?;
            let (layout, absent) = full.without_absent(&t.data)?;
            for a in &absent {
                eprintln!("talkface: note: marker `{a}`: no finite value in {}: left out of the face", t.path.display());
            }
            let neutral = layout.mean_frame(&t.data)?;
            (t.columns.clone(), layout, neutral)
        }
        (None, None) => unreachable!(),
    })
}

/// The measured track and each of the model's estimates for --audio, in
/// `columns`, and the timeline to pick frames from (the model's frames when
/// there are estimates, else the track's).
pub(super) fn sources_and_timeline(
    args: &RenderArgs,
    model: Option<&FaceModel>,
    measured: Option<&Track>,
    columns: &[String],
) -> anyhow::Result<(Vec<Source>, Vec<f64>)> {
    let mut sources: Vec<Source> = Vec::new();
    if let Some(t) = measured {
        sources.push(Source { name: "measured", track: select_columns(t, columns)? });
    }
    let mut timeline: Vec<f64> = measured.map(|t| t.times_s.clone()).unwrap_or_default();
    if let (Some(m), Some(audio)) = (model, &args.audio) {
        let f = talkface::features::features_of_wav(audio, 0, &m.meta.features, &FrameTimes::Fixed)?;
        let inputs = DMatrix::from_row_slice(f.frames(), f.dims(), &f.data);
        for est in chosen_estimators(m, args)? {
            let x = talkface::pipeline::estimate(m, &inputs, est)?;
            sources.push(Source { name: est.name(), track: to_track(audio, &f.times_s, columns, &x) });
        }
        timeline = f.times_s.clone();
    }
    Ok((sources, timeline))
}

/// The model's estimators to draw: --estimator's, refused when the model
/// lacks it, else all of them.
fn chosen_estimators(m: &FaceModel, args: &RenderArgs) -> anyhow::Result<Vec<talkface::model::Estimator>> {
    let all = m.estimators();
    let Some(name) = &args.estimator else { return Ok(all) };
    let path = args.model.as_deref().unwrap_or(Path::new("")).display();
    let names = talkface::model::Estimator::names(&all);
    let est = talkface::model::Estimator::parse(name).map_err(|_| anyhow::anyhow!("--estimator {name}: not an estimator ({path} holds: {names})"))?;
    if !all.contains(&est) {
        bail!("--estimator {name}: {path} holds no such estimator (it has: {names})");
    }
    Ok(vec![est])
}

/// The panes of one frame: each source posed from its `rows` entry, side by
/// side, or one face (the first source's) carrying every marker cloud.
fn frame_panes(
    args: &RenderArgs,
    animator: &mut Animator,
    sources: &[Source],
    rows: &[&[f64]],
    states: &mut [RigState],
    pose: &mut Pose,
) -> anyhow::Result<Vec<Pane>> {
    let mut panes = Vec::new();
    let mut clouds = Vec::new();
    let mut overlay_pose = None;
    for (i, s) in sources.iter().enumerate() {
        animator.pose_into(rows[i], &mut states[i], pose)?;
        let cloud = MarkerCloud { positions_m: pose.markers_m.clone(), style: Palette::for_source(s.name, 0) };
        // Intraoral sensors show only in the cut-away (the skin hides them otherwise).
        let inner = (args.cutaway && !pose.intraoral_m.is_empty())
            .then(|| MarkerCloud { positions_m: pose.intraoral_m.clone(), style: Palette::intraoral(cloud.style) });
        let mesh_pose = MeshPose::Cpu { positions: pose.positions.clone(), normals: pose.normals.clone() };
        match args.layout {
            Layout::Side => panes.push(Pane { pose: mesh_pose, markers: [Some(cloud), inner].into_iter().flatten().collect() }),
            Layout::Overlay => {
                if overlay_pose.is_none() {
                    overlay_pose = Some(mesh_pose);
                }
                clouds.push(cloud);
                clouds.extend(inner);
            }
        }
    }
    if args.layout == Layout::Overlay {
        panes.push(Pane { pose: overlay_pose.unwrap_or(MeshPose::Neutral), markers: clouds });
    }
    Ok(panes)
}

/// The note on gap-filled markers and the one-line summary.
fn report(args: &RenderArgs, sources: &[Source], states: &[RigState], frames: usize, (width, height): (u32, u32)) {
    let filled: u64 = states.iter().map(|s| s.filled_total()).sum();
    if filled > 0 {
        eprintln!("talkface: note: {filled} marker positions were missing (NaN) and drawn at their last good position");
    }
    let what: Vec<&str> = sources.iter().map(|s| s.name).collect();
    println!(
        "{}: {} frame(s) {}x{} of {} on {}",
        args.out.display(),
        frames,
        width,
        height,
        what.join(" | "),
        args.mesh.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| default_face::NAME.into())
    );
}

/// The times to draw: every 1/60 s with --all (for an mp4 with --audio, as
/// many frames as the audio lasts, rounded to the nearest frame), --time,
/// else --frame N of the timeline.
pub(super) fn frame_times(args: &RenderArgs, timeline: &[f64]) -> anyhow::Result<Vec<f64>> {
    let fps = talkface::video::FPS as f64;
    Ok(if let (true, Some(audio)) = (is_video(args), &args.audio) {
        let secs = talkface::audio::read_wav(audio, 0)?.duration_secs();
        let n = ((secs * fps).round() as usize).max(1);
        (0..n).map(|k| k as f64 / fps).collect()
    } else if args.all {
        let end = timeline.last().copied().unwrap_or(0.0);
        (0..).map(|k| k as f64 / 60.0).take_while(|t| *t <= end + 1e-9).collect()
    } else if let Some(t) = args.time {
        vec![t]
    } else {
        let n = args.frame.unwrap_or(0);
        vec![*timeline.get(n).with_context(|| format!("--frame {n}: the timeline has {} frames", timeline.len()))?]
    })
}

/// True when `render` writes a video: --all with an --out ending in .mp4.
pub(super) fn is_video(args: &RenderArgs) -> bool {
    args.all && args.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("mp4"))
}

/// Frames queued for the encoder threads: at most this many wait, so
/// rendering runs ahead of encoding by a few frames and no further.
const QUEUE_FRAMES: usize = 3;

/// Where `render`'s frames go: one PNG written in place, or frames queued
/// to encoder threads (PNGs in a folder, several threads; an mp4, one).
pub(super) enum Frames {
    One(PathBuf),
    Queue(FrameQueue<anyhow::Error>),
}

/// One encoder thread's end of the queue.
enum Sink {
    PngFolder(PathBuf),
    Video(VideoWriter),
}

impl FrameSink for Sink {
    type Error = anyhow::Error;
    fn frame(&mut self, k: usize, image: talkface::image::Image) -> anyhow::Result<()> {
        match self {
            Sink::PngFolder(dir) => image.write_png(&dir.join(format!("frame_{k:05}.png")))?,
            Sink::Video(v) => v.frame(&image)?,
        }
        Ok(())
    }
    fn finish(self) -> anyhow::Result<()> {
        match self {
            Sink::PngFolder(_) => Ok(()),
            Sink::Video(v) => Ok(v.finish()?),
        }
    }
}

impl Frames {
    /// Refuses to overwrite any of the `frames` outputs without --force; with
    /// --all, creates the output folder, or starts ffmpeg on the mp4.
    pub(super) fn open(args: &RenderArgs, frames: usize, (width, height): (u32, u32)) -> anyhow::Result<Frames> {
        if is_video(args) || !args.all {
            super::refuse_overwrite(&args.out, args.force)?;
        }
        if is_video(args) {
            let params = VideoParams { width, height, frames, audio: args.audio.clone() };
            let sink = Sink::Video(VideoWriter::create(&args.out, params)?);
            return Ok(Frames::Queue(FrameQueue::spawn(QUEUE_FRAMES, vec![sink])));
        }
        if !args.all {
            return Ok(Frames::One(args.out.clone()));
        }
        for k in 0..frames {
            super::refuse_overwrite(&args.out.join(format!("frame_{k:05}.png")), args.force)?;
        }
        std::fs::create_dir_all(&args.out).with_context(|| format!("{}: cannot create", args.out.display()))?;
        let sinks = (0..png_threads()).map(|_| Sink::PngFolder(args.out.clone())).collect();
        Ok(Frames::Queue(FrameQueue::spawn(QUEUE_FRAMES, sinks)))
    }

    pub(super) fn put(&mut self, k: usize, image: talkface::image::Image) -> anyhow::Result<()> {
        match self {
            Frames::One(path) => Ok(image.write_png(path)?),
            Frames::Queue(q) => q.send(k, image),
        }
    }

    /// Waits for the encoders (the mp4 is in place once this returns).
    pub(super) fn finish(self) -> anyhow::Result<()> {
        match self {
            Frames::One(_) => Ok(()),
            Frames::Queue(q) => q.finish(),
        }
    }
}

/// PNG encoder threads: one per core, at least 2 so that one encodes while
/// another writes, at most 4.
fn png_threads() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2).clamp(2, 4)
}

/// Frames in flight between the renderer and the readback (see
/// [`FramePipeline`]): frame k+1 is drawn while frame k is read back.
const FRAMES_IN_FLIGHT: usize = 2;

/// A sequence being drawn: scenes in, images out to [`Frames`] in order,
/// with the clock of where the time went.
pub(super) struct Sequence {
    pipeline: FramePipeline,
    frames: Frames,
    clock: FrameClock,
    next_out: usize,
}

impl Sequence {
    /// Chooses back-face culling on the neutral face (`neutral` with every
    /// pane neutral; it stays off where it would change that picture) and
    /// makes the ring of targets.
    pub(super) fn start(renderer: &mut Renderer, mesh: &GpuMesh, neutral: Scene, panes: usize, frames: Frames, (width, height): (u32, u32)) -> anyhow::Result<Sequence> {
        let target = renderer.target(width, height)?;
        let panes = (0..panes.max(1)).map(|_| Pane { pose: MeshPose::Neutral, markers: vec![] }).collect();
        renderer.cull_back_faces_if_unseen(mesh, &Scene { panes, show_markers: false, ..neutral }, &target)?;
        let pipeline = FramePipeline::new(renderer, width, height, FRAMES_IN_FLIGHT)?;
        Ok(Sequence { pipeline, frames, clock: FrameClock::default(), next_out: 0 })
    }

    /// Draws the next frame (posed since `start`); hands on the frame whose readback finished.
    pub(super) fn frame(&mut self, renderer: &Renderer, mesh: &GpuMesh, scene: &Scene, start: Instant) -> anyhow::Result<()> {
        let posed = Instant::now();
        let done = self.pipeline.push(renderer, Some(mesh), scene)?;
        let rendered = Instant::now();
        if let Some(image) = done {
            self.frames.put(self.next_out, image)?;
            self.next_out += 1;
        }
        self.clock.add(start, posed, rendered);
        Ok(())
    }

    /// The frames still in flight, then the encoders' end; the note on the time.
    pub(super) fn finish(mut self, renderer: &Renderer, args: &RenderArgs) -> anyhow::Result<()> {
        for image in self.pipeline.drain(renderer)? {
            self.frames.put(self.next_out, image)?;
            self.next_out += 1;
        }
        self.frames.finish()?;
        self.clock.report(args);
        Ok(())
    }
}

/// Where a sequence's time went: posing (CPU), GPU render with readback,
/// and handing the frame to the encoders (waiting when the queue is full).
#[derive(Default)]
pub(super) struct FrameClock {
    frames: usize,
    pose: Duration,
    render: Duration,
    queue: Duration,
    first: Option<Instant>,
}

impl FrameClock {
    pub(super) fn add(&mut self, start: Instant, posed: Instant, rendered: Instant) {
        self.first.get_or_insert(start);
        self.frames += 1;
        self.pose += posed - start;
        self.render += rendered - posed;
        self.queue += rendered.elapsed();
    }

    /// With --all, one note on stderr: frames/s and the split.
    pub(super) fn report(&self, args: &RenderArgs) {
        let Some(first) = self.first.filter(|_| args.all) else { return };
        let total = first.elapsed().as_secs_f64();
        eprintln!(
            "talkface: note: {} frames in {total:.1} s ({:.1} frames/s, encoding included): posing {:.1} s, GPU render + readback {:.1} s, waiting for the encoders {:.1} s",
            self.frames,
            self.frames as f64 / total.max(1e-9),
            self.pose.as_secs_f64(),
            self.render.as_secs_f64(),
            self.queue.as_secs_f64() + (total - (self.pose + self.render + self.queue).as_secs_f64()).max(0.0),
        );
    }
}
