//! The eframe app: persisted [`State`] plus live handles (GPU, audio, the
//! loaded corpus, models and utterance). `ui` only lays out the panels.

use std::path::{Path, PathBuf};

use crate::audio::clock::{Clock, TimeSource};
use super::face_view::FaceView;
use super::figure::{Figure2, Table3Bars};
use crate::audio::playback::Playback;
use crate::session::{self, UtteranceView};
use super::state::{self, FaceLayout, State};
use crate::corpus::{Corpus, HoldOut, Role};
use crate::eval::EstimatorResult;
use crate::synth::default_face;
use crate::model::FaceModel;

/// What to open at start.
#[derive(Debug, Clone, Default)]
pub struct ViewerOptions {
    pub corpus: Option<PathBuf>,
    pub utterance: Option<String>,
    /// Model files (one per speaker is fine).
    pub models: Vec<PathBuf>,
    pub audio: Option<PathBuf>,
    pub mesh: Option<PathBuf>,
    /// Start muted (no audio device is opened).
    pub muted: bool,
    /// Inner size of the window in points (default 1440 × 900).
    pub window_size: Option<[f32; 2]>,
    /// Panels left out of this run (not saved): for a face-only window, or
    /// to measure what each panel costs (`view --hide`).
    pub hide: Hidden,
    /// The Live source plays this WAV at real-time pace (`view --live-from-wav`).
    pub live_from_wav: Option<PathBuf>,
    /// Show the Live panel at start (`talkface live` without `--headless`),
    /// with this input device picked (`Some("")`: the default device).
    pub live_device: Option<String>,
}

/// Panels a run leaves out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Hidden {
    pub faces: bool,
    pub plots: bool,
    pub table: bool,
    pub browser: bool,
}

impl Hidden {
    /// "faces,plots,table,browser" (any of them).
    pub fn parse(text: &str) -> Result<Hidden, String> {
        let mut h = Hidden::default();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            match part {
                "faces" => h.faces = true,
                "plots" => h.plots = true,
                "table" => h.table = true,
                "browser" => h.browser = true,
                other => return Err(format!("--hide {other}: expected faces, plots, table or browser")),
            }
        }
        Ok(h)
    }
}

/// The utterance browser: speakers → sentences → takes, train or test.
#[derive(Default)]
pub struct Browser {
    pub filter: String,
}

impl Browser {
    /// Returns the id the user picked.
    pub fn ui(&mut self, ui: &mut egui::Ui, corpus: &Corpus, current: Option<&str>) -> Option<String> {
        let mut picked = None;
        ui.heading(&corpus.name);
        ui.horizontal(|ui| {
            let label = ui.label("filter");
            ui.text_edit_singleline(&mut self.filter).labelled_by(label.id);
        });
        let roles = corpus.split(HoldOut::Largest);
        egui::ScrollArea::vertical().auto_shrink([false; 2]).show(ui, |ui| {
            for speaker in corpus.speakers() {
                egui::CollapsingHeader::new(format!("speaker {speaker}")).id_salt(("speaker", &speaker)).default_open(true).show(ui, |ui| {
                    let mut sentences: Vec<&str> = Vec::new();
                    for u in corpus.utterances.iter().filter(|u| u.speaker == speaker) {
                        if !sentences.contains(&u.sentence.as_str()) {
                            sentences.push(&u.sentence);
                        }
                    }
                    for sentence in sentences {
                        ui.label(egui::RichText::new(format!("sentence {sentence}")).weak());
                        for (u, role) in corpus.utterances.iter().zip(&roles).filter(|(u, _)| u.speaker == speaker && u.sentence == sentence) {
                            if !self.filter.is_empty() && !u.id.contains(&self.filter) {
                                continue;
                            }
                            let tag = if *role == Role::Test { "test" } else { "train" };
                            let text = format!("  take {}  {}  ({tag})", u.take, u.id);
                            if ui.selectable_label(current == Some(u.id.as_str()), text).clicked() {
                                picked = Some(u.id.clone());
                            }
                        }
                    }
                });
            }
        });
        picked
    }
}

/// Play / pause, scrub, step, speed, loop.
#[derive(Default)]
pub struct Transport {}

pub enum TransportAction {
    Toggle,
    Seek(f64),
    Step(i64),
    Speed(f64),
    SetLoopStart,
    SetLoopEnd,
    ToggleLoop,
}

