//! The scene renderer: every particle of a [`FrameSnapshot`] as one instance of a unit quad,
//! cut to an anti-aliased ellipse with a thin outline in the fragment shader; walls in neutral
//! grey; periodic images across the x edges (clipped to the box); the optional force network as
//! instanced lines of width ∝ |f_n|. One draw call per kind per scene.
//!
//! It draws into whatever render pass it is given, within the viewport it is given, so the
//! headless path (an off-screen texture) and the viewer (an egui paint callback) share it.

use super::colormap::{self, OrientationMap};
use super::style::SceneStyle;
use crate::measure::frame::FrameSnapshot;
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

/// A rectangle in target pixels, origin top-left.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelRect {
    /// Left.
    pub x: f32,
    /// Top.
    pub y: f32,
    /// Width.
    pub w: f32,
    /// Height.
    pub h: f32,
}

impl PixelRect {
    /// The largest rectangle with the aspect ratio of `world` (width/height) centred in `self`.
    pub fn fit(&self, aspect: f32) -> PixelRect {
        let (w, h) = if self.w / self.h > aspect {
            (self.h * aspect, self.h)
        } else {
            (self.w, self.w / aspect)
        };
        PixelRect { x: self.x + 0.5 * (self.w - w), y: self.y + 0.5 * (self.h - h), w, h }
    }
}

/// A pan and zoom of a scene's viewport: the viewport shows the world box shrunk `zoom` times
/// (≥ 1 zooms in) around `center` (world units). The viewport itself does not move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Magnification (1: the whole box).
    pub zoom: f32,
    /// World point at the viewport's centre.
    pub center: [f32; 2],
}

impl Camera {
    /// The whole box of `frame`.
    pub fn whole(frame: &FrameSnapshot) -> Camera {
        Camera { zoom: 1.0, center: [0.5 * frame.lx, 0.5 * (frame.y_range[0] + frame.y_range[1])] }
    }

    /// The world rectangle shown: ([x_min, x_max], [y_min, y_max]).
    pub fn window(&self, frame: &FrameSnapshot) -> ([f32; 2], [f32; 2]) {
        let hw = 0.5 * frame.lx / self.zoom;
        let hh = 0.5 * (frame.y_range[1] - frame.y_range[0]) / self.zoom;
        ([self.center[0] - hw, self.center[0] + hw], [self.center[1] - hh, self.center[1] + hh])
    }

    /// World point under pixel `(px, py)` of a viewport `view` (pixels, y down).
    pub fn world_at(&self, frame: &FrameSnapshot, view: PixelRect, px: f32, py: f32) -> [f32; 2] {
        let ([x0, x1], [y0, y1]) = self.window(frame);
        let u = (px - view.x) / view.w.max(1.0);
        let v = (py - view.y) / view.h.max(1.0);
        [x0 + u * (x1 - x0), y1 - v * (y1 - y0)]
    }
}

