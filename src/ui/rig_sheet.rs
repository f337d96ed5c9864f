//! `talkface rig --out`'s picture: rows of rendered views (neutral, largest
//! jaw opening; front and profile), each marker labelled with its name next
//! to where it was placed, drawn headless through [`super::offscreen`].
//!
//! Labels are placed greedily: to the right of the marker, moved down (then
//! up) in steps of a line until they overlap no earlier label of the view,
//! with a leader line back to the marker and a white box behind the text so
//! that it reads over the skin.

use crate::image::Image;
use crate::render::{GpuContext, RenderError};

/// One marker's label: its text, where the marker is (pixels of its view),
/// and its colour (sRGB).
#[derive(Debug, Clone, PartialEq)]
pub struct SheetLabel {
    pub text: String,
    pub at_px: [f32; 2],
    pub color: [u8; 3],
}

/// A rendered view and its labels.
#[derive(Debug, Clone, PartialEq)]
pub struct SheetView {
    pub image: Image,
    pub labels: Vec<SheetLabel>,
}

/// A titled row of views, side by side.
#[derive(Debug, Clone, PartialEq)]
pub struct SheetRow {
    pub title: String,
    pub views: Vec<SheetView>,
}

/// Height of a row's title strip for views `view_h` pixels high.
fn title_px(view_h: u32) -> f32 {
    (view_h as f32 / 18.0).clamp(14.0, 30.0)
}

/// The sheet's size in pixels: the widest row, every row's views plus its title.
pub fn sheet_size(rows: &[SheetRow]) -> (u32, u32) {
    let w = rows.iter().map(|r| r.views.iter().map(|v| v.image.width).sum::<u32>()).max().unwrap_or(0);
    let h = rows.iter().map(|r| r.views.iter().map(|v| v.image.height).max().unwrap_or(0)).map(|h| h + title_px(h).ceil() as u32).sum();
    (w, h)
}

/// Label boxes of one view, placed so that none overlaps another
/// (pixels: top-left and size of each text box, in label order).
pub fn place_labels(labels: &[SheetLabel], char_w: f32, line_h: f32, view: [f32; 2]) -> Vec<[f32; 4]> {
    let mut placed: Vec<[f32; 4]> = Vec::with_capacity(labels.len());
    let overlaps = |a: &[f32; 4], b: &[f32; 4]| a[0] < b[0] + b[2] && b[0] < a[0] + a[2] && a[1] < b[1] + b[3] && b[1] < a[1] + a[3];
    for l in labels {
        let w = char_w * l.text.chars().count() as f32 + 4.0;
        let right = l.at_px[0] + 7.0;
        let x = if right + w <= view[0] { right } else { (l.at_px[0] - 7.0 - w).max(0.0) };
        let y0 = l.at_px[1] - line_h / 2.0;
        let mut best = [x, y0, w, line_h];
        for k in 0..24 {
            let dy = line_h * (k / 2 + k % 2) as f32 * if k % 2 == 0 { 1.0 } else { -1.0 };
            let cand = [x, (y0 + dy).clamp(0.0, (view[1] - line_h).max(0.0)), w, line_h];
            if !placed.iter().any(|p| overlaps(p, &cand)) {
                best = cand;
                break;
            }
        }
        placed.push(best);
    }
    placed
}