impl Transport {
    pub fn ui(&mut self, ui: &mut egui::Ui, clock: &Clock, position: f64, loop_on: bool, loop_range: Option<(f64, f64)>) -> Vec<TransportAction> {
        let mut actions = Vec::new();
        ui.horizontal(|ui| {
            if ui.button(if clock.playing { "Pause" } else { "Play" }).on_hover_text("space").clicked() {
                actions.push(TransportAction::Toggle);
            }
            if ui.button("<").on_hover_text("previous frame (left arrow)").clicked() {
                actions.push(TransportAction::Step(-1));
            }
            if ui.button(">").on_hover_text("next frame (right arrow)").clicked() {
                actions.push(TransportAction::Step(1));
            }
            ui.monospace(format!("{:6.3} / {:.3} s", position, clock.duration_secs));
            let mut speed = clock.speed;
            ui.spacing_mut().slider_width = 120.0;
            if ui.add(egui::Slider::new(&mut speed, 0.25..=2.0).logarithmic(true).text("speed").fixed_decimals(2)).changed() {
                actions.push(TransportAction::Speed(speed));
            }
            if ui.button("A").on_hover_text("loop start at the playhead").clicked() {
                actions.push(TransportAction::SetLoopStart);
            }
            if ui.button("B").on_hover_text("loop end at the playhead").clicked() {
                actions.push(TransportAction::SetLoopEnd);
            }
            let label = match loop_range {
                Some((a, b)) => format!("loop {a:.2}–{b:.2}"),
                None => "loop".into(),
            };
            if ui.selectable_label(loop_on, label).clicked() {
                actions.push(TransportAction::ToggleLoop);
            }
        });
        // The timeline: drag to scrub.
        let mut t = position;
        let r = ui
            .horizontal(|ui| {
                let label = ui.label("timeline");
                ui.spacing_mut().slider_width = (ui.available_width() - 16.0).max(100.0);
                ui.add(egui::Slider::new(&mut t, 0.0..=clock.duration_secs.max(1e-3)).show_value(false)).labelled_by(label.id)
            })
            .inner;
        if r.changed() {
            actions.push(TransportAction::Seek(t));
        }
        actions
    }
}

pub struct TalkfaceApp {
    pub state: State,
    corpus: Option<Corpus>,
    models: Vec<(PathBuf, FaceModel)>,
    view: Option<UtteranceView>,
    test_set: Option<(usize, Vec<EstimatorResult>)>,
    face: FaceView,
    figure: Figure2,
    table: Table3Bars,
    panes: super::panes::PanePicker,
    browser: Browser,
    train: super::train_panel::TrainPanel,
    transport: Transport,
    clock: Clock,
    playback: Playback,
    loop_range: Option<(f64, f64)>,
    status: String,
    errors: Vec<String>,
    render_state: Option<egui_wgpu::RenderState>,
    hide: Hidden,
    export: Option<super::export_panel::ExportJob>,
    /// The Live source (src/ui/live_panel.rs).
    pub live: super::live_panel::LivePanel,
}

impl TalkfaceApp {
    pub fn new(cc: &eframe::CreationContext<'_>, options: ViewerOptions) -> Self {
        let state: State = cc.storage.and_then(|s| eframe::get_value(s, eframe::APP_KEY)).unwrap_or_default();
        Self::with_parts(&cc.egui_ctx, state, cc.wgpu_render_state.clone(), options)
    }

    /// The app from its parts, without eframe's creation context: what
    /// [`Self::new`] does once it has read the saved state. Test harnesses
    /// that drive [`Self::frame_ui`] themselves build it this way (the
    /// integration tests do not link eframe's accessibility bridge).
    pub fn with_parts(
        ctx: &egui::Context,
        state: State,
        render_state: Option<egui_wgpu::RenderState>,
        options: ViewerOptions,
    ) -> Self {
        let (mesh, landmarks) = default_face::load().expect("the built-in face is valid");
        let face = FaceView::new(render_state.clone(), mesh, Some(landmarks), default_face::NAME);
        let playback = if options.muted { Playback::muted("muted (--muted)") } else { Playback::open() };
        let mut app = Self {
            figure: Figure2::new(state.figure.clone()),
            state,
            corpus: None,
            models: Vec::new(),
            view: None,
            test_set: None,
            face,
            table: Table3Bars::default(),
            panes: super::panes::PanePicker,
            browser: Browser::default(),
            train: Default::default(),
            transport: Transport::default(),
            clock: Clock::new(0.0),
            playback,
            loop_range: None,
            status: String::new(),
            export: None,
            errors: Vec::new(),
            render_state,
            hide: options.hide,
            live: Default::default(),
        };
        // eframe restores the saved window geometry whatever the builder
        // says: a size asked for on the command line is set once more here.
        if let Some([w, h]) = options.window_size {
            ctx.send_viewport_cmd(egui::ViewportCommand::InnerSize(egui::vec2(w, h)));
        }
        if let Some(reason) = &app.playback.muted_reason {
            app.status = reason.clone();
        }
        app.open(options);
        app
    }

