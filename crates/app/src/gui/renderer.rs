//! The viewport's own wgpu pipeline behind egui's paint callback. `prepare` draws every capsule
//! into an offscreen colour target (multisampled when the adapter allows, cleared transparent)
//! with a depth texture, both created and resized here and kept in egui's callback resources:
//! instanced from two meshes, a fine one for capsules that cover a few pixels or more and a coarse
//! one for thin or distant ones (see [`super::level_of_detail`]); and in the same pass, depth-tested
//! with them, the model's bone meshes ([`super::bone_meshes`]): one vertex buffer per model,
//! uploaded when the model changes, each vertex moved by its body's pose from a uniform table
//! written each frame, lit as the capsules are in the bone colour. `paint` composes the viewport in
//! egui's render pass, one fragment per pixel: the sky gradient, the floor with its grid and soft
//! shadow (where the pixel's ray meets y = 0), and the capsules' image over both.
//!
//! Why the sky and floor are drawn in the compose pass and not as passes of their own: on a
//! software rasterizer (lavapipe, llvmpipe) every pass over the viewport costs its rasterization
//! whatever the shader, and the sky and floor passes took 8 and 4 ms of a ~40 ms frame, the
//! capsules' 40 000 triangles a further 10 ms (`SINEW_FRAME_LOG=1` under Xvfb, 1280×800).
//! A capsule part on the far side of the floor from the eye is hidden by the floor's opacity
//! there, as the depth test against the floor used to do.

use bytemuck::{Pod, Zeroable};
use eframe::egui;
use eframe::egui_wgpu::{self, CallbackResources, CallbackTrait, ScreenDescriptor};
use eframe::wgpu;
use eframe::wgpu::util::DeviceExt;

use super::bone_meshes::{BoneMeshes, BoneVertex, MAX_MESH_BODIES};
use super::scene::{BonePose, Instance};

/// Depth format of the offscreen pass.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Colour format of the offscreen pass (lighting in linear, stored as sRGB).
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// The fine capsule mesh: segments around and rings per hemisphere.
const FINE: MeshDetail = MeshDetail { around: 14, rings: 3 };
/// The coarse capsule mesh, for capsules a few pixels across: its largest deviation from the
/// true surface is 8 % of the radius around (cos 22.5°) and 29 % at the very tip.
const COARSE: MeshDetail = MeshDetail { around: 8, rings: 1 };

/// How finely a capsule mesh is divided.
#[derive(Clone, Copy, Debug)]
struct MeshDetail {
    around: u32,
    rings: u32,
}

/// The per-frame constants of the shaders.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Uniforms {
    /// World → clip.
    pub view_proj: [[f32; 4]; 4],
    /// Clip → world (the compose pass casts each pixel's ray with it).
    pub inv_view_proj: [[f32; 4]; 4],
    /// The eye (xyz).
    pub eye: [f32; 4],
    /// Direction toward the key light (xyz).
    pub light_dir: [f32; 4],
    /// Soft shadow on the floor: centre x, z (m), radius (m), strength (0..1).
    pub shadow: [f32; 4],
    /// Floor: centre x, z (m), half size (m), unused.
    pub floor: [f32; 4],
    /// Sky colour at the top of the viewport (linear RGB).
    pub sky_top: [f32; 4],
    /// Sky colour at the bottom.
    pub sky_bottom: [f32; 4],
    /// Floor colour (linear RGB, opacity).
    pub floor_color: [f32; 4],
    /// Grid line colour (linear RGB, strength).
    pub grid_color: [f32; 4],
    /// The bone meshes' colour (linear RGB, unused).
    pub bone_color: [f32; 4],
}

const SCENE_SHADER: &str = r#"
struct Uniforms {
    view_proj: mat4x4<f32>,
    inv_view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    light_dir: vec4<f32>,
    shadow: vec4<f32>,
    floor: vec4<f32>,
    sky_top: vec4<f32>,
    sky_bottom: vec4<f32>,
    floor_color: vec4<f32>,
    grid_color: vec4<f32>,
    bone_color: vec4<f32>,
};
@group(0) @binding(0) var<uniform> u: Uniforms;

struct MeshIn {
    @location(0) dir_end: vec4<f32>,
    @location(1) a: vec4<f32>,
    @location(2) b: vec4<f32>,
    @location(3) color: vec4<f32>,
};

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