/// World box of a frame: x ∈ [0, L_x], y ∈ y_range.
pub fn world_aspect(frame: &FrameSnapshot) -> f32 {
    frame.lx / (frame.y_range[1] - frame.y_range[0]).max(1e-6)
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct Globals {
    scale: [f32; 2],
    offset: [f32; 2],
    pixel: f32,
    outline_px: f32,
    /// 1 when the target is not sRGB and the shader must encode its output itself.
    encode_srgb: f32,
    _pad: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct EllipseInstance {
    center: [f32; 2],
    axes: [f32; 2],
    dir: [f32; 2],
    color: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct LineInstance {
    from: [f32; 2],
    to: [f32; 2],
    half_width: f32,
    color: [f32; 4],
}

/// Outline width in pixels.
const OUTLINE_PX: f32 = 1.1;
/// Half-width of a force line carrying the mean force, in d̄.
const FORCE_HALF_WIDTH: f32 = 0.04;
/// Widest force line, in d̄.
const FORCE_MAX_HALF_WIDTH: f32 = 0.2;

struct SceneGpu {
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    ellipses: wgpu::Buffer,
    ellipse_capacity: usize,
    ellipse_count: u32,
    lines: wgpu::Buffer,
    line_capacity: usize,
    line_count: u32,
    viewport: PixelRect,
    /// The instances last uploaded (kept to skip the upload of an unchanged picture, and to
    /// reuse their allocation).
    ellipse_data: Vec<EllipseInstance>,
    line_data: Vec<LineInstance>,
    /// Where the next picture's instances are built, before they are compared with the last.
    ellipse_scratch: Vec<EllipseInstance>,
    line_scratch: Vec<LineInstance>,
}

/// GPU resources for drawing scenes.
pub struct SceneRenderer {
    ellipse_pipeline: wgpu::RenderPipeline,
    line_pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    scenes: Vec<SceneGpu>,
    map: OrientationMap,
    encode_srgb: bool,
}

fn instance_buffer(device: &wgpu::Device, label: &str, bytes: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(64) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

impl SceneRenderer {
    /// Pipelines for a colour target of `format`. Shaders compute linear light: an sRGB format
    /// encodes it in hardware; for other formats (eframe's window surfaces) the shader does.
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("arrest scene"),
            source: wgpu::ShaderSource::Wgsl(
                include_str!("../../assets/shaders/scene.wgsl").into(),
            ),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("arrest globals"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("arrest scene"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let blend = wgpu::ColorTargetState {
            format,
            blend: Some(wgpu::BlendState::ALPHA_BLENDING),
            write_mask: wgpu::ColorWrites::ALL,
        };
        let pipeline = |vs: &str, fs: &str, attributes: &[wgpu::VertexAttribute], stride: usize| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(vs),
                layout: Some(&pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: stride as u64,
                        step_mode: wgpu::VertexStepMode::Instance,
                        attributes,
                    })],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleStrip,
                    ..Default::default()
                },
                depth_stencil: None,
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(blend.clone())],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let ellipse_pipeline = pipeline(
            "vs_ellipse",
            "fs_ellipse",
            &wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2, 2 => Float32x2, 3 => Float32x4],
            std::mem::size_of::<EllipseInstance>(),
        );
        let line_pipeline = pipeline(
            "vs_line",
            "fs_line",
            &wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2, 2 => Float32, 3 => Float32x4],
            std::mem::size_of::<LineInstance>(),
        );
        SceneRenderer {
            ellipse_pipeline,
            line_pipeline,
            layout,
            scenes: Vec::new(),
            map: OrientationMap::new(),
            encode_srgb: !format.is_srgb(),
        }
    }

    /// The orientation colour map in use.
    pub fn orientation_map(&self) -> &OrientationMap {
        &self.map
    }

    /// Upload the instances of each scene, drawn in `viewports` (target pixels), replacing what
    /// was prepared before. `target` is the render target's size in pixels.
    pub fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        scenes: &[(&FrameSnapshot, PixelRect, SceneStyle)],
        target: [u32; 2],
    ) {
        self.prepare_with_cameras(device, queue, scenes, &[], target);
    }

    /// [`SceneRenderer::prepare`] with a pan and zoom per scene (`cameras[k]` for scene k; the
    /// whole box where there is none).
    pub fn prepare_with_cameras(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        scenes: &[(&FrameSnapshot, PixelRect, SceneStyle)],
        cameras: &[Camera],
        target: [u32; 2],
    ) {
        while self.scenes.len() < scenes.len() {
            let globals = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("arrest globals"),
                contents: bytemuck::bytes_of(&Globals::zeroed()),
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            });
            let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("arrest globals"),
                layout: &self.layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: globals.as_entire_binding(),
                }],
            });
            self.scenes.push(SceneGpu {
                globals,
                bind_group,
                ellipses: instance_buffer(device, "arrest ellipses", 0),
                ellipse_capacity: 0,
                ellipse_count: 0,
                lines: instance_buffer(device, "arrest lines", 0),
                line_capacity: 0,
                line_count: 0,
                viewport: PixelRect::default(),
                ellipse_data: Vec::new(),
                line_data: Vec::new(),
                ellipse_scratch: Vec::new(),
                line_scratch: Vec::new(),
            });
        }
        self.scenes.truncate(scenes.len());
        for (k, (frame, rect, style)) in scenes.iter().enumerate() {
            let view = clamp_rect(*rect, target);
            let world_w = frame.lx;
            let world_h = frame.y_range[1] - frame.y_range[0];
            let encode_srgb = if self.encode_srgb { 1.0 } else { 0.0 };
            let globals = match cameras.get(k) {
                None => Globals {
                    scale: [2.0 / world_w, 2.0 / world_h],
                    offset: [-1.0, -1.0 - 2.0 * frame.y_range[0] / world_h],
                    pixel: world_w / view.w.max(1.0),
                    outline_px: OUTLINE_PX,
                    encode_srgb,
                    _pad: 0.0,
                },
                Some(cam) => {
                    let z = cam.zoom.max(1e-3);
                    let scale = [2.0 * z / world_w, 2.0 * z / world_h];
                    Globals {
                        scale,
                        offset: [-cam.center[0] * scale[0], -cam.center[1] * scale[1]],
                        pixel: world_w / (z * view.w.max(1.0)),
                        outline_px: OUTLINE_PX,
                        encode_srgb,
                        _pad: 0.0,
                    }
                }
            };
            let gpu = &mut self.scenes[k];
            queue.write_buffer(&gpu.globals, 0, bytemuck::bytes_of(&globals));
            instances(frame, style, &self.map, &mut gpu.ellipse_scratch, &mut gpu.line_scratch);
            std::mem::swap(&mut gpu.ellipse_scratch, &mut gpu.ellipse_data);
            std::mem::swap(&mut gpu.line_scratch, &mut gpu.line_data);
            // An unchanged picture (paused, or a repaint for the UI alone) is not uploaded again.
            // (Both start empty, so a first picture with anything in it differs.)
            let unchanged = bytes(&gpu.ellipse_data) == bytes(&gpu.ellipse_scratch)
                && bytes(&gpu.line_data) == bytes(&gpu.line_scratch);
            let (ellipses, lines) = (&gpu.ellipse_data, &gpu.line_data);
            if ellipses.len() > gpu.ellipse_capacity {
                gpu.ellipse_capacity = ellipses.len().next_power_of_two();
                gpu.ellipses = instance_buffer(
                    device,
                    "arrest ellipses",
                    gpu.ellipse_capacity * std::mem::size_of::<EllipseInstance>(),
                );
            }
            if lines.len() > gpu.line_capacity {
                gpu.line_capacity = lines.len().next_power_of_two();
                gpu.lines = instance_buffer(
                    device,
                    "arrest lines",
                    gpu.line_capacity * std::mem::size_of::<LineInstance>(),
                );
            }
            if !ellipses.is_empty() && !unchanged {
                queue.write_buffer(&gpu.ellipses, 0, bytemuck::cast_slice(ellipses));
            }
            if !lines.is_empty() && !unchanged {
                queue.write_buffer(&gpu.lines, 0, bytemuck::cast_slice(lines));
            }
            gpu.ellipse_count = ellipses.len() as u32;
            gpu.line_count = lines.len() as u32;
            gpu.viewport = view;
        }
    }

    /// Draw the prepared scenes into `pass` (each in its viewport, clipped to it).
    pub fn paint(&self, pass: &mut wgpu::RenderPass<'_>) {
        for gpu in &self.scenes {
            let v = gpu.viewport;
            if v.w < 1.0 || v.h < 1.0 {
                continue;
            }
            pass.set_viewport(v.x, v.y, v.w, v.h, 0.0, 1.0);
            pass.set_scissor_rect(v.x as u32, v.y as u32, v.w as u32, v.h as u32);
            pass.set_bind_group(0, &gpu.bind_group, &[]);
            if gpu.ellipse_count > 0 {
                pass.set_pipeline(&self.ellipse_pipeline);
                pass.set_vertex_buffer(0, gpu.ellipses.slice(..));
                pass.draw(0..4, 0..gpu.ellipse_count);
            }
            if gpu.line_count > 0 {
                pass.set_pipeline(&self.line_pipeline);
                pass.set_vertex_buffer(0, gpu.lines.slice(..));
                pass.draw(0..4, 0..gpu.line_count);
            }
        }
    }
}