    fn report<E: std::fmt::Display>(&mut self, r: Result<(), E>) {
        if let Err(e) = r {
            self.errors.push(e.to_string());
        }
    }

    /// Opens what the options name (models first, then mesh, corpus, audio).
    pub fn open(&mut self, options: ViewerOptions) {
        if let Some(w) = &options.live_from_wav {
            (self.live.from_wav, self.live.shown) = (Some(w.clone()), true);
        } else if let Some(d) = &options.live_device {
            (self.live.device, self.live.shown) = ((!d.is_empty()).then(|| d.clone()), true);
        }
        for m in &options.models {
            let r = self.open_model(m);
            self.report(r);
        }
        if let Some(p) = &options.mesh {
            let r = self.open_mesh(p);
            self.report(r);
        }
        if let Some(c) = &options.corpus {
            let r = self.open_corpus(c, options.utterance.as_deref());
            self.report(r);
        } else if let Some(a) = &options.audio {
            let r = self.open_audio(a);
            self.report(r);
        }
    }

    pub fn open_model(&mut self, path: &Path) -> Result<(), String> {
        let model = FaceModel::load(path).map_err(|e| e.to_string())?;
        state::remember(&mut self.state.recent_models, path);
        self.models.retain(|(_, m)| m.meta.speaker != model.meta.speaker || m.meta.corpus != model.meta.corpus);
        self.models.push((path.to_owned(), model));
        self.test_set = None;
        self.refresh_train_offer();
        if let Some(id) = self.view.as_ref().map(|v| v.id.clone()) {
            if self.corpus.is_some() {
                return self.select_utterance(&id);
            }
        }
        Ok(())
    }

    pub fn open_mesh(&mut self, path: &Path) -> Result<(), String> {
        let (mesh, landmarks) = default_face::load_mesh(path, None).map_err(|e| e.to_string())?;
        state::remember(&mut self.state.recent_meshes, path);
        self.face.set_mesh(mesh, landmarks, &path.display().to_string());
        Ok(())
    }

    pub fn open_corpus(&mut self, dir: &Path, utterance: Option<&str>) -> Result<(), String> {
        let corpus = Corpus::open(dir).map_err(|e| e.to_string())?;
        state::remember(&mut self.state.recent_corpora, dir);
        let roles = corpus.split(HoldOut::Largest);
        let first = utterance.map(str::to_string).or_else(|| {
            corpus.utterances.iter().zip(&roles).find(|(_, r)| **r == Role::Test).or(corpus.utterances.iter().zip(&roles).next()).map(|(u, _)| u.id.clone())
        });
        self.load_corpus_models(&corpus);
        self.corpus = Some(corpus);
        self.test_set = None;
        let r = match first {
            Some(id) => self.select_utterance(&id),
            None => Ok(()),
        };
        self.refresh_train_offer();
        r
    }

    /// Loads the models saved next to `corpus` (`<corpus>/models/<speaker>.tfmodel`,
    /// where the training panel saves them) for speakers without a model.
    fn load_corpus_models(&mut self, corpus: &Corpus) {
        for s in corpus.speakers() {
            let path = crate::pipeline::corpus_model_path(corpus, &s);
            if path.is_file() && !self.models.iter().any(|(_, m)| m.meta.speaker == s) {
                match FaceModel::load(&path) {
                    Ok(m) => self.models.push((path, m)),
                    Err(e) => self.errors.push(e.to_string()),
                }
            }
        }
    }

    /// Offers training for the open corpus's speakers without a model,
    /// the one on screen first.
    fn refresh_train_offer(&mut self) {
        let Some(corpus) = &self.corpus else { return };
        let shown = self.view.as_ref().and_then(|v| v.speaker.clone());
        let mut missing: Vec<String> = corpus.speakers().into_iter().filter(|s| !self.models.iter().any(|(_, m)| &m.meta.speaker == s)).collect();
        missing.sort_by_key(|s| Some(s) != shown.as_ref());
        self.train.set_offer(corpus, missing);
    }

