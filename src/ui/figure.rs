//! The paper's Figure 2 and Table 3 as viewer panels.
//!
//! * [`Figure2`]: the audio waveform on top, then one plot per chosen
//!   trajectory (a marker coordinate or channel column), each titled with
//!   its column and every estimator's r for it, drawn as in the paper:
//!   measured thin black, neural thick black, linear gray (further
//!   estimators in [`Palette::OTHERS`]). All plots show the same time range
//!   (one x range given to every plot, so the axes are linked), with one
//!   playhead line across all of them. Pressing or dragging the primary
//!   button on any plot seeks; the wheel pans in time, ctrl + wheel (or a
//!   pinch) zooms about the pointer, a secondary-button drag pans, and the
//!   toolbar has zoom buttons and a column picker.
//! * [`Table3Bars`]: per-region r bars (Global first) of each estimator, for
//!   the utterance shown and for the whole test set (mean with s.d.
//!   whiskers).
//!
//! Both draw on white "paper" in light visuals, whatever the app's theme,
//! so that the black lines of the paper's palette stay visible and an
//! exported PNG looks like the printed figure.
//!
//! **Default trajectories** ([`default_columns`](crate::session::figure::default_columns)): one per scoring region,
//! in the model's region order (the paper's chin, lips, lip corners,
//! cheeks): the first marker (or channel) of the region, on the vertical
//! axis. The vertical is found rather than assumed, because corpora name
//! their axes differently (the synthetic corpus has y up, FORMAT.md's
//! example z): it is the axis suffix (`_x`, `_y`, `_z`) along which the
//! markers of the `chin` region (else all markers) vary most in this
//! utterance's measured track (without measurements, in the first
//! estimate) — the jaw opens downwards ([`vertical_axis`](crate::session::figure::vertical_axis)). A marker
//! without that coordinate shows its most varying one; a channel, itself.
//! Without regions: the first five markers.

mod table3;

use std::ops::RangeInclusive;
use std::sync::Arc;

use egui::{Color32, Pos2, Rect, RichText, Sense, Stroke, Vec2};
use egui_plot::{Plot, PlotBounds, PlotTransform};
use serde::{Deserialize, Serialize};

use crate::session::figure::{default_columns, figure_title, r_text, region_of, trace_segments, y_range};
use crate::session::UtteranceView;
use crate::audio::waveform::Waveform;
use crate::render::Palette;

pub use table3::Table3Bars;

/// How one source's line looks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceStyle {
    pub color: Color32,
    /// Line width in points.
    pub width: f32,
}

/// Colour of the playhead line (the one thing not in the paper).
pub const PLAYHEAD: Color32 = Color32::from_rgb(200, 30, 30);

pub(crate) fn linear_to_color(c: [f32; 4]) -> Color32 {
    Color32::from(egui::Rgba::from_rgb(c[0], c[1], c[2]))
}

/// The Figure 2 line style of a source: "measured", "neural", "linear", or
/// the `other_index`-th further estimator.
pub fn trace_style(source: &str, other_index: usize) -> TraceStyle {
    match source {
        "measured" => TraceStyle { color: Color32::BLACK, width: 1.0 },
        "neural" => TraceStyle { color: Color32::BLACK, width: 2.6 },
        "linear" => TraceStyle { color: linear_to_color(Palette::LINEAR.color), width: 1.6 },
        _ => TraceStyle { color: linear_to_color(Palette::OTHERS[other_index % Palette::OTHERS.len()]), width: 1.6 },
    }
}

/// Styles of the view's estimators, in the view's order (index of the
/// further estimators counted among those only).
pub(crate) fn estimator_styles(view: &UtteranceView) -> Vec<(&'static str, TraceStyle)> {
    let mut others = 0;
    view.estimates
        .iter()
        .map(|e| {
            let name = e.estimator.name();
            let style = trace_style(name, others);
            if !matches!(name, "neural" | "linear") {
                others += 1;
            }
            (name, style)
        })
        .collect()
}

/// Text colour for a source's labels: its line colour, darker for the gray linear.
pub(crate) fn label_color(source: &str, style: &TraceStyle) -> Color32 {
    if source == "linear" { Color32::from_gray(90) } else { style.color }
}

