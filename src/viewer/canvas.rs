//! The scene canvas: the ellipses of one or two simulations drawn by the shared
//! [`SceneRenderer`] through an egui_wgpu paint callback, the overlay and legend painted with
//! egui's painter (the same code as the headless frames), pan (drag) and zoom (scroll, double
//! click to reset), and the hover readout of the particle under the pointer.
//!
//! The headers use the headless overlay's number lines ([`overlay::info_lines`]) and legend
//! ([`overlay::paint_legend`]), with fonts sized to the window's columns.
//!
//! Coordinates: egui points, origin top-left, y down; the renderer works in physical pixels
//! (points × pixels_per_point); world y points up.

use crate::measure::frame::FrameSnapshot;
use crate::render::colormap::OrientationMap;
use crate::render::overlay::{self, FrameLayout};
use crate::render::scene::{Camera, PixelRect, world_aspect};
use crate::render::{SceneRenderer, SceneStyle};
use eframe::egui_wgpu;
use egui::{Align2, Color32, FontId, Pos2, Rect, Sense, Vec2};
use std::sync::Arc;

/// Most magnification.
const MAX_ZOOM: f32 = 40.0;

/// Pan and zoom, shared by the scenes of a comparison.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Magnification (1: the whole box).
    pub zoom: f32,
    /// Offset of the viewport's centre from the box centre, world units.
    pub pan: [f32; 2],
}

impl Default for View {
    fn default() -> Self {
        View { zoom: 1.0, pan: [0.0, 0.0] }
    }
}

impl View {
    /// Zoom by `factor` (clamped to 1..=[`MAX_ZOOM`]) about pixel `p` of viewport `rect`: the
    /// world point under `p` stays under it.
    pub fn zoom_about(&mut self, frame: &FrameSnapshot, rect: PixelRect, p: [f32; 2], factor: f32) {
        let before = self.camera(frame).world_at(frame, rect, p[0], p[1]);
        self.zoom = (self.zoom * factor).clamp(1.0, MAX_ZOOM);
        let after = self.camera(frame).world_at(frame, rect, p[0], p[1]);
        self.pan[0] += before[0] - after[0];
        self.pan[1] += before[1] - after[1];
    }

    /// The camera of `frame`.
    pub fn camera(&self, frame: &FrameSnapshot) -> Camera {
        let whole = Camera::whole(frame);
        Camera {
            zoom: self.zoom,
            center: [whole.center[0] + self.pan[0], whole.center[1] + self.pan[1]],
        }
    }
}

/// One scene to draw.
pub struct CanvasScene<'a> {
    /// The picture.
    pub frame: &'a Arc<FrameSnapshot>,
    /// Its style.
    pub style: SceneStyle,
    /// Per-particle max δn/(b_i + b_j), for the hover readout.
    pub max_overlap: &'a [f32],
}

/// What the pointer is over.
#[derive(Clone, Debug, PartialEq)]
pub struct Hover {
    /// Scene index.
    pub scene: usize,
    /// Particle index.
    pub particle: usize,
    /// Major-axis angle from +x, degrees in (−90, 90].
    pub angle_deg: f32,
    /// Contacts.
    pub contacts: u8,
    /// Largest δn/(b_i + b_j) of its contacts.
    pub max_overlap: f32,
    /// A wall particle.
    pub wall: bool,
}

/// The paint callback: prepares and paints the renderer stored in the callback resources.
struct SceneCallback {
    scenes: Vec<(Arc<FrameSnapshot>, PixelRect, SceneStyle, Camera)>,
}

impl egui_wgpu::CallbackTrait for SceneCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        screen: &egui_wgpu::ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(renderer) = resources.get_mut::<SceneRenderer>() else { return Vec::new() };
        let ppp = screen.pixels_per_point;
        let scenes: Vec<_> = self
            .scenes
            .iter()
            .map(|(f, r, s, _)| {
                let px = PixelRect { x: r.x * ppp, y: r.y * ppp, w: r.w * ppp, h: r.h * ppp };
                (f.as_ref(), px, *s)
            })
            .collect();
        let cameras: Vec<Camera> = self.scenes.iter().map(|(_, _, _, c)| *c).collect();
        renderer.prepare_with_cameras(device, queue, &scenes, &cameras, screen.size_in_pixels);
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        if let Some(renderer) = resources.get::<SceneRenderer>() {
            renderer.paint(pass);
        }
    }
}

/// Put a [`SceneRenderer`] for the window's target format into the callback resources.
pub fn install_renderer(render_state: &egui_wgpu::RenderState) {
    let renderer = SceneRenderer::new(&render_state.device, render_state.target_format);
    render_state.renderer.write().callback_resources.insert(renderer);
}