    /// True while the training panel's run is on its thread.
    pub fn is_training(&self) -> bool {
        self.train.is_training()
    }

    /// Cancels the training panel's run (as its Cancel button does).
    pub fn cancel_training(&mut self) {
        self.train.cancel();
    }

    fn train_events(&mut self, events: Vec<super::train_panel::TrainEvent>) {
        use super::train_panel::TrainEvent;
        for e in events {
            match e {
                TrainEvent::Saved { path, warnings, .. } => {
                    self.errors.extend(warnings.into_iter().map(|w| format!("warning: {w}")));
                    let r = self.open_model(&path);
                    self.report(r);
                    self.status = format!("trained {}", path.display());
                }
                TrainEvent::Failed(e) => self.errors.push(e),
            }
        }
    }

    pub fn open_audio(&mut self, path: &Path) -> Result<(), String> {
        let (_, model) = self.models.first().ok_or("open a model first: the estimates come from a trained model")?;
        let view = UtteranceView::from_audio(path, model).map_err(|e| e.to_string())?;
        state::remember(&mut self.state.recent_audio, path);
        self.corpus = None;
        self.set_view(view);
        Ok(())
    }

    /// The model for an utterance's speaker (or the only one).
    fn model_index_for(&self, speaker: Option<&str>) -> Option<usize> {
        self.models.iter().position(|(_, m)| Some(m.meta.speaker.as_str()) == speaker).or(if self.models.len() == 1 { Some(0) } else { None })
    }

    pub fn select_utterance(&mut self, id: &str) -> Result<(), String> {
        let corpus = self.corpus.as_ref().ok_or("no corpus open")?;
        let speaker = corpus.utterance(id).map(|u| u.speaker.clone());
        let mi = self.model_index_for(speaker.as_deref());
        let model = mi.map(|i| &self.models[i].1);
        let view = UtteranceView::from_corpus(corpus, id, model, HoldOut::Largest).map_err(|e| e.to_string())?;
        if let (Some(i), Some(m)) = (mi, model) {
            if self.test_set.as_ref().is_none_or(|(j, _)| *j != i) {
                self.test_set = session::test_set_scores(corpus, m, HoldOut::Largest).ok().map(|r| (i, r));
            }
        }
        self.set_view(view);
        self.refresh_train_offer();
        Ok(())
    }

    fn set_view(&mut self, view: UtteranceView) {
        self.playback.load(&view.audio);
        self.clock = Clock::new(view.duration_secs());
        self.clock.speed = self.state.speed as f64;
        self.loop_range = None;
        self.view = Some(view);
    }

    pub fn view(&self) -> Option<&UtteranceView> {
        self.view.as_ref()
    }

    /// The face view (its markers' screen positions, the placement editor).
    pub fn face(&self) -> &FaceView {
        &self.face
    }

    pub fn clock_mut(&mut self) -> &mut Clock {
        &mut self.clock
    }

    pub fn is_playing(&self) -> bool {
        self.clock.playing
    }

    /// The sources shown as faces, in order.
    pub fn panes(&self) -> &[String] {
        &self.state.panes
    }

    /// The status line (what was written last, …).
    pub fn status(&self) -> &str {
        &self.status
    }

    /// True while File → Export motion runs.
    pub fn exporting(&self) -> bool {
        self.export.is_some()
    }

    pub fn errors(&self) -> &[String] {
        &self.errors
    }

    fn audio(&self) -> Option<&dyn TimeSource> {
        if self.playback.is_muted() { None } else { Some(&self.playback as &dyn TimeSource) }
    }

    pub fn position(&self) -> f64 {
        self.clock.position(self.audio())
    }

    pub fn toggle_play(&mut self) {
        if self.clock.playing {
            let t = self.position();
            self.clock.pause(None);
            self.clock.seek(t);
            self.playback.stop();
        } else {
            self.clock.play();
            let t = self.clock.position(None);
            self.playback.play_from(t, self.clock.speed);
        }
    }

    pub fn seek(&mut self, t: f64) {
        self.clock.seek(t);
        if self.clock.playing {
            let t = self.clock.position(None);
            self.playback.play_from(t, self.clock.speed);
        }
    }