@vertex
fn vs_mesh(v: MeshIn) -> MeshOut {
    let axis = v.b.xyz - v.a.xyz;
    let len = length(axis);
    var w = vec3<f32>(0.0, 1.0, 0.0);
    if (len > 1e-6) {
        w = axis / len;
    }
    var helper = vec3<f32>(1.0, 0.0, 0.0);
    if (abs(w.x) > 0.9) {
        helper = vec3<f32>(0.0, 0.0, 1.0);
    }
    let e1 = normalize(cross(w, helper));
    let e2 = cross(w, e1);
    let n = normalize(e1 * v.dir_end.x + e2 * v.dir_end.y + w * v.dir_end.z);
    let center = mix(v.a.xyz, v.b.xyz, v.dir_end.w);
    let r = mix(v.a.w, v.b.w, v.dir_end.w);
    let world = center + n * r;
    var out: MeshOut;
    out.clip = u.view_proj * vec4<f32>(world, 1.0);
    out.world = world;
    out.normal = n;
    out.color = v.color;
    return out;
}

// A body's pose: the rows of its 3×4 body-to-world matrix.
struct BonePose {
    x: vec4<f32>,
    y: vec4<f32>,
    z: vec4<f32>,
};
@group(1) @binding(0) var<uniform> poses: array<BonePose, MAX_MESH_BODIES>;

struct BoneIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) body: u32,
};

@vertex
fn vs_bone(v: BoneIn) -> MeshOut {
    let m = poses[min(v.body, MAX_MESH_BODIES - 1u)];
    let p = vec4<f32>(v.position, 1.0);
    let d = vec4<f32>(v.normal, 0.0);
    let world = vec3<f32>(dot(m.x, p), dot(m.y, p), dot(m.z, p));
    var out: MeshOut;
    out.clip = u.view_proj * vec4<f32>(world, 1.0);
    out.world = world;
    out.normal = vec3<f32>(dot(m.x, d), dot(m.y, d), dot(m.z, d));
    out.color = vec4<f32>(u.bone_color.rgb, 0.0);
    return out;
}

@fragment
fn fs_mesh(i: MeshOut) -> @location(0) vec4<f32> {
    let n = normalize(i.normal);
    let v = normalize(u.eye.xyz - i.world);
    let l = normalize(u.light_dir.xyz);
    let base = i.color.rgb;
    let key = max(dot(n, l), 0.0);
    let fill = max(dot(n, normalize(vec3<f32>(-l.x, 0.25, -l.z))), 0.0);
    let hemi = mix(vec3<f32>(0.22, 0.21, 0.20), vec3<f32>(0.52, 0.56, 0.64), 0.5 + 0.5 * n.y);
    let h = normalize(l + v);
    let spec = pow(max(dot(n, h), 0.0), 48.0) * 0.22 * key;
    let facing = clamp(dot(n, v), 0.0, 1.0);
    var color = base * (hemi * 0.62 + key * 0.78 + fill * 0.18) + vec3<f32>(spec);
    color = color + vec3<f32>(0.05) * pow(1.0 - facing, 3.0);
    if (i.color.a > 0.5) {
        let rim = smoothstep(0.35, 0.8, 1.0 - facing);
        color = mix(color, vec3<f32>(0.92, 0.06, 0.03), rim);
    }
    // Beyond the floor, seen from the eye: covered by the floor's opacity where the ray crosses
    // it (the compose pass draws the floor behind this image; premultiplied alpha).
    var hidden = 0.0;
    if ((i.world.y < 0.0) != (u.eye.y < 0.0)) {
        let s = u.eye.y / (u.eye.y - i.world.y);
        hidden = floor_opacity(u.eye.xz + (i.world.xz - u.eye.xz) * s);
    }
    return vec4<f32>(color * (1.0 - hidden), 1.0 - hidden);
}

/// The floor's opacity at a point of it: fading out towards its edge.
fn floor_opacity(xz: vec2<f32>) -> f32 {
    let r = length(xz - u.floor.xy) / u.floor.z;
    return u.floor_color.a * (1.0 - smoothstep(0.3, 1.0, r));
}

fn grid(coord: vec2<f32>, spacing: f32, width: f32) -> f32 {
    let g = coord / spacing;
    let d = abs(fract(g - 0.5) - 0.5) / max(fwidth(g), vec2<f32>(1e-6));
    return 1.0 - clamp(min(d.x, d.y) - width, 0.0, 1.0);
}

