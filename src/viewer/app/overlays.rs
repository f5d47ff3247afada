//! What egui draws over the surface view: the scalar bar of a colour map and the
//! orientation axes.

use egui::{Align2, Color32, FontId, Painter, Pos2, Rect, Stroke};

use crate::render::camera::dot;
use crate::render::{Camera, NamedColorMap};

/// Margin from the view's edges, points.
const MARGIN: f32 = 12.0;

/// The bar's width and largest height, points.
const BAR: [f32; 2] = [16.0, 180.0];

/// Length of an axis of the triad, points.
const AXIS: f32 = 30.0;

/// Bands of the bar's gradient.
const BANDS: usize = 64;

fn srgb(c: [f32; 3]) -> Color32 {
    let b = crate::viewer::color_to_srgb8(c);
    Color32::from_rgb(b[0], b[1], b[2])
}

/// A value as a short label (4 significant digits).
fn label(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-3) {
        format!("{v:.3e}")
    } else {
        let s = format!(
            "{:.*}",
            (3 - v.abs().log10().floor().max(0.0) as usize).min(3),
            v
        );
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    }
}

/// Draws the scalar bar of `map` over `range` in the top right corner of `view`, with
/// `name` above and the max, middle and min values to its left; returns what it covers.
pub(super) fn scalar_bar(
    painter: &Painter,
    view: Rect,
    map: NamedColorMap,
    range: [f64; 2],
    name: &str,
) -> Rect {
    let font = FontId::proportional(13.0);
    let text = Color32::from_gray(230);
    let title_h = 18.0;
    let h = BAR[1].min(view.height() - 2.0 * MARGIN - title_h).max(20.0);
    let bar = Rect::from_min_size(
        Pos2::new(view.max.x - MARGIN - BAR[0], view.min.y + MARGIN + title_h),
        egui::vec2(BAR[0], h),
    );
    let Ok(table) = map.color_map(range) else {
        return Rect::NOTHING;
    };
    let mut mesh = egui::Mesh::default();
    for i in 0..=BANDS {
        let t = i as f64 / BANDS as f64;
        // Bottom: the low end.
        let y = bar.max.y - t as f32 * bar.height();
        let c = srgb(table.color(range[0] + t * (range[1] - range[0])));
        mesh.colored_vertex(Pos2::new(bar.min.x, y), c);
        mesh.colored_vertex(Pos2::new(bar.max.x, y), c);
        if i > 0 {
            let k = 2 * i as u32;
            mesh.add_triangle(k - 2, k - 1, k);
            mesh.add_triangle(k - 1, k + 1, k);
        }
    }
    painter.add(mesh);
    painter.rect_stroke(
        bar,
        0.0,
        Stroke::new(1.0, Color32::from_gray(200)),
        egui::StrokeKind::Outside,
    );
    let mut covered = bar.expand(1.0);
    let mid = 0.5 * (range[0] + range[1]);
    for (v, y) in [
        (range[1], bar.min.y),
        (mid, bar.center().y),
        (range[0], bar.max.y),
    ] {
        let at = Pos2::new(bar.min.x - 6.0, y);
        covered =
            covered.union(painter.text(at, Align2::RIGHT_CENTER, label(v), font.clone(), text));
    }
    let title = Pos2::new(bar.max.x, view.min.y + MARGIN);
    covered.union(painter.text(title, Align2::RIGHT_TOP, name, font, text))
}

/// Draws the world x / y / z axes (red, green, blue) as `camera` sees them, in the
/// bottom left corner of `view`; returns what it covers.
pub(super) fn axes(painter: &Painter, view: Rect, camera: &Camera) -> Rect {
    let (r, u, f) = camera.basis();
    let reach = AXIS + 12.0;
    let c = Pos2::new(view.min.x + MARGIN + reach, view.max.y - MARGIN - reach);
    let font = FontId::proportional(13.0);
    let mut axes: Vec<(usize, f64)> = (0..3)
        .map(|a| {
            let mut e = [0.0; 3];
            e[a] = 1.0;
            (a, dot(e, f))
        })
        .collect();
    // The one pointing farthest away first: nearer axes are drawn over it.
    axes.sort_by(|a, b| b.1.total_cmp(&a.1));
    let colors = [
        Color32::from_rgb(235, 70, 70),
        Color32::from_rgb(70, 205, 70),
        Color32::from_rgb(90, 130, 255),
    ];
    for (a, _) in axes {
        let mut e = [0.0; 3];
        e[a] = 1.0;
        // Screen y grows downwards.
        let d = egui::vec2(dot(e, r) as f32, -dot(e, u) as f32);
        let tip = c + d * AXIS;
        painter.line_segment([c, tip], Stroke::new(2.5, colors[a]));
        // An axis along the view direction has no screen direction of its own.
        let off = if d.length() > 1e-3 {
            d.normalized() * 8.0
        } else {
            egui::vec2(8.0, -8.0)
        };
        let at = tip + off;
        let name = ["x", "y", "z"][a];
        painter.text(at, Align2::CENTER_CENTER, name, font.clone(), colors[a]);
    }
    Rect::from_center_size(c, egui::vec2(2.0 * reach, 2.0 * reach))
}

#[cfg(test)]
mod tests {
    use super::label;

    #[test]
    fn labels_are_short() {
        assert_eq!(label(0.0), "0");
        assert_eq!(label(50.0), "50");
        assert_eq!(label(1.23456), "1.235");
        assert_eq!(label(-123.456), "-123.5");
        assert_eq!(label(1234.4), "1234");
        assert_eq!(label(2.5e-5), "2.500e-5");
    }
}