/// The bytes of instances, for comparing two pictures.
fn bytes<T: Pod>(v: &[T]) -> &[u8] {
    bytemuck::cast_slice(v)
}

/// Keep a viewport inside the target (wgpu rejects viewports and scissors that leave it).
fn clamp_rect(r: PixelRect, target: [u32; 2]) -> PixelRect {
    let (tw, th) = (target[0] as f32, target[1] as f32);
    let x = r.x.clamp(0.0, tw);
    let y = r.y.clamp(0.0, th);
    PixelRect { x, y, w: r.w.min(tw - x).max(0.0), h: r.h.min(th - y).max(0.0) }
}

/// The instances of one scene, into `ellipses` and `lines` (cleared first).
fn instances(
    frame: &FrameSnapshot,
    style: &SceneStyle,
    map: &OrientationMap,
    ellipses: &mut Vec<EllipseInstance>,
    lines: &mut Vec<LineInstance>,
) {
    ellipses.clear();
    lines.clear();
    let lx = frame.lx;
    // Walls first, so mobile particles are drawn over them.
    for pass_walls in [true, false] {
        for p in frame.particles.iter().filter(|p| p.wall == pass_walls) {
            let color = style.colour_of(p, map);
            let inst =
                |x: f32| EllipseInstance { center: [x, p.y], axes: [p.a, p.b], dir: p.dir, color };
            ellipses.push(inst(p.x));
            // Periodic images of particles that cross an x edge.
            if p.x < p.a {
                ellipses.push(inst(p.x + lx));
            }
            if p.x > lx - p.a {
                ellipses.push(inst(p.x - lx));
            }
        }
    }
    if style.forces
        && let Some(forces) = &frame.forces
    {
        let mean = forces.iter().map(|f| f.force).sum::<f32>() / forces.len().max(1) as f32;
        let color = colormap::hex(colormap::FORCE_SRGB);
        let color = [color[0], color[1], color[2], 0.85];
        for f in forces {
            let half_width =
                (FORCE_HALF_WIDTH * f.force / mean.max(1e-30)).min(FORCE_MAX_HALF_WIDTH);
            for shift in [0.0, lx, -lx] {
                let (x0, x1) = (f.from[0] + shift, f.to[0] + shift);
                if x0.max(x1) < 0.0 || x0.min(x1) > lx {
                    continue;
                }
                lines.push(LineInstance {
                    from: [x0, f.from[1]],
                    to: [x1, f.to[1]],
                    half_width,
                    color,
                });
            }
        }
    }
}