@group(1) @binding(0) var image: texture_2d<f32>;
@group(1) @binding(1) var image_sampler: sampler;

struct ComposeOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_compose(@builtin(vertex_index) index: u32) -> ComposeOut {
    let x = f32(i32(index & 1u) * 4 - 1);
    let y = f32(i32(index >> 1u) * 4 - 1);
    var out: ComposeOut;
    out.clip = vec4<f32>(x, y, 0.0, 1.0);
    out.uv = vec2<f32>(0.5 * (x + 1.0), 0.5 * (1.0 - y));
    return out;
}

// The sRGB curve without pow (a software rasterizer spends most of a full-viewport pass in three
// pows a pixel): above the linear toe, 1.055 c^(1/2.4) − 0.055 ≈ a·c^(1/2) + b·c^(1/4) + d·c^(1/8)
// (Ian Taylor's fit: within 1.6e-3 of it on [0, 1], 0.4 of an 8-bit step), from three sqrts.
fn to_srgb(c: vec3<f32>) -> vec3<f32> {
    let lo = c * 12.92;
    let s1 = sqrt(max(c, vec3<f32>(0.0)));
    let s2 = sqrt(s1);
    let s3 = sqrt(s2);
    let hi = 0.585122381 * s1 + 0.783140355 * s2 - 0.368262736 * s3;
    return select(hi, lo, c <= vec3<f32>(0.0031308));
}

@fragment
fn fs_compose(i: ComposeOut) -> @location(0) vec4<f32> {
    // The sky: a vertical gradient over the viewport.
    let t = clamp(1.0 - i.uv.y, 0.0, 1.0);
    let sky = mix(u.sky_bottom.rgb, u.sky_top.rgb, t * t * (3.0 - 2.0 * t));
    // The pixel's ray from the eye to the far plane, and where it crosses y = 0 (as a fraction
    // of the way); computed for every pixel so that the grid's derivatives are defined.
    let far_h = u.inv_view_proj * vec4<f32>(2.0 * i.uv.x - 1.0, 1.0 - 2.0 * i.uv.y, 1.0, 1.0);
    let far = far_h.xyz / far_h.w;
    let drop = u.eye.y - far.y;
    let s = u.eye.y / select(drop, 1e-12, abs(drop) < 1e-12);
    let xz = u.eye.xz + (far.xz - u.eye.xz) * clamp(s, 0.0, 1.0);
    let minor = grid(xz, 0.1, 0.0);
    let major = grid(xz, 1.0, 0.6);
    let line = max(minor * 0.35, major) * u.grid_color.a;
    var ground = mix(u.floor_color.rgb, u.grid_color.rgb, line);
    let d = length(xz - u.shadow.xy) / max(u.shadow.z, 1e-3);
    ground = ground * (1.0 - u.shadow.w * exp(-2.5 * d * d));
    let opacity = select(0.0, floor_opacity(xz), s > 0.0 && s <= 1.0);
    let back = mix(sky, ground, opacity);
    // The capsules (premultiplied) over the floor and sky.
    let scene = textureSample(image, image_sampler, i.uv);
    let c = scene.rgb + (1.0 - scene.a) * back;
    if (ENCODE) {
        return vec4<f32>(to_srgb(c), 1.0);
    }
    return vec4<f32>(c, 1.0);
}
"#;

/// The scene shader for a compose target that stores what it is given (`encode`: not an sRGB
/// format, so the shader encodes) or encodes itself.
fn scene_shader(encode: bool) -> String {
    format!("const ENCODE: bool = {encode};\nconst MAX_MESH_BODIES: u32 = {MAX_MESH_BODIES}u;\n{SCENE_SHADER}")
}

/// A model's bone meshes on the GPU.
struct BoneGeometry {
    /// The [`BoneMeshes::id`] uploaded.
    id: u64,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
}

/// The render targets of one viewport size.
struct Targets {
    size: [u32; 2],
    /// The multisampled colour target (None without MSAA: draw straight into `resolved`).
    color: Option<wgpu::TextureView>,
    resolved: wgpu::TextureView,
    depth: wgpu::TextureView,
    compose_bind_group: wgpu::BindGroup,
}

