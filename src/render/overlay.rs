//! Frame layout and the overlay drawn with egui: each scene's label and numbers (γ0, μp, J',
//! γ_acc, S2, θ, φ, Z) above it, and the colour legend below. The same painter code serves the
//! headless frames and the viewer. Coordinates are in pixels (points at 1 pixel per point),
//! origin top-left, y down (egui's convention).

use super::colormap::{self, Linear, OrientationMap, linear_to_srgb};
use super::scene::{PixelRect, world_aspect};
use super::style::{ColourMode, SceneStyle};
use crate::measure::frame::{FrameInfo, FrameSnapshot};
use egui::{Align2, Color32, FontId, Painter, Pos2, Rect, Shape, Stroke, Vec2};

/// Where each part of a frame goes.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameLayout {
    /// Per scene: the header with its label and numbers.
    pub headers: Vec<Rect>,
    /// Per scene: the viewport of the particles (fitted to the box's aspect ratio).
    pub views: Vec<PixelRect>,
    /// The legend band.
    pub footer: Rect,
}

/// Lay out `frames` side by side in a `size` (pixels) picture.
pub fn layout(size: [f32; 2], frames: &[&FrameSnapshot]) -> FrameLayout {
    let [w, h] = size;
    let header_h = (0.12 * h).clamp(44.0, 140.0);
    let footer_h = (0.08 * h).clamp(30.0, 90.0);
    let margin = (0.015 * w.min(h)).max(4.0);
    let n = frames.len().max(1) as f32;
    let column_w = w / n;
    let mut headers = Vec::new();
    let mut views = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        let x0 = k as f32 * column_w;
        headers.push(Rect::from_min_size(
            Pos2::new(x0 + margin, margin),
            Vec2::new(column_w - 2.0 * margin, header_h - margin),
        ));
        let area = PixelRect {
            x: x0 + margin,
            y: header_h + margin,
            w: column_w - 2.0 * margin,
            h: h - header_h - footer_h - 2.0 * margin,
        };
        views.push(area.fit(world_aspect(f)));
    }
    let footer = Rect::from_min_size(
        Pos2::new(margin, h - footer_h),
        Vec2::new(w - 2.0 * margin, footer_h - margin),
    );
    FrameLayout { headers, views, footer }
}

/// An egui colour from linear light.
pub fn to_color32(c: Linear) -> Color32 {
    let e = |v: f32| (linear_to_srgb(v) * 255.0).round() as u8;
    Color32::from_rgba_unmultiplied(e(c[0]), e(c[1]), e(c[2]), (c[3].clamp(0.0, 1.0) * 255.0) as u8)
}

const TEXT: Color32 = Color32::from_rgb(30, 30, 34);
const MUTED: Color32 = Color32::from_rgb(95, 95, 105);
const NOTE: Color32 = Color32::from_rgb(170, 90, 20);

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

/// The number lines of a scene's header.
pub fn info_lines(info: &FrameInfo) -> [String; 2] {
    [
        match info.strain_amplitude {
            Some(g0) => format!(
                "γ0 = {g0:.3}   μp = {:.2}   J' = {}   γ_acc = {:.2}",
                info.friction,
                fmt_opt(info.viscous_number, 3),
                info.accumulated_strain
            ),
            None => format!(
                "μp = {:.2}   J = {}   γ_acc = {:.2}",
                info.friction,
                fmt_opt(info.viscous_number, 3),
                info.accumulated_strain
            ),
        },
        format!(
            "S2 = {:.3}   θ(e·ŷ) = {:+.1}°   φ = {:.3}   Z = {:.2}",
            info.nematic_order, info.mean_angle_deg, info.packing_fraction, info.contact_number
        ),
    ]
}

/// A rotated ellipse as a polygon (for legends).
fn ellipse_shape(center: Pos2, a: f32, b: f32, theta: f32, fill: Color32) -> Shape {
    let (s, c) = theta.sin_cos();
    let points = (0..32)
        .map(|k| {
            let t = std::f32::consts::TAU * k as f32 / 32.0;
            let (x, y) = (a * t.cos(), b * t.sin());
            // Screen y points down: a counter-clockwise angle in the world turns the other way.
            Pos2::new(center.x + c * x - s * y, center.y - (s * x + c * y))
        })
        .collect();
    Shape::convex_polygon(points, fill, Stroke::new(1.0, Color32::from_black_alpha(140)))
}

/// A scene header's text, laid out: each piece with the rectangle it occupies.
#[derive(Clone, Debug)]
pub struct HeaderText {
    /// The scene's label.
    pub title: (Rect, std::sync::Arc<egui::Galley>),
    /// The number lines.
    pub lines: Vec<(Rect, std::sync::Arc<egui::Galley>)>,
    /// The fidelity note, if any: beside the title when both fit on one line, else on a line
    /// of its own below the numbers.
    pub note: Option<(Rect, std::sync::Arc<egui::Galley>)>,
}

impl HeaderText {
    /// Every piece's rectangle (title, lines, note).
    pub fn boxes(&self) -> Vec<Rect> {
        let mut b = vec![self.title.0];
        b.extend(self.lines.iter().map(|l| l.0));
        b.extend(self.note.as_ref().map(|n| n.0));
        b
    }
}