/// Font sizes of a header (title, numbers) for a column `width` points wide: the number lines
/// (about 60 characters of monospace) must fit.
fn header_fonts(width: f32) -> (f32, f32) {
    let body = (width / 38.0).clamp(8.0, 15.0);
    (1.3 * body, body)
}

/// The headless layout ([`overlay::layout`]) made for a window: headers sized to their column's
/// width, the legend band below, in `rect` (points).
pub fn window_layout(rect: Rect, frames: &[&FrameSnapshot]) -> FrameLayout {
    let n = frames.len().max(1) as f32;
    let column_w = rect.width() / n;
    let margin = 8.0;
    let (title, body) = header_fonts(column_w - 2.0 * margin);
    let header_h = margin + 1.2 * title + 3.0 * 1.25 * body;
    let footer_h = 44.0;
    let mut headers = Vec::new();
    let mut views = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        let x0 = rect.left() + k as f32 * column_w;
        headers.push(Rect::from_min_size(
            Pos2::new(x0 + margin, rect.top() + margin),
            Vec2::new(column_w - 2.0 * margin, header_h - margin),
        ));
        let area = PixelRect {
            x: x0 + margin,
            y: rect.top() + header_h + margin,
            w: column_w - 2.0 * margin,
            h: rect.height() - header_h - footer_h - 2.0 * margin,
        };
        views.push(area.fit(world_aspect(f)));
    }
    let footer = Rect::from_min_size(
        Pos2::new(rect.left() + margin, rect.bottom() - footer_h),
        Vec2::new(rect.width() - 2.0 * margin, footer_h - margin),
    );
    FrameLayout { headers, views, footer }
}