/// What the Figure 2 panel shows; persisted by the app.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Figure2Settings {
    /// Trajectories, top to bottom, by column name; empty = [`default_columns`](crate::session::figure::default_columns).
    /// Names the utterance does not have are skipped.
    pub columns: Vec<String>,
    /// Visible time range (s); None = the whole utterance.
    pub view_s: Option<[f64; 2]>,
    /// The waveform plot on top.
    pub show_waveform: bool,
}

impl Default for Figure2Settings {
    fn default() -> Self {
        Self { columns: Vec::new(), view_s: None, show_waveform: true }
    }
}

/// Where one plot of the last frame was drawn (for the app and tests).
#[derive(Debug, Clone, PartialEq)]
pub struct PlotArea {
    /// None for the waveform, else the column shown.
    pub column: Option<usize>,
    /// The plot's frame (points), without its axes.
    pub rect: Rect,
}

/// Space for the y tick labels, the same in every plot so that the plot
/// frames line up.
const Y_AXIS_WIDTH: f32 = 56.0;
/// Space right of the plots (half a time label).
const RIGHT_PAD: f32 = 12.0;
/// Smallest height of one plot.
const MIN_PLOT_HEIGHT: f32 = 40.0;
/// Width of the plots where the width available is unbounded.
const DEFAULT_PLOT_WIDTH: f32 = 800.0;
/// Height of one plot where the height available is unbounded.
const DEFAULT_PLOT_HEIGHT: f32 = 110.0;
/// Height of the time axis under the last plot (tick labels and title).
const X_AXIS_HEIGHT: f32 = 34.0;

/// Shares the height left among the plots still to come, each after its
/// header row is laid out (so that the real header height is used).
struct Heights {
    remaining: usize,
    spacing: f32,
}

impl Heights {
    fn new(ui: &egui::Ui, plots: usize) -> Self {
        Self { remaining: plots, spacing: ui.spacing().item_spacing.y }
    }

    /// The height of the next plot, whose header (`header_h` high) was just added.
    fn next(&mut self, ui: &egui::Ui, header_h: f32) -> f32 {
        let rest = self.remaining.saturating_sub(1) as f32;
        self.remaining = self.remaining.saturating_sub(1);
        let avail = ui.available_height();
        if !avail.is_finite() {
            // In a vertical scroll area: a fixed height per plot.
            return DEFAULT_PLOT_HEIGHT;
        }
        // This plot, then per further plot a header and a plot, then the time axis.
        let h = (avail - X_AXIS_HEIGHT - rest * (header_h + 2.0 * self.spacing) - self.spacing) / (rest + 1.0);
        h.max(MIN_PLOT_HEIGHT)
    }
}

/// The Figure 2 panel: waveform and trajectories.
pub struct Figure2 {
    pub settings: Figure2Settings,
    /// The pyramid of the audio shown, rebuilt only when the audio changes.
    waveform: Option<((std::path::PathBuf, usize, u32), Arc<Waveform>)>,
    last: Vec<PlotArea>,
}

impl Default for Figure2 {
    fn default() -> Self {
        Self::new(Figure2Settings::default())
    }
}

impl Figure2 {
    pub fn new(settings: Figure2Settings) -> Self {
        Self { settings, waveform: None, last: Vec::new() }
    }

    /// The plots drawn in the last frame, top to bottom.
    pub fn plot_areas(&self) -> &[PlotArea] {
        &self.last
    }

    /// The columns shown for `view`, top to bottom.
    pub fn columns_for(&self, view: &UtteranceView) -> Vec<usize> {
        let chosen: Vec<usize> = self.settings.columns.iter().filter_map(|n| view.column(n)).collect();
        if chosen.is_empty() { default_columns(view) } else { chosen }
    }

    /// The visible time range of `view` (the settings' range clamped to the utterance).
    pub fn time_range(&self, view: &UtteranceView) -> (f64, f64) {
        let d = view.duration_secs().max(1e-3);
        match self.settings.view_s {
            Some([a, b]) if a.is_finite() && b.is_finite() && b > a => {
                let span = (b - a).min(d);
                let a = a.clamp(0.0, d - span);
                (a, a + span)
            }
            _ => (0.0, d),
        }
    }