/// Everything the viewport keeps on the GPU (in egui's callback resources).
pub struct ViewportResources {
    mesh_pipeline: wgpu::RenderPipeline,
    compose_pipeline: wgpu::RenderPipeline,
    image_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    /// Both capsule meshes, the fine one first.
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    /// The fine mesh's indices in `indices`.
    fine_indices: std::ops::Range<u32>,
    /// The coarse mesh's indices, and where its vertices start.
    coarse_indices: std::ops::Range<u32>,
    coarse_base_vertex: i32,
    instances: wgpu::Buffer,
    instance_capacity: usize,
    uniforms: wgpu::Buffer,
    uniform_bind_group: wgpu::BindGroup,
    bone_pipeline: wgpu::RenderPipeline,
    /// The bodies' poses, [`MAX_MESH_BODIES`] of them, and their bind group.
    bone_poses: wgpu::Buffer,
    bone_bind_group: wgpu::BindGroup,
    bone_geometry: Option<BoneGeometry>,
    sample_count: u32,
    /// The offscreen image's size relative to the viewport's (see [`install`]).
    resolution_scale: f32,
    targets: Option<Targets>,
}

/// The capsule mesh: per vertex a unit direction in the capsule's frame (z along the axis) and
/// which end it belongs to (0 at `a`, 1 at `b`); the lower hemisphere sits at `a`, the upper at
/// `b`, and the quads between the two equators are the cylinder.
fn capsule_mesh(detail: MeshDetail) -> (Vec<[f32; 4]>, Vec<u32>) {
    let MeshDetail { around, rings } = detail;
    let mut vertices = Vec::new();
    let mut ring_count = 0;
    for end in 0..2 {
        for r in 0..=rings {
            // Latitude from −90° to 0° at a, 0° to 90° at b.
            let lat = if end == 0 {
                -std::f32::consts::FRAC_PI_2 * (1.0 - r as f32 / rings as f32)
            } else {
                std::f32::consts::FRAC_PI_2 * r as f32 / rings as f32
            };
            let (sl, cl) = lat.sin_cos();
            for k in 0..=around {
                let lon = std::f32::consts::TAU * k as f32 / around as f32;
                let (so, co) = lon.sin_cos();
                vertices.push([cl * co, cl * so, sl, end as f32]);
            }
            ring_count += 1;
        }
    }
    let per_ring = around + 1;
    let mut indices = Vec::new();
    for r in 0..ring_count - 1 {
        for k in 0..around {
            let (i0, i1) = (r * per_ring + k, r * per_ring + k + 1);
            let (j0, j1) = (i0 + per_ring, i1 + per_ring);
            indices.extend_from_slice(&[i0, i1, j0, i1, j1, j0]);
        }
    }
    (vertices, indices)
}

/// One uniform buffer of `size` bytes, writable from the CPU, with its bind group (binding 0,
/// seen by the `visibility` stages) and that group's layout.
fn uniform_binding(
    device: &wgpu::Device,
    label: &str,
    visibility: wgpu::ShaderStages,
    size: usize,
) -> (wgpu::BindGroupLayout, wgpu::Buffer, wgpu::BindGroup) {
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    });
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout: &layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: buffer.as_entire_binding(),
        }],
    });
    (layout, buffer, group)
}