/// Lay out the text of a scene's header in `header`, so that no two pieces overlap and all
/// stay inside it: the note goes beside the title when both fit on one line, otherwise on a
/// line of its own below the numbers. Lines advance by 1.15 (title) and 1.2 (numbers) of their
/// font size, or their laid-out height if that is more; if they do not fit the header, all text
/// shrinks in steps of 10 % until they do.
pub fn header_text(painter: &Painter, header: Rect, info: &FrameInfo) -> HeaderText {
    let galley = |text: &str, font: FontId, colour: Color32| {
        painter.layout_no_wrap(text.to_owned(), font, colour)
    };
    let place =
        |g: std::sync::Arc<egui::Galley>, pos: Pos2| (Rect::from_min_size(pos, g.size()), g);
    let mut k = 1.0_f32;
    loop {
        let title_size = k * (0.30 * header.height()).clamp(12.0, 36.0);
        let body = k * (0.21 * header.height()).clamp(10.0, 26.0);
        let title_g = galley(&info.label, FontId::proportional(title_size), TEXT);
        let note_g = info.note.as_ref().map(|n| galley(n, FontId::proportional(0.8 * body), NOTE));
        let beside =
            note_g.as_ref().is_none_or(|n| title_g.size().x + body + n.size().x <= header.width());
        let mut y = header.top();
        let title = place(title_g, Pos2::new(header.left(), y));
        y = (y + 1.15 * title_size).max(title.0.bottom());
        let mut lines = Vec::new();
        for line in info_lines(info) {
            let l =
                place(galley(&line, FontId::monospace(body), MUTED), Pos2::new(header.left(), y));
            y = (y + 1.2 * body).max(l.0.bottom());
            lines.push(l);
        }
        let note = note_g.map(|g| {
            if beside {
                let x = header.right() - g.size().x;
                place(g, Pos2::new(x, header.top()))
            } else {
                let n = place(g, Pos2::new(header.left(), y));
                y = n.0.bottom();
                n
            }
        });
        let text = HeaderText { title, lines, note };
        let widest = text.boxes().iter().map(|b| b.right()).fold(0.0, f32::max);
        if (y <= header.bottom() && widest <= header.right()) || k < 0.35 {
            return text;
        }
        k -= 0.1;
    }
}

/// Paint the headers and the legend of a frame.
pub fn paint_overlay(
    painter: &Painter,
    layout: &FrameLayout,
    scenes: &[(&FrameSnapshot, SceneStyle)],
    map: &OrientationMap,
) {
    for ((frame, _), header) in scenes.iter().zip(&layout.headers) {
        let text = header_text(painter, *header, &frame.info);
        let pieces = std::iter::once(&text.title).chain(&text.lines).chain(&text.note);
        for (rect, galley) in pieces {
            painter.galley(rect.min, galley.clone(), TEXT);
        }
    }
    let Some((_, style)) = scenes.first() else { return };
    paint_legend(painter, layout.footer, style, map);
}

/// The colour legend of a style, centred in `rect`.
pub fn paint_legend(painter: &Painter, rect: Rect, style: &SceneStyle, map: &OrientationMap) {
    let size = (0.42 * rect.height()).clamp(8.0, 30.0);
    let font = FontId::proportional((0.36 * rect.height()).clamp(9.0, 22.0));
    let cy = rect.center().y;
    match style.colour {
        ColourMode::Orientation => {
            let angles = [-60, -30, 0, 30, 60, 90];
            let step = 4.0 * size;
            let label_w = 12.0 * font.size;
            let total = label_w + step * angles.len() as f32;
            let mut x = rect.center().x - 0.5 * total;
            painter.text(
                Pos2::new(x, cy),
                Align2::LEFT_CENTER,
                "major axis from +x:",
                font.clone(),
                MUTED,
            );
            x += label_w;
            for deg in angles {
                let t = (deg as f32).to_radians();
                let c = to_color32(map.at_angle(t));
                painter.add(ellipse_shape(Pos2::new(x + size, cy), size, size / 3.0, t, c));
                painter.text(
                    Pos2::new(x + 2.15 * size, cy),
                    Align2::LEFT_CENTER,
                    format!("{deg}°"),
                    font.clone(),
                    MUTED,
                );
                x += step;
            }
        }
        ColourMode::Contacts => {
            let n = colormap::CONTACT_PALETTE_SRGB.len();
            let step = 2.4 * size;
            let label_w = 7.0 * font.size;
            let total = label_w + step * n as f32;
            let mut x = rect.center().x - 0.5 * total;
            painter.text(Pos2::new(x, cy), Align2::LEFT_CENTER, "contacts:", font.clone(), MUTED);
            x += label_w;
            for k in 0..n {
                let c = to_color32(colormap::contact_colour(k as u8));
                let r = Rect::from_center_size(Pos2::new(x + 0.5 * size, cy), Vec2::splat(size));
                painter.rect_filled(r, 2.0, c);
                let label = if k + 1 == n { format!("{k}+") } else { format!("{k}") };
                painter.text(
                    Pos2::new(x + 1.2 * size, cy),
                    Align2::LEFT_CENTER,
                    label,
                    font.clone(),
                    MUTED,
                );
                x += step;
            }
        }
        ColourMode::None => {}
    }
}