    /// Shows the whole utterance again.
    pub fn reset_view(&mut self) {
        self.settings.view_s = None;
    }

    /// Zooms by `factor` (> 1 narrows the range) keeping time `about_s` in place.
    pub fn zoom(&mut self, view: &UtteranceView, factor: f64, about_s: f64) {
        let d = view.duration_secs().max(1e-3);
        let (a, b) = self.time_range(view);
        let span = ((b - a) / factor).clamp(min_span(view), d);
        let f = ((about_s - a) / (b - a)).clamp(0.0, 1.0);
        let a = (about_s - f * span).clamp(0.0, d - span);
        self.set_range(view, a, a + span);
    }

    /// Moves the range by `dt_s`.
    pub fn pan(&mut self, view: &UtteranceView, dt_s: f64) {
        let d = view.duration_secs().max(1e-3);
        let (a, b) = self.time_range(view);
        let a = (a + dt_s).clamp(0.0, d - (b - a));
        self.set_range(view, a, a + (b - a));
    }

    fn set_range(&mut self, view: &UtteranceView, a: f64, b: f64) {
        let d = view.duration_secs();
        self.settings.view_s = if a <= 1e-9 && b >= d - 1e-9 { None } else { Some([a, b]) };
    }

    fn waveform_for(&mut self, view: &UtteranceView) -> Arc<Waveform> {
        let key = (view.audio_path.clone(), view.audio.samples.len(), view.audio.sample_rate_hz);
        match &self.waveform {
            Some((k, w)) if *k == key => w.clone(),
            _ => {
                let w = Arc::new(Waveform::from_signal(&view.audio));
                self.waveform = Some((key, w.clone()));
                w
            }
        }
    }

    /// The interactive panel: toolbar (column picker, zoom), waveform and
    /// trajectories with the playhead at `playhead_s`. Returns the time the
    /// user scrubbed to, if any.
    pub fn ui(&mut self, ui: &mut egui::Ui, view: &UtteranceView, playhead_s: f64) -> Option<f64> {
        paper(ui, |ui| {
            self.toolbar(ui, view);
            self.plots(ui, view, Some(playhead_s))
        })
    }

    /// The figure as printed (PNG export, `talkface figure`): a title with
    /// the utterance and the global r of each estimator, then the plots; no
    /// toolbar, and a playhead only when given.
    pub fn figure_ui(&mut self, ui: &mut egui::Ui, view: &UtteranceView, playhead_s: Option<f64>) -> Option<f64> {
        paper(ui, |ui| {
            ui.label(RichText::new(figure_title(view)).heading().color(Color32::BLACK));
            ui.add_space(2.0);
            self.plots(ui, view, playhead_s)
        })
    }

    fn toolbar(&mut self, ui: &mut egui::Ui, view: &UtteranceView) {
        ui.horizontal_wrapped(|ui| {
            let shown = self.columns_for(view);
            // Stays open while ticking several columns.
            let config = egui::containers::menu::MenuConfig::new().close_behavior(egui::PopupCloseBehavior::CloseOnClickOutside);
            egui::containers::menu::MenuButton::new(format!("Trajectories ({})", shown.len())).config(config).ui(ui, |ui| {
                self.column_picker(ui, view, &shown);
            });
            ui.checkbox(&mut self.settings.show_waveform, "waveform");
            ui.separator();
            let (a, b) = self.time_range(view);
            let mid = 0.5 * (a + b);
            if ui.button("−").on_hover_text("zoom out (ctrl + wheel)").clicked() {
                self.zoom(view, 0.5, mid);
            }
            if ui.button("+").on_hover_text("zoom in (ctrl + wheel)").clicked() {
                self.zoom(view, 2.0, mid);
            }
            if ui.add_enabled(self.settings.view_s.is_some(), egui::Button::new("whole")).clicked() {
                self.reset_view();
            }
            ui.label(RichText::new(format!("{a:.2}–{b:.2} s of {:.2} s", view.duration_secs())).weak());
            ui.label(RichText::new("drag: seek · wheel or right-drag: pan · ctrl + wheel: zoom").weak().small());
        });
    }