/// Headers (label, the headless overlay's number lines, the fidelity note) and the legend.
fn paint_overlay(
    painter: &egui::Painter,
    layout: &FrameLayout,
    scenes: &[CanvasScene<'_>],
    map: &OrientationMap,
) {
    let text = Color32::from_rgb(30, 30, 34);
    let muted = Color32::from_rgb(95, 95, 105);
    for (s, header) in scenes.iter().zip(&layout.headers) {
        let (title, body) = header_fonts(header.width());
        let info = &s.frame.info;
        let mut y = header.top();
        let mut line = |t: String, font: FontId, colour: Color32, step: f32| {
            painter.text(Pos2::new(header.left(), y), Align2::LEFT_TOP, t, font, colour);
            y += step;
        };
        line(info.label.clone(), FontId::proportional(title), text, 1.2 * title);
        for l in overlay::info_lines(info) {
            line(l, FontId::monospace(body), muted, 1.25 * body);
        }
        if let Some(note) = &info.note {
            line(
                note.clone(),
                FontId::proportional(0.9 * body),
                Color32::from_rgb(170, 90, 20),
                0.0,
            );
        }
    }
    if let Some(s) = scenes.first() {
        overlay::paint_legend(painter, layout.footer, &s.style, map);
    }
}

fn contains(view: &PixelRect, p: Pos2) -> bool {
    p.x >= view.x && p.x <= view.x + view.w && p.y >= view.y && p.y <= view.y + view.h
}

/// The particle of `frame` that covers world point `w` (periodic images included).
pub fn particle_at(frame: &FrameSnapshot, w: [f32; 2]) -> Option<usize> {
    frame.particles.iter().enumerate().rev().find_map(|(k, p)| {
        [0.0, frame.lx, -frame.lx].iter().find_map(|shift| {
            let (dx, dy) = (w[0] - (p.x + shift), w[1] - p.y);
            let u = dx * p.dir[0] + dy * p.dir[1];
            let v = -dx * p.dir[1] + dy * p.dir[0];
            ((u / p.a).powi(2) + (v / p.b).powi(2) <= 1.0).then_some(k)
        })
    })
}

/// Draw the canvas into all of `ui`'s remaining space; returns the hovered particle.
pub fn canvas_ui(
    ui: &mut egui::Ui,
    scenes: &[CanvasScene<'_>],
    view: &mut View,
    map: &OrientationMap,
) -> Option<Hover> {
    let size = ui.available_size().max(Vec2::splat(64.0));
    let (rect, response) = ui.allocate_exact_size(size, Sense::click_and_drag());
    // The canvas background is the window's clear colour (`ViewerApp::clear_color`): no pixel
    // is shaded just to paint it.
    let frames: Vec<&FrameSnapshot> = scenes.iter().map(|s| s.frame.as_ref()).collect();
    if frames.is_empty() {
        return None;
    }
    let layout = window_layout(rect, &frames);

    // Pan and zoom, in the first scene's world units (the scenes of a comparison share them).
    let first = frames[0];
    let v0 = layout.views[0];
    let world_h = first.y_range[1] - first.y_range[0];
    if response.dragged() {
        let d = response.drag_delta();
        view.pan[0] -= d.x / v0.w.max(1.0) * first.lx / view.zoom;
        view.pan[1] += d.y / v0.h.max(1.0) * world_h / view.zoom;
    }
    if response.double_clicked() {
        *view = View::default();
    }
    let pointer = response.hover_pos();
    if let Some(p) = pointer {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0
            && let Some(k) = layout.views.iter().position(|v| contains(v, p))
        {
            view.zoom_about(frames[k], layout.views[k], [p.x, p.y], (scroll * 0.003).exp());
        }
    }
    if view.zoom <= 1.0 {
        view.pan = [0.0, 0.0];
    }

    let callback = SceneCallback {
        scenes: scenes
            .iter()
            .zip(&layout.views)
            .map(|(s, v)| (Arc::clone(s.frame), *v, s.style, view.camera(s.frame)))
            .collect(),
    };
    ui.painter().add(egui_wgpu::Callback::new_paint_callback(rect, callback));
    let painter = ui.painter_at(rect);
    paint_overlay(&painter, &layout, scenes, map);
    for v in &layout.views {
        let r = Rect::from_min_size(Pos2::new(v.x, v.y), Vec2::new(v.w, v.h));
        painter.rect_stroke(
            r,
            0.0,
            egui::Stroke::new(1.0, Color32::from_gray(200)),
            egui::StrokeKind::Outside,
        );
    }

    // Hover readout.
    let p = pointer?;
    let k = layout.views.iter().position(|v| contains(v, p))?;
    let s = &scenes[k];
    let w = view.camera(s.frame).world_at(s.frame, layout.views[k], p.x, p.y);
    let i = particle_at(s.frame, w)?;
    let part = &s.frame.particles[i];
    let mut angle = part.dir[1].atan2(part.dir[0]).to_degrees();
    if angle > 90.0 {
        angle -= 180.0;
    } else if angle <= -90.0 {
        angle += 180.0;
    }
    Some(Hover {
        scene: k,
        particle: i,
        angle_deg: angle,
        contacts: part.contacts,
        max_overlap: s.max_overlap.get(i).copied().unwrap_or(0.0),
        wall: part.wall,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::frame::ParticleShape;

    fn frame() -> FrameSnapshot {
        let p = |x: f32, y: f32, theta: f32| ParticleShape {
            x,
            y,
            a: 1.0,
            b: 0.25,
            dir: [theta.cos(), theta.sin()],
            contacts: 2,
            wall: false,
        };
        FrameSnapshot {
            lx: 10.0,
            y_range: [0.0, 10.0],
            particles: vec![p(2.0, 5.0, 0.0), p(9.6, 3.0, std::f32::consts::FRAC_PI_2)],
            ..Default::default()
        }
    }

    #[test]
    fn the_particle_under_a_point_includes_rotation_and_periodic_images() {
        let f = frame();
        assert_eq!(particle_at(&f, [2.9, 5.0]), Some(0), "inside along the major axis");
        assert_eq!(particle_at(&f, [2.0, 5.4]), None, "outside across the minor axis");
        assert_eq!(particle_at(&f, [9.6, 3.9]), Some(1), "rotated by 90°");
        assert_eq!(particle_at(&f, [-0.4, 3.0]), Some(1), "periodic image across x = 0");
    }

    #[test]
    fn zoom_keeps_the_world_point_under_the_pointer() {
        let f = frame();
        let view = PixelRect { x: 100.0, y: 50.0, w: 400.0, h: 400.0 };
        let whole = View::default().camera(&f);
        assert_eq!(whole.world_at(&f, view, 300.0, 250.0), [5.0, 5.0]);
        assert_eq!(whole.world_at(&f, view, 100.0, 50.0), [0.0, 10.0], "top-left is y max");
        let zoomed = View { zoom: 4.0, pan: [1.0, -2.0] }.camera(&f);
        let ([x0, x1], [y0, y1]) = zoomed.window(&f);
        assert_eq!(([x0, x1], [y0, y1]), ([4.75, 7.25], [1.75, 4.25]));
        assert_eq!(zoomed.world_at(&f, view, 300.0, 250.0), [6.0, 3.0]);
        // Zooming about a pointer off the centre keeps the world point under it.
        let mut v = View::default();
        let p = [150.0, 120.0];
        let under = v.camera(&f).world_at(&f, view, p[0], p[1]);
        v.zoom_about(&f, view, p, 3.0);
        assert_eq!(v.zoom, 3.0);
        let after = v.camera(&f).world_at(&f, view, p[0], p[1]);
        assert!((after[0] - under[0]).abs() < 1e-5 && (after[1] - under[1]).abs() < 1e-5);
        assert!(v.pan != [0.0, 0.0], "off-centre zoom pans");
        v.zoom_about(&f, view, p, 100.0);
        assert_eq!(v.zoom, MAX_ZOOM, "clamped");
    }
}