/// Draws the sheet.
pub fn rig_sheet_image(gpu: &GpuContext, rows: &[SheetRow]) -> Result<Image, RenderError> {
    let (w, h) = sheet_size(rows);
    let mut textures: Vec<Vec<egui::TextureHandle>> = Vec::new();
    super::offscreen::render_ui(gpu, w, h, 1.0, |ui| {
        if textures.is_empty() {
            for (r, row) in rows.iter().enumerate() {
                let mut t = Vec::new();
                for (v, view) in row.views.iter().enumerate() {
                    let im = &view.image;
                    let color = egui::ColorImage::from_rgba_unmultiplied([im.width as usize, im.height as usize], &im.rgba);
                    t.push(ui.ctx().load_texture(format!("rig sheet {r}.{v}"), color, egui::TextureOptions::LINEAR));
                }
                textures.push(t);
            }
        }
        let painter = ui.painter();
        let mut top = 0.0f32;
        for (row, tex) in rows.iter().zip(&textures) {
            let view_h = row.views.iter().map(|v| v.image.height).max().unwrap_or(0);
            let strip = title_px(view_h).ceil();
            let font = egui::FontId::proportional(strip * 0.62);
            painter.text(egui::pos2(8.0, top + strip / 2.0), egui::Align2::LEFT_CENTER, &row.title, font, egui::Color32::BLACK);
            top += strip;
            let mut left = 0.0f32;
            for (view, t) in row.views.iter().zip(tex) {
                let size = egui::vec2(view.image.width as f32, view.image.height as f32);
                let rect = egui::Rect::from_min_size(egui::pos2(left, top), size);
                painter.image(t.id(), rect, egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)), egui::Color32::WHITE);
                draw_labels(painter, view, rect, (size.y / 48.0).clamp(10.0, 16.0));
                left += size.x;
            }
            top += view_h as f32;
        }
    })
}

fn draw_labels(painter: &egui::Painter, view: &SheetView, rect: egui::Rect, font_px: f32) {
    let font = egui::FontId::monospace(font_px);
    let char_w = painter.ctx().fonts_mut(|f| f.glyph_width(&font, 'M'));
    let line_h = font_px * 1.25;
    let boxes = place_labels(&view.labels, char_w, line_h, [rect.width(), rect.height()]);
    for (l, b) in view.labels.iter().zip(&boxes) {
        let [r, g, bl] = l.color;
        let color = egui::Color32::from_rgb(r, g, bl);
        let at = rect.min + egui::vec2(l.at_px[0], l.at_px[1]);
        let bx = egui::Rect::from_min_size(rect.min + egui::vec2(b[0], b[1]), egui::vec2(b[2], b[3]));
        let end = egui::pos2(if bx.min.x > at.x { bx.min.x } else { bx.max.x }, bx.center().y);
        painter.line_segment([at, end], egui::Stroke::new(1.0, color));
        painter.rect_filled(bx, 2.0, egui::Color32::from_rgba_unmultiplied(255, 255, 255, 210));
        painter.text(bx.left_center() + egui::vec2(2.0, 0.0), egui::Align2::LEFT_CENTER, &l.text, font.clone(), color);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn label(text: &str, x: f32, y: f32) -> SheetLabel {
        SheetLabel { text: text.into(), at_px: [x, y], color: [0, 0, 0] }
    }

    /// Labels of markers close together (UL, LL and the tongue in profile)
    /// end up in boxes that do not overlap; one near the right edge flips left.
    #[test]
    fn labels_do_not_overlap_and_stay_in_the_view() {
        let labels = vec![label("UL", 100.0, 100.0), label("LL", 101.0, 103.0), label("TT", 99.0, 98.0), label("JAWL", 195.0, 50.0)];
        let b = place_labels(&labels, 8.0, 14.0, [200.0, 200.0]);
        for i in 0..b.len() {
            assert!(b[i][0] >= 0.0 && b[i][0] + b[i][2] <= 200.0 && b[i][1] >= 0.0 && b[i][1] + b[i][3] <= 200.0, "{:?}", b[i]);
            for j in 0..i {
                let (p, q) = (b[i], b[j]);
                assert!(!(p[0] < q[0] + q[2] && q[0] < p[0] + p[2] && p[1] < q[1] + q[3] && q[1] < p[1] + p[3]), "{p:?} overlaps {q:?}");
            }
        }
        assert!(b[3][0] < 195.0, "JAWL's label flips to the left of its marker: {:?}", b[3]);
    }
}