    fn column_picker(&mut self, ui: &mut egui::Ui, view: &UtteranceView, shown: &[usize]) {
        if ui.button("Defaults (one per region)").clicked() {
            self.settings.columns.clear();
        }
        ui.separator();
        let mut chosen: Vec<usize> = shown.to_vec();
        let mut changed = false;
        egui::ScrollArea::vertical().max_height(360.0).show(ui, |ui| {
            egui::Grid::new("talkface_fig2_picker").striped(true).show(ui, |ui| {
                for s in &view.sources {
                    let region = s.columns.first().and_then(|&c| region_of(view, c)).unwrap_or("");
                    ui.label(&s.name).on_hover_text(region);
                    for &c in &s.columns {
                        let name = &view.columns[c];
                        let short = name.strip_prefix(&format!("{}_", s.name)).unwrap_or(name);
                        let mut on = chosen.contains(&c);
                        if ui.checkbox(&mut on, short).changed() {
                            changed = true;
                            if on {
                                chosen.push(c);
                            } else {
                                chosen.retain(|&x| x != c);
                            }
                        }
                    }
                    ui.end_row();
                }
            });
        });
        if changed {
            self.settings.columns = chosen.iter().map(|&c| view.columns[c].clone()).collect();
        }
    }

    /// Waveform and trajectory plots filling the available space.
    fn plots(&mut self, ui: &mut egui::Ui, view: &UtteranceView, playhead_s: Option<f64>) -> Option<f64> {
        let cols = self.columns_for(view);
        let show_wave = self.settings.show_waveform;
        let mut layout = Heights::new(ui, cols.len() + usize::from(show_wave));
        let g = self.plot_geometry(ui, view);
        let mut seek: Option<f64> = None;
        let mut nav = Nav::default();
        self.last.clear();
        if show_wave {
            self.waveform_plot(ui, view, &g, cols.is_empty(), &mut layout, playhead_s, &mut seek, &mut nav);
        }
        // One plot per trajectory.
        for (k, &c) in cols.iter().enumerate() {
            self.trajectory_plot(ui, view, &g, c, k + 1 == cols.len(), &mut layout, playhead_s, &mut seek, &mut nav);
        }
        // Zoom and pan apply from the next frame on.
        if nav.zoom != 1.0 || nav.pan_s != 0.0 {
            if nav.zoom != 1.0 {
                self.zoom(view, nav.zoom, nav.about_s);
            }
            if nav.pan_s != 0.0 {
                self.pan(view, nav.pan_s);
            }
            ui.ctx().request_repaint();
        }
        seek
    }

    /// What every plot of this frame shares: the time range, the plot width
    /// (room on the right for the last time label) and its pixels, the
    /// frames in view and the estimators' line styles.
    fn plot_geometry(&self, ui: &egui::Ui, view: &UtteranceView) -> PlotGeometry {
        let (t0, t1) = self.time_range(view);
        let avail = ui.available_size();
        let avail_w = if avail.x.is_finite() { avail.x } else { DEFAULT_PLOT_WIDTH };
        let plot_w = (avail_w - RIGHT_PAD).max(Y_AXIS_WIDTH + 32.0);
        let ppp = ui.ctx().pixels_per_point();
        let plot_px = ((plot_w - Y_AXIS_WIDTH) * ppp).max(1.0) as usize;
        let i0 = view.times_s.partition_point(|&t| t < t0).saturating_sub(1);
        let i1 = (view.times_s.partition_point(|&t| t <= t1) + 1).min(view.frames());
        PlotGeometry { t0, t1, plot_w, ppp, plot_px, i0, i1, styles: estimator_styles(view) }
    }