    fn apply(&mut self, action: super::app::TransportAction) {
        use super::app::TransportAction::*;
        match action {
            Toggle => self.toggle_play(),
            Seek(t) => self.seek(t),
            Step(n) => {
                let rate = self.view.as_ref().map(|v| v.frame_rate_hz).unwrap_or(60.0);
                let t = self.position();
                self.clock.pause(None);
                self.clock.seek(t);
                self.playback.stop();
                self.clock.step(n, rate, None);
            }
            Speed(s) => {
                let t = self.position();
                let playing = self.clock.playing;
                self.clock.pause(None);
                self.clock.seek(t);
                self.clock.set_speed(s, None);
                self.state.speed = self.clock.speed as f32;
                if playing {
                    self.clock.play();
                    self.playback.play_from(t, self.clock.speed);
                }
            }
            SetLoopStart => {
                let t = self.position();
                let end = self.loop_range.map(|r| r.1).filter(|&b| b > t).unwrap_or(self.clock.duration_secs);
                self.loop_range = Some((t, end));
            }
            SetLoopEnd => {
                let t = self.position();
                let start = self.loop_range.map(|r| r.0).filter(|&a| a < t).unwrap_or(0.0);
                self.loop_range = Some((start, t));
            }
            ToggleLoop => {
                self.state.loop_selection = !self.state.loop_selection;
                if self.loop_range.is_none() {
                    self.loop_range = Some((0.0, self.clock.duration_secs));
                }
            }
        }
        self.clock.loop_range = if self.state.loop_selection { self.loop_range } else { None };
    }

    /// Keeps audio and clock together at a loop wrap and at the end.
    fn tick(&mut self) {
        if !self.clock.playing {
            return;
        }
        if let (true, Some((a, b))) = (self.state.loop_selection, self.loop_range) {
            // The audio runs on past the loop end: bring both back to its start.
            let raw = self.clock.position(self.audio());
            if raw >= b - 1e-3 || raw < a {
                self.clock.loop_range = None;
                self.seek(a);
                self.clock.loop_range = Some((a, b));
            }
        } else if self.clock.finished(self.audio()) {
            let end = self.clock.duration_secs;
            self.clock.pause(None);
            self.clock.seek(end);
            self.playback.stop();
        }
    }

    fn handle_keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (space, left, right) = ctx.input(|i| (i.key_pressed(egui::Key::Space), i.key_pressed(egui::Key::ArrowLeft), i.key_pressed(egui::Key::ArrowRight)));
        if space {
            self.apply(TransportAction::Toggle);
        }
        if left {
            self.apply(TransportAction::Step(-1));
        }
        if right {
            self.apply(TransportAction::Step(1));
        }
    }

    fn handle_drops(&mut self, ctx: &egui::Context) {
        let dropped: Vec<PathBuf> = ctx.input(|i| i.raw.dropped_files.iter().map(|f| f.path().to_path_buf()).filter(|p| !p.as_os_str().is_empty()).collect());
        for p in dropped {
            let ext = p.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
            let r = if p.is_dir() || p.file_name().is_some_and(|n| n == "corpus.toml") {
                let dir = if p.is_dir() { p.clone() } else { p.parent().unwrap_or(Path::new(".")).to_owned() };
                self.open_corpus(&dir, None)
            } else {
                match ext.as_str() {
                    "wav" => self.open_audio(&p),
                    "glb" | "gltf" => self.open_mesh(&p),
                    _ => self.open_model(&p),
                }
            };
            self.report(r);
        }
    }

    fn menu(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| self.file_menu(ui));
            ui.menu_button("View", |ui| self.view_menu(ui));
        });
    }

    fn export_face(&mut self) -> Result<(), String> {
        let view = self.view.as_ref().ok_or("nothing loaded")?;
        let path = rfd::FileDialog::new().add_filter("PNG", &["png"]).set_file_name(format!("{}_face.png", view.id)).save_file();
        let Some(path) = path else { return Ok(()) };
        let frame = view.frame_at(self.position());
        let mi = self.model_index_for(view.speaker.as_deref());
        let img = self.face.export(view, mi.map(|i| &self.models[i].1), &self.state, frame, 1920, 1080)?;
        img.write_png(&path).map_err(|e| e.to_string())?;
        self.status = format!("wrote {}", path.display());
        Ok(())
    }

    fn export_figure(&mut self) -> Result<(), String> {
        let view = self.view.as_ref().ok_or("nothing loaded")?;
        let path = rfd::FileDialog::new().add_filter("PNG", &["png"]).set_file_name(format!("{}_fig2.png", view.id)).save_file();
        let Some(path) = path else { return Ok(()) };
        let img = super::figure_export(self.render_state.as_ref(), view, &self.figure, self.position())?;
        img.write_png(&path).map_err(|e| e.to_string())?;
        self.status = format!("wrote {}", path.display());
        Ok(())
    }

    fn export_tracks(&mut self) -> Result<(), String> {
        let view = self.view.as_ref().ok_or("nothing loaded")?;
        if view.estimates.is_empty() {
            return Err("no estimates to export (open a model)".into());
        }
        let Some(path) = rfd::FileDialog::new().add_filter("CSV", &["csv"]).set_file_name(format!("{}.csv", view.id)).save_file() else {
            return Ok(());
        };
        for e in &view.estimates {
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let p = path.with_file_name(format!("{stem}.{}.csv", e.estimator.name()));
            let data: Vec<f64> = (0..e.data.nrows()).flat_map(|r| e.data.row(r).iter().copied().collect::<Vec<_>>()).collect();
            let track = crate::corpus::Track::from_columns(p.clone(), view.times_s.clone(), view.columns.clone(), data);
            crate::corpus::tracks::write_csv(&p, &track).map_err(|err| format!("{}: {err}", p.display()))?;
        }
        self.status = format!("wrote the estimates beside {}", path.display());
        Ok(())
    }
}

