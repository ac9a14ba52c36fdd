//! Draws a [`SceneFrame`] inside egui through an egui-wgpu paint callback.
//!
//! egui's render pass has no depth buffer of its own to share, so the scene is rendered in
//! [`CallbackTrait::prepare`] into an offscreen colour + depth target (4x multisampled where
//! the format allows) sized to the scene's rectangle in pixels (or a fraction of it, see
//! [`SceneTarget::scene_divisor`]), and [`CallbackTrait::paint`] copies that image into
//! egui's pass with one triangle. The pipelines are created on first
//! use and kept in egui-wgpu's callback resources, keyed by the target's formats, so the same
//! code serves the window and the egui_kittest renderer.

use super::geometry::{SceneFrame, Vertex};
use egui_wgpu::{CallbackResources, CallbackTrait, ScreenDescriptor};
use std::collections::HashMap;

const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The render pass the scene is painted into: egui's colour format, its depth format (if the
/// renderer was created with one) and its sample count.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SceneTarget {
    /// egui's output colour format.
    pub color: wgpu::TextureFormat,
    /// egui's depth format, `None` for egui's default.
    pub depth: Option<wgpu::TextureFormat>,
    /// egui's MSAA sample count (1 by default).
    pub samples: u32,
    /// Samples of the offscreen scene (1 or 4).
    pub scene_samples: u32,
    /// Window pixels per scene pixel along each axis (1: full resolution). A software
    /// rasteriser draws the scene at half resolution (2) and the blit scales it up, which
    /// shortens its frames (RESULTS.md).
    pub scene_divisor: u32,
}

