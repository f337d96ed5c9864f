//! The study's bar chart (`talkface study --png`): global r of every
//! (estimator, context) of the grid, one group of bars each, one bar per
//! feature set; the paper's rows first. With one speaker a bar is the mean
//! over the held-out takes and its whisker the s.d.; with several, the mean
//! of the speakers' means (no whisker).

use egui::{Color32, RichText, Stroke};
use egui_plot::{Bar, BarChart, Legend, Line, PlotBounds, PlotPoint, Text};

use crate::image::Image;
use crate::render::{GpuContext, Palette, RenderError};
use crate::study::Study;

use super::figure::linear_to_color;

/// Colours of the feature sets' bars, in grid order.
fn feature_color(i: usize) -> Color32 {
    let base = [Color32::from_gray(40), linear_to_color(Palette::LINEAR.color)];
    if i < base.len() { base[i] } else { linear_to_color(Palette::OTHERS[(i - base.len()) % Palette::OTHERS.len()]) }
}

/// (group label, per feature set: (mean, s.d.) when scored).
fn groups(study: &Study) -> (Vec<String>, Vec<String>, Vec<Vec<Option<(f64, f64)>>>) {
    let mut features: Vec<String> = Vec::new();
    let mut combos: Vec<(crate::model::Estimator, usize)> = Vec::new();
    for r in &study.rows {
        if !features.contains(&r.features) {
            features.push(r.features.clone());
        }
        let c = (r.result.estimator, r.context);
        if !combos.contains(&c) {
            combos.push(c);
        }
    }
    let speakers = study.rows.iter().map(|r| r.result.speaker.clone()).collect::<std::collections::BTreeSet<_>>().len();
    let values = combos
        .iter()
        .map(|&(e, k)| {
            features
                .iter()
                .map(|f| {
                    let means: Vec<(f64, f64)> = study
                        .rows
                        .iter()
                        .filter(|r| r.result.estimator == e && r.context == k && &r.features == f)
                        .filter_map(|r| r.result.global.map(|g| (g.mean, g.sd)))
                        .collect();
                    match means.len() {
                        0 => None,
                        1 if speakers == 1 => Some(means[0]),
                        n => Some((means.iter().map(|m| m.0).sum::<f64>() / n as f64, 0.0)),
                    }
                })
                .collect()
        })
        .collect();
    let labels = combos
        .iter()
        .map(|&(e, k)| {
            if e.uses_context() || k > 0 { format!("{} ±{k}", e.name()) } else { e.name().to_string() }
        })
        .collect();
    (labels, features, values)
}

/// Draws the chart into `ui`.
pub fn study_chart_ui(ui: &mut egui::Ui, study: &Study) {
    let (labels, features, values) = groups(study);
    let n = labels.len();
    let m = features.len().max(1);
    let bar_w = 0.8 / m as f64;
    ui.heading(format!("talkface study — corpus {}: global r on held-out takes", study.corpus));
    ui.label("Bars: mean over held-out takes (whiskers: s.d.); groups: estimator ± context frames (tcn: receptive half-width).");
    let labels_fmt = labels.clone();
    let lo = values.iter().flatten().flatten().map(|(m, s)| m - s).fold(0.0f64, f64::min);
    let plot = super::plot_style::static_plot("study")
        .legend(Legend::default().position(egui_plot::Corner::RightTop))
        .y_axis_label("Pearson r (global)")
        .show_grid([false, true]);
    super::plot_style::category_x_axis(plot, labels_fmt, None)
        .show(ui, |pu| {
            pu.set_plot_bounds(PlotBounds::from_min_max([-0.6, lo.min(0.0) - 0.05], [n as f64 - 0.4, 1.12]));
            for (j, name) in features.iter().enumerate() {
                let color = feature_color(j);
                let offset = (j as f64 - (m as f64 - 1.0) / 2.0) * bar_w;
                let bars: Vec<Bar> = values
                    .iter()
                    .enumerate()
                    .filter_map(|(i, v)| v[j].map(|s| (i, s)))
                    .map(|(i, (mean, _))| Bar::new(i as f64 + offset, mean).width(bar_w * 0.9).fill(color).stroke(Stroke::new(0.5, Color32::BLACK)))
                    .collect();
                pu.bar_chart(BarChart::new(name.clone(), bars).color(color).allow_hover(false));
                for (i, v) in values.iter().enumerate() {
                    if let Some((mean, sd)) = v[j] {
                        let x = i as f64 + offset;
                        if sd > 0.0 {
                            let line = Line::new("", vec![[x, mean - sd], [x, mean + sd]]).color(Color32::BLACK).width(1.2);
                            pu.line(line.allow_hover(false));
                        }
                        pu.text(
                            Text::new("", PlotPoint::new(x, mean.max(0.0) + sd + 0.03), RichText::new(format!("{mean:.2}")).size(10.0))
                                .color(Color32::from_gray(30))
                                .allow_hover(false),
                        );
                    }
                }
            }
        });
}

/// The chart as a `width` × `height` image, drawn headless.
pub fn study_chart_image(study: &Study, width: u32, height: u32) -> Result<Image, RenderError> {
    let gpu = GpuContext::new_headless()?;
    super::offscreen::render_ui(&gpu, width, height, 1.5, |ui| study_chart_ui(ui, study))
}