/// The steps of the menu bar and of a frame (`menu` and `eframe::App::ui`).
impl TalkfaceApp {
    /// A File menu entry: a native dialog, then `open` on what was picked.
    fn open_entry(&mut self, ui: &mut egui::Ui, label: &str, pick: impl FnOnce() -> Option<PathBuf>, open: fn(&mut Self, &Path) -> Result<(), String>) {
        if ui.button(label).clicked() {
            if let Some(p) = pick() {
                let r = open(self, &p);
                self.report(r);
            }
            ui.close();
        }
    }

    fn file_menu(&mut self, ui: &mut egui::Ui) {
        let corpus = || rfd::FileDialog::new().set_title("Open a corpus folder").pick_folder();
        self.open_entry(ui, "Open corpus…", corpus, |app, d| app.open_corpus(d, None));
        let model = || rfd::FileDialog::new().add_filter("talkface model", &["tfmodel", "json"]).pick_file();
        self.open_entry(ui, "Open model…", model, Self::open_model);
        self.open_entry(ui, "Open audio…", || rfd::FileDialog::new().add_filter("WAV", &["wav"]).pick_file(), Self::open_audio);
        self.open_entry(ui, "Open mesh…", || rfd::FileDialog::new().add_filter("glTF", &["glb", "gltf"]).pick_file(), Self::open_mesh);
        ui.menu_button("Recent", |ui| self.recent_menu(ui));
        ui.separator();
        if ui.button("Export face as PNG…").clicked() {
            let r = self.export_face();
            self.report(r);
            ui.close();
        }
        if ui.button("Export Figure 2 as PNG…").clicked() {
            let r = self.export_figure();
            self.report(r);
            ui.close();
        }
        if ui.button("Export predicted tracks as CSV…").clicked() {
            let r = self.export_tracks();
            self.report(r);
            ui.close();
        }
        ui.menu_button("Export motion", |ui| {
            ui.horizontal(|ui| {
                ui.label("video size");
                for size in [[640, 360], [1280, 720], [1920, 1080]] {
                    ui.radio_value(&mut self.state.video_size, size, format!("{}×{}", size[0], size[1]));
                }
            });
            for format in crate::export::job::Format::ALL {
                if ui.add_enabled(self.view.is_some() && self.export.is_none(), egui::Button::new(super::export_panel::label(format))).clicked() {
                    let id = self.view.as_ref().map(|v| v.id.clone()).unwrap_or_default();
                    let ext = format.extension();
                    let dialog = rfd::FileDialog::new().add_filter(ext, &[ext]).set_file_name(format!("{id}.{ext}"));
                    if let Some(path) = dialog.save_file() {
                        let r = self.start_export(format, path);
                        self.report(r);
                    }
                    ui.close();
                }
            }
        });
    }

    /// Starts File → Export motion of the shown take to `path` (on a worker
    /// thread; the progress bar shows under the transport).
    pub fn start_export(&mut self, format: crate::export::job::Format, path: PathBuf) -> Result<(), String> {
        let view = self.view.as_ref().ok_or("nothing loaded")?;
        let model = self.model_index_for(view.speaker.as_deref()).map(|i| &self.models[i].1);
        let face = if format.needs_face() { Some(self.face.export_face(view)?) } else { None };
        let size = (self.state.video_size[0] & !1, self.state.video_size[1] & !1);
        self.export = Some(super::export_panel::ExportJob::start(view, model, face, format, path, self.face.gpu().cloned(), size)?);
        Ok(())
    }

