//! The one look of the viewer's plots (Figure 2, the Table 3 bars, the
//! study chart): egui_plot's own navigation off (the panels navigate
//! themselves, or not at all), no hover read-outs, one grid colour; and
//! the category axis of the bar charts. Before, each plot spelled the chain
//! out and the values had drifted (grid gray 175 and 170; the study chart
//! still let a drag on an axis zoom).

use std::ops::RangeInclusive;

use egui::Color32;
use egui_plot::{AxisHints, GridMark, Plot};

/// Gray level of the grid lines on the white paper.
pub const GRID_GRAY: u8 = 175;

/// A plot that shows and does not navigate.
pub fn static_plot<'a>(id: impl egui::AsIdSalt) -> Plot<'a> {
    Plot::new(id)
        .allow_zoom(false)
        .allow_drag(false)
        .allow_scroll(false)
        .allow_boxed_zoom(false)
        .allow_double_click_reset(false)
        .allow_axis_zoom_drag(false)
        .show_x(false)
        .show_y(false)
        .grid_color(Color32::from_gray(GRID_GRAY))
}

/// An x axis of named categories at 0, 1, 2, … (the bars' groups), labels
/// in black, `label_spacing` points apart where given.
pub fn category_x_axis<'a>(plot: Plot<'a>, names: Vec<String>, label_spacing: Option<RangeInclusive<f32>>) -> Plot<'a> {
    let n = names.len();
    let mut axis = AxisHints::new_x().tick_label_color(Color32::BLACK);
    if let Some(s) = label_spacing {
        axis = axis.label_spacing(s);
    }
    let axis = axis.formatter(move |mark, _| category_label(&names, mark.value));
    plot.x_grid_spacer(move |_| (0..n).map(|i| GridMark { value: i as f64, step_size: 1.0 }).collect()).custom_x_axes(vec![axis])
}

/// The name at an integer mark, nothing between marks.
fn category_label(names: &[String], value: f64) -> String {
    let i = value.round();
    if (value - i).abs() < 1e-6 && i >= 0.0 { names.get(i as usize).cloned().unwrap_or_default() } else { String::new() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn categories_label_only_their_marks() {
        let names = vec!["Global".to_string(), "chin".to_string()];
        assert_eq!(category_label(&names, 1.0), "chin");
        assert_eq!(category_label(&names, 0.5), "");
        assert_eq!(category_label(&names, 2.0), "");
        assert_eq!(category_label(&names, -1.0), "");
    }
}
