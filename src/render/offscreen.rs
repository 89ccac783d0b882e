//! Off-screen rendering: a wgpu device without a window, an sRGB texture target, and readback of
//! finished frames as tight RGBA8 rows (sRGB-encoded, ready for PNG or a video encoder).
//!
//! Each frame is one render pass: clear, the scenes ([`SceneRenderer`]), then the egui overlay
//! ([`overlay`]). Rows are copied out padded to 256 bytes, as wgpu requires, and unpadded here.
//!
//! [`overlay`]: super::overlay

use super::colormap;
use super::overlay;
use super::scene::SceneRenderer;
use super::style::SceneStyle;
use crate::measure::frame::FrameSnapshot;
use std::fmt;

/// Rendering failures, each with what to do about it.
#[derive(Debug)]
pub enum RenderError {
    /// No GPU adapter (not even a software one).
    NoAdapter,
    /// The adapter refused a device.
    Device(String),
    /// The frame size is not usable.
    Size(String),
    /// Reading a frame back failed.
    Readback(String),
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RenderError::NoAdapter => write!(
                f,
                "no GPU adapter found (wgpu needs a Vulkan or GL driver); install one — on Debian \
                 `sudo apt-get install mesa-vulkan-drivers libvulkan1` gives a software renderer — \
                 or run without --png/--mp4"
            ),
            RenderError::Device(e) => write!(f, "the GPU adapter refused a device: {e}"),
            RenderError::Size(e) => write!(f, "{e}"),
            RenderError::Readback(e) => write!(f, "reading a frame back from the GPU failed: {e}"),
        }
    }
}

impl std::error::Error for RenderError {}

/// The colour format of every target (sRGB: shaders output linear light).
pub const TARGET_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

/// A wgpu device with a frame-sized target and readback buffer.
pub struct Offscreen {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: String,
    scene: SceneRenderer,
    egui_renderer: egui_wgpu::Renderer,
    ctx: egui::Context,
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    readback: wgpu::Buffer,
    size: [u32; 2],
    padded_row: u32,
    pixels: Vec<u8>,
}

impl Offscreen {
    /// Open a device (any adapter, software ones included) for `size` = [width, height] frames.
    pub fn new(size: [u32; 2]) -> Result<Offscreen, RenderError> {
        let [w, h] = size;
        if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
            return Err(RenderError::Size(format!("frame size {w}x{h} is outside 16–8192 pixels")));
        }
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        }))
        .map_err(|_| RenderError::NoAdapter)?;
        let info = adapter.get_info();
        let adapter_name = format!("{} ({:?})", info.name, info.backend);
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("arrest"),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("arrest frame"),
            size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: TARGET_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let padded_row = (4 * w).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("arrest readback"),
            size: (padded_row * h) as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let scene = SceneRenderer::new(&device, TARGET_FORMAT);
        let egui_renderer = egui_wgpu::Renderer::new(
            &device,
            TARGET_FORMAT,
            egui_wgpu::RendererOptions::PREDICTABLE,
        );
        Ok(Offscreen {
            device,
            queue,
            adapter: adapter_name,
            scene,
            egui_renderer,
            ctx: egui::Context::default(),
            texture,
            view,
            readback,
            size,
            padded_row,
            pixels: vec![0; (4 * w * h) as usize],
        })
    }

    /// The adapter in use, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan)".
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Frame size [width, height].
    pub fn size(&self) -> [u32; 2] {
        self.size
    }

    /// Render `scenes` side by side with their overlay and return the pixels (RGBA8, sRGB, rows
    /// top to bottom, no padding).
    pub fn render(
        &mut self,
        scenes: &[(&FrameSnapshot, SceneStyle)],
    ) -> Result<&[u8], RenderError> {
        let [w, h] = self.size;
        let frames: Vec<&FrameSnapshot> = scenes.iter().map(|(f, _)| *f).collect();
        let lay = overlay::layout([w as f32, h as f32], &frames);
        let prepared: Vec<_> =
            scenes.iter().zip(&lay.views).map(|((f, s), v)| (*f, *v, *s)).collect();
        self.scene.prepare(&self.device, &self.queue, &prepared, self.size);
        // The overlay, laid out and tessellated by egui at one pixel per point.
        let raw = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(w as f32, h as f32),
            )),
            ..Default::default()
        };
        let map = self.scene.orientation_map().clone();
        let out = self.ctx.run_pass(raw, |ctx| {
            let painter = ctx.layer_painter(egui::LayerId::background());
            overlay::paint_overlay(&painter, &lay, scenes, &map);
        });
        let jobs = self.ctx.tessellate(out.shapes, out.pixels_per_point);
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [w, h],
            pixels_per_point: out.pixels_per_point,
        };
        for (id, deltas) in &out.textures_delta.set {
            for delta in deltas {
                self.egui_renderer.update_texture(&self.device, &self.queue, *id, delta);
            }
        }
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("arrest frame"),
        });
        let extra = self.egui_renderer.update_buffers(
            &self.device,
            &self.queue,
            &mut encoder,
            &jobs,
            &screen,
        );
        {
            let bg = colormap::hex(colormap::BACKGROUND_SRGB);
            let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("arrest frame"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &self.view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0] as f64,
                            g: bg[1] as f64,
                            b: bg[2] as f64,
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let mut pass = pass.forget_lifetime();
            self.scene.paint(&mut pass);
            pass.set_viewport(0.0, 0.0, w as f32, h as f32, 0.0, 1.0);
            pass.set_scissor_rect(0, 0, w, h);
            self.egui_renderer.render(&mut pass, &jobs, &screen);
        }
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.padded_row),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        );
        self.queue.submit(extra.into_iter().chain(std::iter::once(encoder.finish())));
        for id in &out.textures_delta.free {
            self.egui_renderer.free_texture(id);
        }
        let slice = self.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        {
            let data =
                slice.get_mapped_range().map_err(|e| RenderError::Readback(e.to_string()))?;
            let row = (4 * w) as usize;
            for y in 0..h as usize {
                let src = &data[y * self.padded_row as usize..][..row];
                self.pixels[y * row..(y + 1) * row].copy_from_slice(src);
            }
        }
        self.readback.unmap();
        Ok(&self.pixels)
    }
}
