//! Table 3 as bars: per-region r of each estimator (Global first), for the
//! utterance shown and over the whole test set (mean, with ± s.d. whiskers).

use egui::{Color32, RichText, Stroke};
use egui_plot::{Bar, BarChart, Line, PlotBounds, PlotPoint, Text};

use super::{estimator_styles, paper, r_text, range_of, TraceStyle};
use crate::eval::{EstimatorResult, Summary};
use crate::session::UtteranceView;

/// The Table 3 panel.
#[derive(Debug, Clone)]
pub struct Table3Bars {
    /// Print each bar's value above it.
    pub show_values: bool,
}

impl Default for Table3Bars {
    fn default() -> Self {
        Self { show_values: true }
    }
}

/// One group of bars: "Global" or a region, one value per estimator.
struct Group {
    name: String,
    /// Per estimator (the view's order): mean and s.d. (s.d. 0 for one utterance).
    values: Vec<Option<Summary>>,
}

/// The utterance's scores: Global then the regions.
fn utterance_groups(view: &UtteranceView) -> Vec<Group> {
    let mut groups = vec![Group { name: "Global".into(), values: Vec::new() }];
    groups.extend(view.regions.iter().map(|r| Group { name: r.name.clone(), values: Vec::new() }));
    for e in &view.estimates {
        let one = |v: Option<f64>| v.map(|mean| Summary { mean, sd: 0.0, n: 1 });
        groups[0].values.push(one(e.score.as_ref().and_then(|s| s.global)));
        for (g, r) in groups[1..].iter_mut().zip(&view.regions) {
            let v = e.score.as_ref().and_then(|s| s.regions.iter().find(|(n, _)| *n == r.name).and_then(|(_, v)| *v));
            g.values.push(one(v));
        }
    }
    groups
}

/// The test set's scores for the view's speaker (all results when none is
/// that speaker's), per estimator of the view.
fn test_set_groups(view: &UtteranceView, results: &[EstimatorResult]) -> (Vec<Group>, usize) {
    let mine: Vec<&EstimatorResult> = results.iter().filter(|r| Some(&r.speaker) == view.speaker.as_ref()).collect();
    let pool: Vec<&EstimatorResult> = if mine.is_empty() { results.iter().collect() } else { mine };
    let mut names: Vec<String> = vec!["Global".into()];
    names.extend(view.regions.iter().map(|r| r.name.clone()));
    for r in &pool {
        for (n, _) in &r.regions {
            if !names.contains(n) {
                names.push(n.clone());
            }
        }
    }
    let mut takes = 0;
    let mut groups: Vec<Group> = names.into_iter().map(|name| Group { name, values: Vec::new() }).collect();
    for e in &view.estimates {
        let res = pool.iter().find(|r| r.estimator == e.estimator);
        if let Some(r) = res {
            takes = takes.max(r.utterances.len());
        }
        for g in &mut groups {
            let v = res.and_then(|r| if g.name == "Global" { r.global } else { r.regions.iter().find(|(n, _)| *n == g.name).and_then(|(_, s)| *s) });
            g.values.push(v);
        }
    }
    (groups, takes)
}