impl ViewportResources {
    /// Creates the pipelines and buffers for drawing into egui's `target_format` pass, with
    /// `sample_count`-fold multisampling offscreen (1 or 4).
    pub fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat, sample_count: u32) -> Self {
        let scene_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("sinew scene shader"),
            source: wgpu::ShaderSource::Wgsl(scene_shader(!target_format.is_srgb()).into()),
        });
        let (uniform_layout, uniforms, uniform_bind_group) = uniform_binding(
            device,
            "sinew uniforms",
            wgpu::ShaderStages::VERTEX_FRAGMENT,
            std::mem::size_of::<Uniforms>(),
        );
        let scene_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("sinew scene"),
            bind_group_layouts: &[Some(&uniform_layout)],
            immediate_size: 0,
        });
        let (bone_pose_layout, bone_poses, bone_bind_group) = uniform_binding(
            device,
            "sinew bone poses",
            wgpu::ShaderStages::VERTEX,
            MAX_MESH_BODIES * std::mem::size_of::<BonePose>(),
        );
        let bone_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("sinew bone meshes"),
            bind_group_layouts: &[Some(&uniform_layout), Some(&bone_pose_layout)],
            immediate_size: 0,
        });
        let multisample = wgpu::MultisampleState {
            count: sample_count,
            mask: !0,
            alpha_to_coverage_enabled: false,
        };
        let depth = |write: bool, compare: wgpu::CompareFunction| {
            Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(write),
                depth_compare: Some(compare),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            })
        };
        let vertex_layouts = [
            Some(wgpu::VertexBufferLayout {
                array_stride: 16,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![0 => Float32x4],
            }),
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Instance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &wgpu::vertex_attr_array![1 => Float32x4, 2 => Float32x4, 3 => Float32x4],
            }),
        ];
        let opaque = [Some(wgpu::ColorTargetState {
            format: COLOR_FORMAT,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        })];
        let pipeline = |label: &str,
                        layout: &wgpu::PipelineLayout,
                        vs: &str,
                        fs: &str,
                        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                        targets: &[Option<wgpu::ColorTargetState>],
                        cull: Option<wgpu::Face>,
                        depth_stencil: Option<wgpu::DepthStencilState>| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module: &scene_module,
                    entry_point: Some(vs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    front_face: wgpu::FrontFace::Ccw,
                    cull_mode: cull,
                    ..Default::default()
                },
                depth_stencil,
                multisample,
                fragment: Some(wgpu::FragmentState {
                    module: &scene_module,
                    entry_point: Some(fs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh_pipeline = pipeline(
            "sinew capsules",
            &scene_layout,
            "vs_mesh",
            "fs_mesh",
            &vertex_layouts,
            &opaque,
            Some(wgpu::Face::Back),
            depth(true, wgpu::CompareFunction::Less),
        );
        let bone_vertex_layout = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<BoneVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Uint32],
        })];
        // The meshes face outward (`bone_meshes` turns any that do not): back faces culled.
        let bone_pipeline = pipeline(
            "sinew bone meshes",
            &bone_layout,
            "vs_bone",
            "fs_mesh",
            &bone_vertex_layout,
            &opaque,
            Some(wgpu::Face::Back),
            depth(true, wgpu::CompareFunction::Less),
        );
        let image_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("sinew viewport image"),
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
        let compose_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("sinew compose"),
            bind_group_layouts: &[Some(&uniform_layout), Some(&image_layout)],
            immediate_size: 0,
        });
        let compose_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("sinew compose"),
            layout: Some(&compose_layout),
            vertex: wgpu::VertexState {
                module: &scene_module,
                entry_point: Some("vs_compose"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &scene_module,
                entry_point: Some("fs_compose"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("sinew viewport image"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let (mut mesh_vertices, mut mesh_indices) = capsule_mesh(FINE);
        let fine_indices = 0..mesh_indices.len() as u32;
        let coarse_base_vertex = mesh_vertices.len() as i32;
        let (coarse_vertices, coarse) = capsule_mesh(COARSE);
        mesh_vertices.extend_from_slice(&coarse_vertices);
        mesh_indices.extend_from_slice(&coarse);
        let coarse_indices = fine_indices.end..mesh_indices.len() as u32;
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sinew capsule vertices"),
            contents: bytemuck::cast_slice(&mesh_vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sinew capsule indices"),
            contents: bytemuck::cast_slice(&mesh_indices),
            usage: wgpu::BufferUsages::INDEX,
        });
        let instance_capacity = 1024;
        let instances = Self::instance_buffer(device, instance_capacity);
        Self {
            mesh_pipeline,
            compose_pipeline,
            image_layout,
            sampler,
            vertices,
            indices,
            fine_indices,
            coarse_indices,
            coarse_base_vertex,
            instances,
            instance_capacity,
            uniforms,
            uniform_bind_group,
            bone_pipeline,
            bone_poses,
            bone_bind_group,
            bone_geometry: None,
            sample_count,
            resolution_scale: 1.0,
            targets: None,
        }
    }

    /// A model's bone meshes in GPU buffers (once per model).
    fn upload_bones(device: &wgpu::Device, meshes: &BoneMeshes) -> BoneGeometry {
        BoneGeometry {
            id: meshes.id,
            vertices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("sinew bone mesh vertices"),
                contents: bytemuck::cast_slice(&meshes.vertices),
                usage: wgpu::BufferUsages::VERTEX,
            }),
            indices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("sinew bone mesh indices"),
                contents: bytemuck::cast_slice(&meshes.indices),
                usage: wgpu::BufferUsages::INDEX,
            }),
            index_count: meshes.indices.len() as u32,
        }
    }

    fn instance_buffer(device: &wgpu::Device, capacity: usize) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sinew instances"),
            size: (capacity * std::mem::size_of::<Instance>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// (Re)creates the targets for `size` pixels when it changed.
    fn ensure_targets(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        if self.targets.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let extent = wgpu::Extent3d {
            width: size[0],
            height: size[1],
            depth_or_array_layers: 1,
        };
        let texture = |label: &str, format: wgpu::TextureFormat, samples: u32, usage: wgpu::TextureUsages| {
            device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: extent,
                    mip_level_count: 1,
                    sample_count: samples,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
                .create_view(&wgpu::TextureViewDescriptor::default())
        };
        let resolved = texture(
            "sinew viewport colour",
            COLOR_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let color = (self.sample_count > 1).then(|| {
            texture(
                "sinew viewport colour (multisampled)",
                COLOR_FORMAT,
                self.sample_count,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
        });
        let depth = texture(
            "sinew viewport depth",
            DEPTH_FORMAT,
            self.sample_count,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let compose_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sinew viewport image"),
            layout: &self.image_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&resolved),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        });
        self.targets = Some(Targets {
            size,
            color,
            resolved,
            depth,
            compose_bind_group,
        });
    }

    /// Draws one frame of the scene offscreen.
    fn draw(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        frame: &ViewportCallback,
    ) {
        let limit = device.limits().max_texture_dimension_2d.max(1);
        let scaled = |px: u32| ((px as f32 * self.resolution_scale).round() as u32).clamp(1, limit);
        let size = [scaled(frame.size_px[0]), scaled(frame.size_px[1])];
        self.ensure_targets(device, size);
        if frame.instances.len() > self.instance_capacity {
            self.instance_capacity = frame.instances.len().next_power_of_two();
            self.instances = Self::instance_buffer(device, self.instance_capacity);
        }
        queue.write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&frame.uniforms));
        if !frame.instances.is_empty() {
            queue.write_buffer(&self.instances, 0, bytemuck::cast_slice(&frame.instances));
        }
        let bones = frame.bones.as_deref().filter(|b| !b.indices.is_empty());
        if let Some(meshes) = bones {
            if self.bone_geometry.as_ref().is_none_or(|g| g.id != meshes.id) {
                self.bone_geometry = Some(Self::upload_bones(device, meshes));
            }
            let poses = &frame.bone_poses[..frame.bone_poses.len().min(MAX_MESH_BODIES)];
            if !poses.is_empty() {
                queue.write_buffer(&self.bone_poses, 0, bytemuck::cast_slice(poses));
            }
        }
        let Some(targets) = &self.targets else { return };
        let (view, resolve_target) = match &targets.color {
            Some(msaa) => (msaa, Some(&targets.resolved)),
            None => (&targets.resolved, None),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("sinew viewport"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &targets.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if let (Some(_), Some(geometry)) = (bones, &self.bone_geometry) {
            pass.set_bind_group(0, &self.uniform_bind_group, &[]);
            pass.set_bind_group(1, &self.bone_bind_group, &[]);
            pass.set_pipeline(&self.bone_pipeline);
            pass.set_vertex_buffer(0, geometry.vertices.slice(..));
            pass.set_index_buffer(geometry.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..geometry.index_count, 0, 0..1);
        }
        if !frame.instances.is_empty() {
            pass.set_bind_group(0, &self.uniform_bind_group, &[]);
            pass.set_pipeline(&self.mesh_pipeline);
            pass.set_vertex_buffer(0, self.vertices.slice(..));
            pass.set_vertex_buffer(1, self.instances.slice(..));
            pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
            let all = frame.instances.len() as u32;
            let fine = frame.fine.min(frame.instances.len()) as u32;
            if fine > 0 {
                pass.draw_indexed(self.fine_indices.clone(), 0, 0..fine);
            }
            if all > fine {
                pass.draw_indexed(self.coarse_indices.clone(), self.coarse_base_vertex, fine..all);
            }
        }
    }
}