    /// The Live panel's events: new frames are shown with the playhead on
    /// the newest one.
    fn live_events(&mut self, events: Vec<super::live_panel::LiveEvent>) {
        use super::live_panel::LiveEvent;
        for e in events {
            match e {
                LiveEvent::Frames => {
                    if let Some(v) = self.live.view() {
                        let last = v.times_s.last().copied().unwrap_or(0.0);
                        self.clock = Clock::new(v.duration_secs().max(last));
                        self.clock.seek(last);
                        self.view = Some(v);
                    }
                }
                LiveEvent::Error(e) => self.errors.push(e),
                LiveEvent::Recorded(p) => self.status = format!("recorded {}", p.display()),
            }
        }
    }

    /// The running export's progress bar, and its outcome once done.
    fn export_progress(&mut self, ui: &mut egui::Ui) {
        let Some(job) = &mut self.export else { return };
        let path = job.path.clone();
        match job.ui(ui) {
            None => {}
            Some(Ok(notes)) => {
                self.status = std::iter::once(format!("wrote {}", path.display())).chain(notes).collect::<Vec<_>>().join("; ");
                self.export = None;
            }
            Some(Err(e)) => {
                self.errors.push(e);
                self.export = None;
            }
        }
    }

    /// The recent corpora, models, audio and meshes; a click opens one.
    fn recent_menu(&mut self, ui: &mut egui::Ui) {
        let mut pick: Option<(u8, PathBuf)> = None;
        for (kind, list) in [(0u8, &self.state.recent_corpora), (1, &self.state.recent_models), (2, &self.state.recent_audio), (3, &self.state.recent_meshes)] {
            for p in list {
                let label = ["corpus", "model", "audio", "mesh"][kind as usize];
                if ui.button(format!("{label}: {}", p.display())).clicked() {
                    pick = Some((kind, p.clone()));
                }
            }
        }
        if let Some((kind, p)) = pick {
            let r = match kind {
                0 => self.open_corpus(&p, None),
                1 => self.open_model(&p),
                2 => self.open_audio(&p),
                _ => self.open_mesh(&p),
            };
            self.report(r);
            ui.close();
        }
    }

    fn view_menu(&mut self, ui: &mut egui::Ui) {
        face_toggles(ui, &mut self.state);
        self.face.menu_items(ui, &mut self.state);
        super::face_view::cutaway_toggle(ui, &mut self.state);
        ui.separator();
        ui.checkbox(&mut self.state.show_browser, "utterance browser");
        ui.checkbox(&mut self.state.show_table, "Table 3 bars");
        ui.checkbox(&mut self.live.shown, "Live input (microphone)");
        if ui.button("reset camera").clicked() {
            self.state.camera_yaw = 0.0;
            self.state.camera_pitch = 0.0;
            self.state.camera_zoom = 1.0;
        }
    }