impl Table3Bars {
    /// Bars for `view` and, when given, for the test set.
    pub fn ui(&mut self, ui: &mut egui::Ui, view: &UtteranceView, test_set: Option<&[EstimatorResult]>) {
        let styles = estimator_styles(view);
        paper(ui, |ui| {
            ui.horizontal(|ui| {
                ui.label(RichText::new("Table 3: Pearson r per region").strong().color(Color32::BLACK));
                ui.add_space(12.0);
                for (name, style) in &styles {
                    let (rect, _) = ui.allocate_exact_size(egui::vec2(14.0, 12.0), egui::Sense::hover());
                    ui.painter().rect_filled(rect, 0.0, style.color);
                    ui.label(RichText::new(*name).color(Color32::from_gray(40)));
                    ui.add_space(6.0);
                }
            });
            if view.estimates.is_empty() {
                ui.label("no model: nothing is estimated");
                return;
            }
            let utt = utterance_groups(view);
            let test = test_set.map(|r| test_set_groups(view, r));
            let gap = ui.spacing().item_spacing;
            let title_h = ui.text_style_height(&egui::TextStyle::Body) + 8.0;
            let full_w = ui.available_width();
            let side_w = ((full_w - gap.x) / 2.0).max(120.0);
            // Side by side unless the region names would not fit under
            // half-width charts (egui_plot drops a tick label wider than its
            // spacing): then one chart above the other, each full width.
            let stacked = test.as_ref().is_some_and(|(groups, _)| {
                let fits = |g: &[Group]| axis_labels(ui, g, side_w).is_some();
                !(fits(&utt) && fits(groups))
            });
            let panels = 1 + usize::from(test.is_some());
            let (width, height) = if stacked {
                (full_w.max(120.0), ((ui.available_height() - gap.y) / 2.0 - title_h).max(100.0))
            } else {
                (if panels == 2 { side_w } else { full_w.max(120.0) }, (ui.available_height() - title_h).max(100.0))
            };
            let utterance_chart = |ui: &mut egui::Ui| {
                ui.vertical(|ui| {
                    ui.set_width(width);
                    let scored = view.measured.is_some();
                    let title = if scored { format!("this utterance ({})", view.id) } else { format!("{}: no measured tracks, no scores", view.id) };
                    ui.label(RichText::new(title).color(Color32::BLACK));
                    self.chart(ui, "talkface_t3_utt", &utt, &styles, width, height, false);
                });
            };
            let test_chart = |ui: &mut egui::Ui| {
                if let Some((groups, takes)) = &test {
                    ui.vertical(|ui| {
                        ui.set_width(width);
                        ui.label(RichText::new(format!("test set: mean ± s.d. over {takes} held-out takes")).color(Color32::BLACK));
                        self.chart(ui, "talkface_t3_test", groups, &styles, width, height, true);
                    });
                }
            };
            if stacked {
                utterance_chart(ui);
                test_chart(ui);
            } else {
                ui.horizontal_top(|ui| {
                    utterance_chart(ui);
                    test_chart(ui);
                });
            }
        });
    }

    #[allow(clippy::too_many_arguments)]
    fn chart(&self, ui: &mut egui::Ui, id: &str, groups: &[Group], styles: &[(&'static str, TraceStyle)], width: f32, height: f32, whiskers: bool) {
        let m = styles.len().max(1);
        let bar_w = 0.8 / m as f64;
        // Names that fit one per tick (split into lines at `_` if need be);
        // failing that the plain names, some of which egui_plot will drop.
        let names = axis_labels(ui, groups, width).unwrap_or_else(|| groups.iter().map(|g| g.name.clone()).collect());
        let n = names.len();
        let lo = range_of(groups.iter().flat_map(|g| g.values.iter().flatten().map(|s| s.mean - if whiskers { s.sd } else { 0.0 })))
            .map(|r| *r.start())
            .unwrap_or(0.0)
            .min(0.0);
        let names_fmt = names.clone();
        let plot = crate::ui::plot_style::static_plot(id).width(width).height(height).y_axis_min_width(36.0).y_axis_label("r").show_grid([false, true]);
        let resp = crate::ui::plot_style::category_x_axis(plot, names_fmt, Some(10.0..=12.0))
            .show(ui, |pu| {
                pu.set_plot_bounds(PlotBounds::from_min_max([-0.6, lo - 0.05], [n as f64 - 0.4, 1.08]));
                for (j, (est, style)) in styles.iter().enumerate() {
                    let offset = (j as f64 - (m as f64 - 1.0) / 2.0) * bar_w;
                    let bars: Vec<Bar> = groups
                        .iter()
                        .enumerate()
                        .filter_map(|(i, g)| g.values.get(j).copied().flatten().map(|s| (i, s)))
                        .map(|(i, s)| Bar::new(i as f64 + offset, s.mean).width(bar_w * 0.9).fill(style.color).stroke(Stroke::new(0.5, Color32::BLACK)))
                        .collect();
                    pu.bar_chart(BarChart::new(*est, bars).color(style.color).allow_hover(false));
                    for (i, g) in groups.iter().enumerate() {
                        let x = i as f64 + offset;
                        match g.values.get(j).copied().flatten() {
                            Some(s) => {
                                if whiskers && s.sd > 0.0 {
                                    let (a, b) = (s.mean - s.sd, s.mean + s.sd);
                                    let cap = bar_w * 0.25;
                                    for (w, c) in [(3.0, Color32::WHITE), (1.2, Color32::BLACK)] {
                                        let l = |pts: Vec<[f64; 2]>| Line::new(format!("{est} s.d."), pts).color(c).width(w).allow_hover(false);
                                        pu.line(l(vec![[x, a], [x, b]]));
                                        pu.line(l(vec![[x - cap, a], [x + cap, a]]));
                                        pu.line(l(vec![[x - cap, b], [x + cap, b]]));
                                    }
                                }
                                if self.show_values {
                                    let top = if whiskers { s.mean + s.sd } else { s.mean }.max(s.mean);
                                    pu.text(
                                        Text::new(format!("{est} {}", g.name), PlotPoint::new(x, top.max(0.0) + 0.035), RichText::new(format!("{:.2}", s.mean)).size(10.0))
                                            .color(Color32::from_gray(30))
                                            .allow_hover(false),
                                    );
                                }
                            }
                            None => {
                                pu.text(
                                    Text::new(format!("{est} {}", g.name), PlotPoint::new(x, 0.04), RichText::new(r_text(None)).size(10.0))
                                        .color(Color32::from_gray(90))
                                        .allow_hover(false),
                                );
                            }
                        }
                    }
                }
            });
        let summary: Vec<String> = groups
            .iter()
            .map(|g| {
                let vals: Vec<String> = styles.iter().zip(&g.values).map(|((e, _), v)| format!("{e} {}", r_text(v.map(|s| s.mean)))).collect();
                format!("{}: {}", g.name, vals.join(", "))
            })
            .collect();
        resp.response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Figure, true, summary.join("; ")));
    }
}