/// Puts the viewport's GPU resources into egui's callback resources, with 4× MSAA on a GPU that
/// supports it and none on a software rasterizer (lavapipe, llvmpipe: there it would take the
/// cores the solver needs); `SINEW_MSAA=1` or `SINEW_MSAA=4` overrides. `SINEW_VIEWPORT_SCALE`
/// (0.1 to 1, default 1) draws the capsules at that fraction of the viewport's resolution and
/// scales them up (the sky and floor stay at full resolution in the compose pass): a knob for
/// slow software rasterizers. Returns the sample count.
pub fn install(render_state: &egui_wgpu::RenderState) -> u32 {
    let software = render_state.adapter.get_info().device_type == wgpu::DeviceType::Cpu;
    let wanted = match std::env::var("SINEW_MSAA").ok().as_deref() {
        Some("1") | Some("0") | Some("off") => 1,
        Some("4") => 4,
        _ if software => 1,
        _ => 4,
    };
    let supports = |format: wgpu::TextureFormat| {
        render_state
            .adapter
            .get_texture_format_features(format)
            .flags
            .sample_count_supported(wanted)
    };
    let samples = if wanted > 1 && supports(COLOR_FORMAT) && supports(DEPTH_FORMAT) {
        wanted
    } else {
        1
    };
    let mut resources = ViewportResources::new(&render_state.device, render_state.target_format, samples);
    resources.resolution_scale = std::env::var("SINEW_VIEWPORT_SCALE")
        .ok()
        .and_then(|v| v.parse::<f32>().ok())
        .filter(|v| v.is_finite() && (0.1..=1.0).contains(v))
        .unwrap_or(1.0);
    render_state.renderer.write().callback_resources.insert(resources);
    samples
}