    /// The audio plot: a header (file name, legend) and the envelope.
    #[allow(clippy::too_many_arguments)]
    fn waveform_plot(
        &mut self,
        ui: &mut egui::Ui,
        view: &UtteranceView,
        g: &PlotGeometry,
        last: bool,
        layout: &mut Heights,
        playhead_s: Option<f64>,
        seek: &mut Option<f64>,
        nav: &mut Nav,
    ) {
        let (t0, t1) = (g.t0, g.t1);
        let wave = self.waveform_for(view);
        let header = ui.horizontal(|ui| {
            ui.label(RichText::new("audio").strong().color(Color32::BLACK));
            let name = view.audio_path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            ui.label(RichText::new(name).color(Color32::DARK_GRAY));
            ui.add_space(16.0);
            legend(ui, view, &g.styles);
        });
        let peak = f64::from(wave.peak()).max(1e-6) * 1.05;
        let plot_h = layout.next(ui, header.response.rect.height());
        let resp = base_plot("talkface_fig2_waveform", g.plot_w, plot_h + if last { X_AXIS_HEIGHT } else { 0.0 }, last, false).show(ui, |pu| {
            pu.set_plot_bounds(PlotBounds::from_min_max([t0, -peak], [t1, peak]));
        });
        let frame = *resp.transform.frame();
        paint_envelope(ui, &resp.transform, wave.as_ref(), t0, t1, g.ppp);
        self.finish_plot(ui, &resp.response, &resp.transform, "waveform", playhead_s, view, seek, nav);
        self.last.push(PlotArea { column: None, rect: frame });
    }

    /// The plot of column `c`: a header (region, name, each estimate's r)
    /// and the estimates under the measured line.
    #[allow(clippy::too_many_arguments)]
    fn trajectory_plot(
        &mut self,
        ui: &mut egui::Ui,
        view: &UtteranceView,
        g: &PlotGeometry,
        c: usize,
        last: bool,
        layout: &mut Heights,
        playhead_s: Option<f64>,
        seek: &mut Option<f64>,
        nav: &mut Nav,
    ) {
        let (t0, t1, plot_px, styles) = (g.t0, g.t1, g.plot_px, &g.styles);
        let name = &view.columns[c];
        let header = ui.horizontal(|ui| trajectory_header(ui, view, c, styles));
        let mut series: Vec<&nalgebra::DMatrix<f64>> = view.estimates.iter().map(|e| &e.data).collect();
        if let Some(m) = &view.measured {
            series.push(m);
        }
        let (ylo, yhi) = y_range(&series, c, g.i0, g.i1);
        let plot_h = layout.next(ui, header.response.rect.height());
        let resp = base_plot(("talkface_fig2", name.as_str()), g.plot_w, plot_h + if last { X_AXIS_HEIGHT } else { 0.0 }, last, true).show(ui, |pu| {
            pu.set_plot_bounds(PlotBounds::from_min_max([t0, ylo], [t1, yhi]));
            // Estimates under the measured line; the thick neural line at the bottom.
            let mut order: Vec<usize> = (0..view.estimates.len()).collect();
            order.sort_by_key(|&i| if styles[i].0 == "neural" { 0 } else { 1 });
            for i in order {
                let (est, style) = styles[i];
                let data = &view.estimates[i].data;
                for seg in trace_segments(&view.times_s, |r| data[(r, c)], t0, t1, plot_px) {
                    pu.line(egui_plot::Line::new(est, seg).color(style.color).width(style.width).allow_hover(false));
                }
            }
            if let Some(m) = &view.measured {
                let style = trace_style("measured", 0);
                for seg in trace_segments(&view.times_s, |r| m[(r, c)], t0, t1, plot_px) {
                    pu.line(egui_plot::Line::new("measured", seg).color(style.color).width(style.width).allow_hover(false));
                }
            }
        });
        let frame = *resp.transform.frame();
        self.finish_plot(ui, &resp.response, &resp.transform, &format!("trajectory {name}"), playhead_s, view, seek, nav);
        self.last.push(PlotArea { column: Some(c), rect: frame });
    }