impl SceneTarget {
    /// egui-wgpu's default renderer options on `color`, with a 4x multisampled scene.
    pub fn egui_default(color: wgpu::TextureFormat) -> Self {
        Self {
            color,
            depth: None,
            samples: 1,
            scene_samples: 4,
            scene_divisor: 1,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    view_proj: [[f32; 4]; 4],
    light: [f32; 4],
}

/// One frame's scene, handed to egui as a paint callback.
pub struct SceneCallback {
    /// What to draw.
    pub frame: SceneFrame,
    /// The pass it is painted into.
    pub target: SceneTarget,
    /// The callback rectangle's size in physical pixels.
    pub size_px: [u32; 2],
}

/// Offscreen images of one size.
struct Offscreen {
    size: [u32; 2],
    /// The colour image through its sRGB view, which the scene is drawn into; the blit's
    /// bind group holds the plain view.
    scene_color: wgpu::TextureView,
    /// The multisampled colour image, resolved into `scene_color`.
    msaa: Option<wgpu::TextureView>,
    depth: wgpu::TextureView,
    blit_group: wgpu::BindGroup,
}

/// GPU state of the scene for one [`SceneTarget`].
struct SceneRenderer {
    mesh_pipeline: wgpu::RenderPipeline,
    blit_pipeline: wgpu::RenderPipeline,
    blit_layout: wgpu::BindGroupLayout,
    blit_sampler: wgpu::Sampler,
    uniforms: wgpu::Buffer,
    uniform_group: wgpu::BindGroup,
    vertices: Option<wgpu::Buffer>,
    indices: Option<wgpu::Buffer>,
    offscreen: Option<Offscreen>,
    /// The colour format of the offscreen image (the target's, so the blit is a plain copy).
    format: wgpu::TextureFormat,
    /// The format the scene is drawn in: the sRGB view of `format`.
    scene_format: wgpu::TextureFormat,
    samples: u32,
}

/// All scene renderers, one per target (normally exactly one).
#[derive(Default)]
struct SceneRenderers(HashMap<SceneTarget, SceneRenderer>);

impl SceneRenderer {
    fn new(device: &wgpu::Device, target: SceneTarget) -> Self {
        let format = target.color;
        let samples = if target.scene_samples > 1
            && format
                .guaranteed_format_features(device.features())
                .flags
                .sample_count_supported(4)
        {
            4
        } else {
            1
        };
        // The scene is drawn through an sRGB view of the offscreen image, so the hardware (or
        // the rasteriser's fast path) encodes colours instead of a `pow` per pixel in the
        // shader; the blit then copies the encoded bytes through the plain view.
        let scene_format = format.add_srgb_suffix();
        let mesh_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("tamer-gui scene"),
            source: wgpu::ShaderSource::Wgsl(include_str!("scene.wgsl").into()),
        });
        let blit_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("tamer-gui scene blit"),
            source: wgpu::ShaderSource::Wgsl(include_str!("blit.wgsl").into()),
        });
        let uniform_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("tamer-gui scene uniforms"),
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
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tamer-gui scene uniforms"),
            size: std::mem::size_of::<Uniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let uniform_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("tamer-gui scene uniforms"),
            layout: &uniform_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniforms.as_entire_binding(),
            }],
        });
        let mesh_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("tamer-gui scene"),
            bind_group_layouts: &[Some(&uniform_layout)],
            immediate_size: 0,
        });
        let vertex_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4],
        };
        let mesh_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("tamer-gui scene"),
            layout: Some(&mesh_layout),
            vertex: wgpu::VertexState {
                module: &mesh_shader,
                entry_point: Some("vs_mesh"),
                compilation_options: Default::default(),
                buffers: &[Some(vertex_layout)],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                // The 2D scene's triangles wind either way; the closed 3D meshes are cheap
                // enough drawn whole.
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: wgpu::MultisampleState {
                count: samples,
                ..Default::default()
            },
            fragment: Some(wgpu::FragmentState {
                module: &mesh_shader,
                entry_point: Some("fs_mesh"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: scene_format,
                    // Every scene colour is opaque, and blending reads each pixel back.
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let blit_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("tamer-gui scene blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        // Bilinear, so a scene drawn at a fraction of the window's resolution is scaled up
        // smoothly instead of in visible blocks; at full resolution each pixel samples its
        // own texel's centre and the copy is exact.
        let blit_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("tamer-gui scene blit"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let blit_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("tamer-gui scene blit"),
            bind_group_layouts: &[Some(&blit_layout)],
            immediate_size: 0,
        });
        let blit_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("tamer-gui scene blit"),
            layout: Some(&blit_pipeline_layout),
            vertex: wgpu::VertexState {
                module: &blit_shader,
                entry_point: Some("vs_blit"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            // egui's pass: its depth attachment (if any) is left untouched.
            depth_stencil: target.depth.map(|format| wgpu::DepthStencilState {
                format,
                depth_write_enabled: Some(false),
                depth_compare: Some(wgpu::CompareFunction::Always),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: wgpu::MultisampleState {
                count: target.samples.max(1),
                ..Default::default()
            },
            fragment: Some(wgpu::FragmentState {
                module: &blit_shader,
                entry_point: Some("fs_blit"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        Self {
            mesh_pipeline,
            blit_pipeline,
            blit_layout,
            blit_sampler,
            uniforms,
            uniform_group,
            vertices: None,
            indices: None,
            offscreen: None,
            format,
            scene_format,
            samples,
        }
    }

    fn offscreen(&mut self, device: &wgpu::Device, size: [u32; 2]) -> &Offscreen {
        if self.offscreen.as_ref().is_none_or(|o| o.size != size) {
            let extent = wgpu::Extent3d {
                width: size[0],
                height: size[1],
                depth_or_array_layers: 1,
            };
            let texture = |label, format, samples, usage, view_formats: &[wgpu::TextureFormat]| {
                device.create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: extent,
                    mip_level_count: 1,
                    sample_count: samples,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats,
                })
            };
            let color_texture = texture(
                "tamer-gui scene colour",
                self.format,
                1,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
                &[self.scene_format],
            );
            let color = color_texture.create_view(&Default::default());
            let scene_color = color_texture.create_view(&wgpu::TextureViewDescriptor {
                format: Some(self.scene_format),
                ..Default::default()
            });
            let msaa = (self.samples > 1).then(|| {
                texture(
                    "tamer-gui scene msaa",
                    self.scene_format,
                    self.samples,
                    wgpu::TextureUsages::RENDER_ATTACHMENT,
                    &[],
                )
                .create_view(&Default::default())
            });
            let depth = texture(
                "tamer-gui scene depth",
                DEPTH_FORMAT,
                self.samples,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
                &[],
            )
            .create_view(&Default::default());
            let blit_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("tamer-gui scene blit"),
                layout: &self.blit_layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(&color),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::Sampler(&self.blit_sampler),
                    },
                ],
            });
            self.offscreen = Some(Offscreen {
                size,
                scene_color,
                msaa,
                depth,
                blit_group,
            });
        }
        self.offscreen.as_ref().expect("just made")
    }

    /// Uploads `data` into `slot`, growing the buffer to the next power of two when needed.
    fn upload(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        slot: &mut Option<wgpu::Buffer>,
        data: &[u8],
        usage: wgpu::BufferUsages,
    ) {
        let needed = (data.len() as u64).max(256).next_power_of_two();
        if slot.as_ref().is_none_or(|b| b.size() < needed) {
            *slot = Some(device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("tamer-gui scene mesh"),
                size: needed,
                usage: usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        if !data.is_empty() {
            queue.write_buffer(slot.as_ref().expect("just made"), 0, data);
        }
    }
}

impl CallbackTrait for SceneCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if self.size_px[0] == 0 || self.size_px[1] == 0 {
            return Vec::new();
        }
        let renderers = resources
            .entry::<SceneRenderers>()
            .or_insert_with(SceneRenderers::default);
        let r = renderers
            .0
            .entry(self.target)
            .or_insert_with(|| SceneRenderer::new(device, self.target));
        let uniforms = Uniforms {
            view_proj: self.frame.view_proj.to_cols_array_2d(),
            light: [
                self.frame.light_dir.x,
                self.frame.light_dir.y,
                self.frame.light_dir.z,
                0.0,
            ],
        };
        queue.write_buffer(&r.uniforms, 0, bytemuck::bytes_of(&uniforms));
        SceneRenderer::upload(
            device,
            queue,
            &mut r.vertices,
            bytemuck::cast_slice(&self.frame.vertices),
            wgpu::BufferUsages::VERTEX,
        );
        SceneRenderer::upload(
            device,
            queue,
            &mut r.indices,
            bytemuck::cast_slice(&self.frame.indices),
            wgpu::BufferUsages::INDEX,
        );
        let divisor = self.target.scene_divisor.max(1);
        r.offscreen(device, self.size_px.map(|px| px.div_ceil(divisor)));
        let o = r.offscreen.as_ref().expect("made above");
        // Linear, like the shader's output: the sRGB view encodes both.
        let bg = self.frame.background;
        let clear = wgpu::Color {
            r: f64::from(bg[0]),
            g: f64::from(bg[1]),
            b: f64::from(bg[2]),
            a: f64::from(bg[3]),
        };
        let (view, resolve) = match &o.msaa {
            Some(msaa) => (msaa, Some(&o.scene_color)),
            None => (&o.scene_color, None),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("tamer-gui scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: resolve,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(clear),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &o.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            ..Default::default()
        });
        if let (Some(vb), Some(ib)) = (&r.vertices, &r.indices)
            && !self.frame.indices.is_empty()
        {
            pass.set_pipeline(&r.mesh_pipeline);
            pass.set_bind_group(0, &r.uniform_group, &[]);
            pass.set_vertex_buffer(0, vb.slice(..));
            pass.set_index_buffer(ib.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..self.frame.indices.len() as u32, 0, 0..1);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        let Some(r) = resources
            .get::<SceneRenderers>()
            .and_then(|all| all.0.get(&self.target))
        else {
            return;
        };
        let Some(o) = &r.offscreen else { return };
        pass.set_pipeline(&r.blit_pipeline);
        pass.set_bind_group(0, &o.blit_group, &[]);
        pass.draw(0..3, 0..1);
    }
}