    /// Under the transport: what is shown (take, frame, model, mesh), the
    /// status, and the last error with a dismiss button.
    fn status_lines(&mut self, ui: &mut egui::Ui, t: f64) {
        ui.horizontal(|ui| {
            if let Some(v) = &self.view {
                let model = self.model_index_for(v.speaker.as_deref()).map(|i| {
                    let p = &self.models[i].0;
                    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| p.display().to_string())
                });
                let mesh = Path::new(&self.face.mesh_name).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| self.face.mesh_name.clone());
                ui.label(format!(
                    "{} · frame {} of {} at {} Hz · model {} · mesh {}",
                    v.id,
                    v.frame_at(t),
                    v.frames(),
                    v.frame_rate_hz,
                    model.unwrap_or_else(|| "none".into()),
                    mesh
                ))
                .on_hover_text(format!("face view: {:.1} ms to draw the last frame", self.face.last_render_ms));
            }
            if !self.status.is_empty() {
                ui.label(egui::RichText::new(&self.status).weak());
            }
            self.export_progress(ui);
        });
        if let Some(e) = self.errors.last().cloned() {
            ui.horizontal(|ui| {
                ui.colored_label(egui::Color32::DARK_RED, e);
                if ui.small_button("dismiss").clicked() {
                    self.errors.clear();
                }
            });
        }
    }

    /// The utterance browser (left) and the Table 3 bars (right), when shown.
    fn side_panels(&mut self, ui: &mut egui::Ui) {
        if self.state.show_browser && !self.hide.browser {
            let mut pick = None;
            if let Some(corpus) = &self.corpus {
                let current = self.view.as_ref().map(|v| v.id.clone());
                egui::Panel::left("browser").resizable(true).default_size(260.0).show(ui, |ui| {
                    pick = self.browser.ui(ui, corpus, current.as_deref());
                });
            }
            if let Some(id) = pick {
                let r = self.select_utterance(&id);
                self.report(r);
            }
        }
        if self.state.show_table && !self.hide.table {
            if let Some(view) = &self.view {
                let test = self.test_set.as_ref().map(|(_, r)| r.as_slice());
                egui::Panel::right("table3").resizable(true).default_size(460.0).show(ui, |ui| {
                    let h = ui.available_height().min(380.0);
                    ui.allocate_ui(egui::vec2(ui.available_width(), h), |ui| self.table.ui(ui, view, test));
                });
            }
        }
    }

    /// The central panel: the face toggles, the faces and the plots; a seek
    /// asked for by the plots.
    fn central(&mut self, ui: &mut egui::Ui, t: f64) -> Option<f64> {
        ui.horizontal_wrapped(|ui| {
            ui.label("faces:");
            face_toggles(ui, &mut self.state);
            if let Some(v) = &self.view {
                ui.separator();
                self.panes.ui(ui, &mut self.state, v);
            }
        });
        let h = ui.available_height();
        let face_h = (h * 0.45).max(120.0);
        let mi = self.view.as_ref().and_then(|v| self.model_index_for(v.speaker.as_deref()));
        let model = mi.map(|i| &self.models[i].1);
        let frame = self.view.as_ref().map(|v| v.frame_at(t)).unwrap_or(0);
        if !self.hide.faces {
            ui.allocate_ui(egui::vec2(ui.available_width(), face_h), |ui| {
                self.face.ui(ui, &mut self.state, self.view.as_ref(), model, frame);
            });
            ui.separator();
        }
        let mut seek = None;
        if let Some(view) = self.view.as_ref().filter(|_| !self.hide.plots) {
            seek = self.figure.ui(ui, view, t);
        }
        seek
    }
}

impl eframe::App for TalkfaceApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.frame_ui(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, eframe::APP_KEY, &self.state);
    }
}

impl TalkfaceApp {
    /// One frame of the whole app in `ui`, the root `Ui` of the pass
    /// (eframe's, or a harness's full-screen one).
    pub fn frame_ui(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.handle_keys(&ctx);
        self.handle_drops(&ctx);
        self.errors.extend(crate::session::notices::take());
        self.tick();
        let t = self.position();
        egui::Panel::top("menu").show(ui, |ui| self.menu(ui));
        if self.train.shown() {
            let events = egui::Panel::top("train").show(ui, |ui| self.train.ui(ui)).inner;
            self.train_events(events);
        }
        if self.live.shown {
            let (live, models) = (&mut self.live, &self.models);
            let events = egui::Panel::top("live").show(ui, |ui| live.ui(ui, models.first().map(|(p, m)| (p.as_path(), m)))).inner;
            self.live_events(events);
        }
        let actions = egui::Panel::bottom("transport")
            .show(ui, |ui| {
                let actions = self.transport.ui(ui, &self.clock, t, self.state.loop_selection, self.loop_range);
                self.status_lines(ui, t);
                actions
            })
            .inner;
        for a in actions {
            self.apply(a);
        }
        self.side_panels(ui);
        let seek = egui::CentralPanel::default().show(ui, |ui| self.central(ui, t)).inner;
        if let Some(s) = seek {
            self.seek(s);
        }
        self.state.figure = self.figure.settings.clone();
        if self.clock.playing {
            ctx.request_repaint();
        }
    }
}

/// Layout and what the faces show: the same toggles in the View menu and
/// above the faces.
fn face_toggles(ui: &mut egui::Ui, state: &mut State) {
    ui.radio_value(&mut state.layout, FaceLayout::SideBySide, "side by side");
    ui.radio_value(&mut state.layout, FaceLayout::Overlay, "overlay");
    ui.separator();
    ui.checkbox(&mut state.show_mesh, "mesh");
    ui.checkbox(&mut state.show_markers, "markers");
    ui.checkbox(&mut state.show_wireframe, "wireframe");
}