/// Left of a chart's plot area: the y axis (`y_axis_min_width`) and margins.
const Y_AXIS_PX: f32 = 44.0;

/// The x tick labels for `groups` on a chart `width` points wide: each name
/// on one line if every one fits its tick spacing, else each split into
/// lines at `_`; `None` if even that is too wide (egui_plot would drop the
/// labels that do not fit, leaving bars without names).
fn axis_labels(ui: &egui::Ui, groups: &[Group], width: f32) -> Option<Vec<String>> {
    // The plot spans n units (-0.6 .. n - 0.4); keep a tenth in hand for
    // the plot's own frame and rounding.
    let spacing = 0.9 * (width - Y_AXIS_PX) / groups.len().max(1) as f32;
    let font = egui::TextStyle::Body.resolve(ui.style());
    let fit = |labels: Vec<String>| {
        let widest = labels.iter().map(|l| ui.painter().layout_no_wrap(l.clone(), font.clone(), Color32::BLACK).size().x).fold(0.0, f32::max);
        (widest <= spacing).then_some(labels)
    };
    fit(groups.iter().map(|g| g.name.clone()).collect()).or_else(|| fit(groups.iter().map(|g| g.name.replace('_', "\n")).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// As the chart narrows, the labels go from one line each to split at
    /// `_` to not fitting at all, never back; split labels keep every word.
    #[test]
    fn axis_labels_split_then_give_up_as_the_chart_narrows() {
        let names = ["Global", "chin", "upper_lip", "lower_lip", "lip_corner", "cheek"];
        let groups: Vec<Group> = names.iter().map(|n| Group { name: (*n).into(), values: Vec::new() }).collect();
        let ctx = egui::Context::default();
        let mut stages = Vec::new();
        let _ = ctx.run_ui(egui::RawInput::default(), |ui| {
            // egui may run the pass more than once.
            stages.clear();
            for width in (100..=2000).rev().step_by(10) {
                let stage = match axis_labels(ui, &groups, width as f32) {
                    Some(l) if l.iter().zip(names).all(|(a, b)| a == b) => 0,
                    Some(l) => {
                        assert!(l.iter().zip(names).all(|(a, b)| a.replace('\n', "_") == b), "{l:?}");
                        assert!(l.iter().any(|a| a.contains('\n')), "{l:?}");
                        1
                    }
                    None => 2,
                };
                stages.push(stage);
            }
        });
        assert!(stages.windows(2).all(|w| w[0] <= w[1]), "{stages:?}");
        assert_eq!((stages.first(), stages.last()), (Some(&0), Some(&2)), "{stages:?}");
        assert!(stages.contains(&1), "{stages:?}");
    }
}