    /// Accessibility label, playhead, and the pointer: seek, zoom, pan.
    #[allow(clippy::too_many_arguments)]
    fn finish_plot(
        &self,
        ui: &mut egui::Ui,
        response: &egui::Response,
        transform: &PlotTransform,
        label: &str,
        playhead_s: Option<f64>,
        view: &UtteranceView,
        seek: &mut Option<f64>,
        nav: &mut Nav,
    ) {
        response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Slider, true, label));
        let frame = *transform.frame();
        let painter = ui.painter().with_clip_rect(frame);
        if let Some(t) = playhead_s {
            let x = transform.position_from_point_x(t);
            if (frame.left()..=frame.right()).contains(&x) {
                painter.vline(x, frame.y_range(), Stroke::new(1.5, PLAYHEAD));
            }
        }
        let (t0, t1) = (transform.bounds().min()[0], transform.bounds().max()[0]);
        let d = view.duration_secs();
        let primary = ui.input(|i| i.pointer.primary_down() || i.pointer.primary_released());
        if response.is_pointer_button_down_on() && primary {
            let pos = response.interact_pointer_pos().or_else(|| ui.input(|i| i.pointer.interact_pos()));
            if let Some(p) = pos {
                *seek = Some(transform.value_from_position(p).x.clamp(0.0, d));
            }
        }
        if response.dragged_by(egui::PointerButton::Secondary) {
            let dx = response.drag_delta().x as f64;
            nav.pan_s -= dx * (t1 - t0) / frame.width().max(1.0) as f64;
        }
        if response.contains_pointer() {
            let (zoom, scroll, hover) = ui.input(|i| (i.zoom_delta(), i.smooth_scroll_delta, i.pointer.hover_pos()));
            if zoom != 1.0 {
                nav.zoom *= zoom as f64;
                nav.about_s = hover.map(|p| transform.value_from_position(p).x).unwrap_or(0.5 * (t0 + t1));
            }
            let s = if scroll.x != 0.0 { scroll.x } else { scroll.y };
            if s != 0.0 {
                nav.pan_s -= s as f64 * (t1 - t0) / frame.width().max(1.0) as f64;
            }
            if zoom != 1.0 || s != 0.0 {
                ui.input_mut(|i| i.smooth_scroll_delta = Vec2::ZERO);
            }
        }
    }
}