/// One frame of the viewport, handed to egui as a paint callback.
pub struct ViewportCallback {
    /// The capsules: the first `fine` drawn with the fine mesh, the rest with the coarse one.
    pub instances: Vec<Instance>,
    /// How many of `instances` take the fine mesh.
    pub fine: usize,
    /// The model's bone meshes (None: none drawn).
    pub bones: Option<std::sync::Arc<BoneMeshes>>,
    /// Every body's pose, for the bone meshes.
    pub bone_poses: Vec<BonePose>,
    /// The shader constants.
    pub uniforms: Uniforms,
    /// The viewport size in physical pixels.
    pub size_px: [u32; 2],
}

impl CallbackTrait for ViewportCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen_descriptor: &ScreenDescriptor,
        egui_encoder: &mut wgpu::CommandEncoder,
        callback_resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if let Some(resources) = callback_resources.get_mut::<ViewportResources>() {
            resources.draw(device, queue, egui_encoder, self);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        render_pass: &mut wgpu::RenderPass<'static>,
        callback_resources: &CallbackResources,
    ) {
        let Some(resources) = callback_resources.get::<ViewportResources>() else {
            return;
        };
        let Some(targets) = &resources.targets else { return };
        render_pass.set_pipeline(&resources.compose_pipeline);
        render_pass.set_bind_group(0, &resources.uniform_bind_group, &[]);
        render_pass.set_bind_group(1, &targets.compose_bind_group, &[]);
        render_pass.draw(0..3, 0..1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_meshes_are_closed_and_outward() {
        for detail in [FINE, COARSE] {
            capsule_mesh_is_closed_and_outward(detail);
        }
    }

    fn capsule_mesh_is_closed_and_outward(detail: MeshDetail) {
        let (v, i) = capsule_mesh(detail);
        assert_eq!(v.len() as u32, 2 * (detail.rings + 1) * (detail.around + 1));
        assert!(i.iter().all(|&k| (k as usize) < v.len()));
        // Every non-degenerate triangle faces away from the axis (CCW seen from outside).
        for t in i.chunks(3) {
            let p = |k: u32| {
                let d = v[k as usize];
                glam::Vec3::new(d[0], d[1], d[2] + if d[3] > 0.5 { 2.0 } else { 0.0 })
            };
            let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
            let n = (b - a).cross(c - a);
            if n.length() > 1e-6 {
                let centre = (a + b + c) / 3.0;
                let axis = glam::Vec3::new(0.0, 0.0, centre.z.clamp(0.0, 2.0));
                assert!(n.dot(centre - axis) > 0.0, "triangle {t:?}");
            }
        }
    }
}