/// What the plots of one frame share (see `plot_geometry`).
struct PlotGeometry {
    t0: f64,
    t1: f64,
    /// Plot width in points, and the pixels of its data area.
    plot_w: f32,
    ppp: f32,
    plot_px: usize,
    /// Frames i0..i1 cover the time range (one more on each side).
    i0: usize,
    i1: usize,
    styles: Vec<(&'static str, TraceStyle)>,
}

/// A trajectory plot's header: region · name, then each estimate's r (the
/// neural one strong).
fn trajectory_header(ui: &mut egui::Ui, view: &UtteranceView, c: usize, styles: &[(&'static str, TraceStyle)]) {
    let name = &view.columns[c];
    let title = match region_of(view, c) {
        Some(region) => format!("{region} · {name}"),
        None => name.clone(),
    };
    ui.label(RichText::new(title).strong().color(Color32::BLACK));
    ui.add_space(12.0);
    for (e, (est, style)) in view.estimates.iter().zip(styles) {
        let r = e.score.as_ref().and_then(|s| s.columns.get(c).copied().flatten());
        let mut text = RichText::new(format!("{est} r = {}", r_text(r))).color(label_color(est, style));
        if *est == "neural" {
            text = text.strong();
        }
        ui.label(text);
        ui.add_space(8.0);
    }
}

/// Zoom and pan gathered over the plots of one frame.
struct Nav {
    zoom: f64,
    about_s: f64,
    pan_s: f64,
}

impl Default for Nav {
    fn default() -> Self {
        Self { zoom: 1.0, about_s: 0.0, pan_s: 0.0 }
    }
}

fn min_span(view: &UtteranceView) -> f64 {
    // About 64 samples, and never below a millisecond.
    (64.0 / view.audio.sample_rate_hz.max(1) as f64).max(1e-3).min(view.duration_secs().max(1e-3))
}

/// A plot with egui_plot's own navigation off (the panel does it), fixed
/// y-axis width, x axis only at the bottom.
fn base_plot<'a>(id: impl egui::AsIdSalt, width: f32, height: f32, x_axis: bool, y_labels: bool) -> Plot<'a> {
    super::plot_style::static_plot(id)
        .width(width)
        .height(height)
        .show_crosshair(false)
        .y_axis_min_width(Y_AXIS_WIDTH)
        .show_axes([x_axis, true])
        .show_grid([true, false])
        .x_axis_label(if x_axis { "time (s)" } else { "" })
        .x_axis_formatter(|mark, _| format_tick(mark.value, mark.step_size))
        .x_grid_spacer(nice_spacer(80.0, true))
        .y_grid_spacer(nice_spacer(30.0, false))
        .y_axis_formatter(move |mark, _| if y_labels { format_tick(mark.value, mark.step_size) } else { String::new() })
}

/// The 1-2-5 step whose marks are at least `min_step` apart.
fn nice_step(min_step: f64) -> f64 {
    if !(min_step.is_finite() && min_step > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(min_step.log10().floor());
    [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * p).find(|&s| s >= min_step * (1.0 - 1e-9)).unwrap_or(10.0 * p)
}

/// Grid marks on a 1-2-5 step at least `label_pts` points apart (labelled),
/// with (`minors`) unlabelled minor marks at a fifth (or half) of it.
fn nice_spacer(label_pts: f64, minors: bool) -> impl Fn(egui_plot::GridInput) -> Vec<egui_plot::GridMark> {
    move |input: egui_plot::GridInput| {
        // base_step_size is the value of egui_plot's smallest grid spacing (8 points).
        let per_point = input.base_step_size.abs() / 8.0;
        let major = nice_step(per_point * label_pts);
        let minor = if !minors {
            major
        } else if (major / 10f64.powf(major.log10().floor()) - 2.0).abs() < 1e-9 {
            major / 2.0
        } else {
            major / 5.0
        };
        let (lo, hi) = input.bounds;
        if hi <= lo || minor.is_nan() || minor <= 0.0 || (hi - lo) / minor > 2000.0 || hi.is_nan() || lo.is_nan() {
            return Vec::new();
        }
        let first = (lo / minor).ceil() as i64;
        let last = (hi / minor).floor() as i64;
        (first..=last)
            .map(|k| {
                let value = k as f64 * minor;
                let on_major = ((value / major).round() * major - value).abs() < 1e-6 * minor;
                egui_plot::GridMark { value, step_size: if on_major { major } else { minor } }
            })
            .collect()
    }
}

fn format_tick(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 { 0 } else { (-step.log10() - 1e-9).ceil().clamp(0.0, 6.0) as usize };
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') { s[1..].to_string() } else { s }
}

/// Paints the panel on white paper in light visuals.
fn paper<R>(ui: &mut egui::Ui, add: impl FnOnce(&mut egui::Ui) -> R) -> R {
    ui.push_id("talkface_fig2", |ui| {
        let mut visuals = egui::Visuals::light();
        visuals.extreme_bg_color = Color32::WHITE;
        visuals.panel_fill = Color32::WHITE;
        visuals.widgets.noninteractive.bg_stroke = Stroke::new(1.0, Color32::from_gray(60));
        *ui.visuals_mut() = visuals;
        egui::Frame::new()
            .fill(Color32::WHITE)
            .inner_margin(6.0)
            .show(ui, |ui| {
                let avail = ui.available_size();
                if avail.x.is_finite() && avail.y.is_finite() {
                    ui.set_min_size(avail);
                }
                add(ui)
            })
            .inner
    })
    .inner
}

/// Line-style key: measured / neural / linear / others.
fn legend(ui: &mut egui::Ui, view: &UtteranceView, styles: &[(&'static str, TraceStyle)]) {
    let mut entries: Vec<(&str, TraceStyle)> = Vec::new();
    if view.measured.is_some() {
        entries.push(("measured", trace_style("measured", 0)));
    }
    entries.extend(styles.iter().copied());
    for (name, style) in entries {
        let (rect, _) = ui.allocate_exact_size(egui::vec2(26.0, 12.0), Sense::hover());
        ui.painter().line_segment([rect.left_center(), rect.right_center()], Stroke::new(style.width, style.color));
        ui.label(RichText::new(name).color(Color32::from_gray(40)));
        ui.add_space(6.0);
    }
}

/// The waveform envelope as one vertical bar per physical pixel column.
fn paint_envelope(ui: &egui::Ui, transform: &PlotTransform, wave: &Waveform, t0: f64, t1: f64, ppp: f32) {
    let frame = *transform.frame();
    let px = (frame.width() * ppp).round().max(1.0) as usize;
    let env = wave.envelope(t0, t1, px);
    let color = Color32::from_gray(20);
    let mut mesh = egui::Mesh::default();
    let min_h = 1.0 / ppp;
    for (i, &(lo, hi)) in env.iter().enumerate() {
        if !lo.is_finite() {
            continue;
        }
        let x0 = frame.left() + i as f32 / ppp;
        let ya = transform.position_from_point_y(f64::from(hi));
        let yb = transform.position_from_point_y(f64::from(lo));
        let (ya, yb) = if yb - ya < min_h { (0.5 * (ya + yb) - 0.5 * min_h, 0.5 * (ya + yb) + 0.5 * min_h) } else { (ya, yb) };
        mesh.add_colored_rect(Rect::from_min_max(Pos2::new(x0, ya), Pos2::new(x0 + 1.0 / ppp, yb)), color);
    }
    ui.painter().with_clip_rect(frame).add(egui::Shape::mesh(mesh));
}

/// Figure 2 of `view` as an image, drawn offscreen (what `talkface figure`
/// and the viewer's "export PNG" write): `width` × `height` pixels at
/// `pixels_per_point`, no playhead.
pub fn figure2_image(
    gpu: &crate::render::GpuContext,
    view: &UtteranceView,
    settings: &Figure2Settings,
    width: u32,
    height: u32,
    pixels_per_point: f32,
) -> Result<crate::image::Image, crate::render::RenderError> {
    figure2_image_on(&gpu.device, &gpu.queue, view, settings, width, height, pixels_per_point)
}

/// [`figure2_image`] on any wgpu device and queue (the viewer passes eframe's).
pub fn figure2_image_on(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    view: &UtteranceView,
    settings: &Figure2Settings,
    width: u32,
    height: u32,
    pixels_per_point: f32,
) -> Result<crate::image::Image, crate::render::RenderError> {
    let mut fig = Figure2::new(settings.clone());
    super::offscreen::render_ui_on(device, queue, width, height, pixels_per_point, |ui| {
        fig.figure_ui(ui, view, None);
    })
}

/// Value range helper for the table module.
pub(crate) fn range_of(values: impl IntoIterator<Item = f64>) -> Option<RangeInclusive<f64>> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    lo.is_finite().then_some(lo..=hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_default_and_partial_json() {
        let s: Figure2Settings = serde_json::from_str("{}").unwrap();
        assert_eq!(s, Figure2Settings::default());
        assert!(s.show_waveform);
        let s: Figure2Settings = serde_json::from_str(r#"{"columns":["chin_lower_y"]}"#).unwrap();
        assert_eq!(s.columns, ["chin_lower_y"]);
        assert_eq!(s.view_s, None);
        let back: Figure2Settings = serde_json::from_str(&serde_json::to_string(&Figure2Settings { view_s: Some([1.0, 2.5]), ..s.clone() }).unwrap()).unwrap();
        assert_eq!(back.view_s, Some([1.0, 2.5]));
    }

    #[test]
    fn ticks_and_r_text() {
        assert_eq!(r_text(None), "—");
        assert_eq!(r_text(Some(0.91234)), "0.912");
        assert_eq!(format_tick(-75.0, 5.0), "-75");
        assert_eq!(format_tick(0.25, 0.05), "0.25");
        assert_eq!(format_tick(1.5, 0.5), "1.5");
        assert_eq!(format_tick(0.4, 0.2), "0.4");
        assert_eq!(format_tick(0.3, 0.1), "0.3");
        assert_eq!(format_tick(-0.0001, 0.1), "0.0");
        assert_eq!(nice_step(0.13), 0.2);
        assert_eq!(nice_step(0.5), 0.5);
        assert_eq!(nice_step(3.1), 5.0);
        assert_eq!(nice_step(7.0), 10.0);
        let marks = nice_spacer(80.0, true)(egui_plot::GridInput { bounds: (0.0, 3.0), base_step_size: 8.0 * 3.0 / 1000.0 });
        // 80 points of 1000 over 3 s: majors every 0.5 s, minors every 0.1 s.
        assert_eq!(marks.iter().filter(|m| m.step_size == 0.5).count(), 7);
        assert_eq!(marks.len(), 31);
    }
}
