//! The depth peel over an engine's own vertex and index buffers (`InputDesc::Peel`), recorded
//! by an [`AoPipeline`] with no host round trip. Validated on lavapipe (synchronization
//! validation on); any message or a live allocation at the end fails a test.
//!
//! The engine's buffers are laid out unlike the crate's (32-byte vertices, position at byte 8,
//! normal at byte 20, 8 bytes of unrelated data first, UINT16 indices), a built-in scene is
//! split into two meshes drawn with two different transforms, and the result must equal the
//! crate's own peel of the same scene (the host-driven `DepthPeeler::peel`, the layer
//! generator's reference). Most tests wrap buffers of the crate's own context; two use an
//! engine written with plain ash (tests/common/engine.rs: its own instance, device, memory,
//! command buffers and fences) that records the frames into its command buffers with two
//! frames in flight.
//!
//! Why equality can be exact: each mesh is stored in model space as the world-space vertices
//! mapped by a half-turn (about X for one mesh, about Y for the other), and drawn with that
//! half-turn as its model-to-world transform. A half-turn only flips the signs of two axes, so
//! the composed model-view matrix has the view matrix's entries with two columns negated (exact
//! in f64 and again when rounded to f32), the model-space coordinates are the world ones with
//! the same signs flipped (exact), and every product in the vertex shader's matrix-vector sum
//! is bit for bit the product the crate's path computes, in the same order. The triangles are
//! drawn in the crate mesh's order, so even ties of the depth test resolve alike. Any error in
//! the layout, the index type, the index ranges, the vertex offsets or the per-draw
//! transforms moves whole triangles and fails the comparison by far more than an ulp.
#![cfg(feature = "reference")]

mod common;

use common::engine::{Engine, ENGINE_LAYOUT};
use common::frames::{read_ao, Frames, Mesh};
use common::Validated;
use glam::{DMat4, DVec3, Vec3};
use layered_ao::ao::{AoMethod, AoSettings, BlurSettings, Preset};
use layered_ao::camera::Camera;
use layered_ao::engine::OutputMode;
use layered_ao::peel::{
    half_to_f32, DepthPeeler, GBufferView, GpuMesh, InputError, LayerData, LayeredGBuffer, MeshDraw,
    PeelError, PeelGeometry, PeelSettings, Placement, VertexLayout,
};
use layered_ao::pipeline::{
    AoPipeline, EngineImage, FrameInputs, InputDesc, OutputDesc, PipelineDesc, PipelineError, RecordedFrame,
    Source,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::scene::FlatMesh;
use layered_ao::vk::ash::vk;
use layered_ao::vk::{Buffer, ExternalState, Gpu, Image, ImageDesc, VkError};

/// Big enough that every face of the scenes covers many pixels, small enough for lavapipe.
const W: u32 = 96;
const H: u32 = 72;

/// Half-turns: the model-to-world transforms of the two meshes (each its own inverse).
fn half_turn(axis: usize) -> DMat4 {
    let mut d = DVec3::splat(-1.0);
    d[axis] = 1.0;
    DMat4::from_diagonal(d.extend(1.0))
}

/// A position or normal in the engine's vertex format.
#[derive(Clone, Copy)]
enum Encoding {
    F32,
    /// R16G16B16A16_SFLOAT: only for values f16 holds exactly (checked).
    F16,
}

/// An engine's buffers: owned as the engine owns them (uploaded through staging into
/// device-local memory, the upload waited for), and seen by the crate only through
/// `Buffer::from_external` wrappers of their handles.
struct EngineMesh {
    _vertex_memory: Buffer,
    _index_memory: Buffer,
    vertices: Buffer,
    indices: Buffer,
    layout: VertexLayout,
    draws: Vec<MeshDraw>,
}

impl EngineMesh {
    fn geometry(&self) -> PeelGeometry<'_> {
        PeelGeometry {
            vertices: &self.vertices,
            layout: self.layout,
            indices: &self.indices,
            index_type: vk::IndexType::UINT16,
            draws: &self.draws,
        }
    }
}

/// Splits `flat` into two meshes (first and second half of its triangles, order kept), each
/// with its own compact vertex list stored in model space, and writes them engine-style.
fn engine_mesh(gpu: &Gpu, flat: &FlatMesh, layout: VertexLayout, encoding: Encoding) -> EngineMesh {
    let turns = [0, 1].map(|axis| (half_turn(axis), Placement::WorldFromModel(half_turn(axis))));
    placed_engine_mesh(gpu, flat, layout, encoding, turns)
}

/// [`engine_mesh`] with each half's vertices mapped by its own `model_from_flat` (normals by
/// its inverse transpose, left unnormalised: the shader normalises) and drawn with its own
/// placement.
fn placed_engine_mesh(
    gpu: &Gpu,
    flat: &FlatMesh,
    layout: VertexLayout,
    encoding: Encoding,
    split: [(DMat4, Placement); 2],
) -> EngineMesh {
    let (vertex_bytes, index_bytes, draws) = engine_data(flat, layout, encoding, split);
    let vertex_memory = gpu
        .upload_buffer(
            &vertex_bytes,
            vk::BufferUsageFlags::VERTEX_BUFFER,
            "engine vertices",
        )
        .expect("upload");
    let index_memory = gpu
        .upload_buffer(&index_bytes, vk::BufferUsageFlags::INDEX_BUFFER, "engine indices")
        .expect("upload");
    EngineMesh {
        vertices: external(gpu, &vertex_memory, vk::BufferUsageFlags::VERTEX_BUFFER),
        indices: external(gpu, &index_memory, vk::BufferUsageFlags::INDEX_BUFFER),
        _vertex_memory: vertex_memory,
        _index_memory: index_memory,
        layout,
        draws,
    }
}

/// The vertex bytes, UINT16 index bytes and draws of [`placed_engine_mesh`].
fn engine_data(
    flat: &FlatMesh,
    layout: VertexLayout,
    encoding: Encoding,
    split: [(DMat4, Placement); 2],
) -> (Vec<u8>, Vec<u8>, Vec<MeshDraw>) {
    let triangles = flat.triangle_count();
    let halves = [0..triangles / 2, triangles / 2..triangles];
    let mut vertex_bytes = Vec::new();
    let mut indices: Vec<u16> = Vec::new();
    let mut draws = Vec::new();
    let mut vertex_base = 0usize;
    for (half, range) in halves.into_iter().enumerate() {
        let (model_from_flat, placement) = split[half];
        let normal_from_flat = model_from_flat.inverse().transpose();
        let first_index = indices.len() as u32;
        let mut local: Vec<u32> = Vec::new();
        for i in flat.indices[3 * range.start..3 * range.end].iter().copied() {
            let slot = local.iter().position(|&v| v == i).unwrap_or_else(|| {
                local.push(i);
                local.len() - 1
            });
            indices.push(u16::try_from(slot).expect("a mesh of < 65536 vertices"));
        }
        for &v in &local {
            let p = model_from_flat
                .transform_point3(flat.positions[v as usize].as_dvec3())
                .as_vec3();
            let n = normal_from_flat
                .transform_vector3(flat.normals[v as usize].as_dvec3())
                .as_vec3();
            let mut vertex = vec![0xAB_u8; layout.stride_bytes as usize];
            put(&mut vertex, layout.position_offset_bytes, p, encoding);
            if let Some((_, offset)) = layout.normal {
                put(&mut vertex, offset, n, Encoding::F32);
            }
            vertex_bytes.extend_from_slice(&vertex);
        }
        draws.push(MeshDraw {
            first_index,
            index_count: (indices.len() as u32) - first_index,
            vertex_offset: vertex_base as i32,
            placement,
        });
        vertex_base += local.len();
    }
    let index_bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    (vertex_bytes, index_bytes, draws)
}

fn external(gpu: &Gpu, owner: &Buffer, usage: vk::BufferUsageFlags) -> Buffer {
    // SAFETY: `owner` is a live buffer of this device with that size and usage; the
    // `EngineMesh` keeps it alive as long as the wrapper, and the indices written above name
    // vertices of their own mesh's range of the vertex buffer.
    unsafe { Buffer::from_external(gpu, owner.handle(), owner.size_bytes(), usage) }.expect("wrap")
}

fn put(vertex: &mut [u8], offset: u32, v: Vec3, encoding: Encoding) {
    let at = offset as usize;
    match encoding {
        Encoding::F32 => {
            for (i, c) in v.to_array().iter().enumerate() {
                vertex[at + 4 * i..at + 4 * i + 4].copy_from_slice(&c.to_le_bytes());
            }
        }
        Encoding::F16 => {
            for (i, c) in v.to_array().into_iter().chain([1.0]).enumerate() {
                let h = f16_exact(c).unwrap_or_else(|| panic!("{c} is not exact in f16"));
                vertex[at + 2 * i..at + 2 * i + 2].copy_from_slice(&h.to_le_bytes());
            }
        }
    }
}

/// f32 -> IEEE binary16 for values binary16 holds exactly (normal numbers and zero), else None.
fn f16_exact(x: f32) -> Option<u16> {
    if x == 0.0 {
        return Some(if x.is_sign_negative() { 0x8000 } else { 0 });
    }
    let bits = x.to_bits();
    let sign = ((bits >> 16) & 0x8000) as u16;
    let exp = ((bits >> 23) & 0xff) as i32 - 127 + 15;
    let mant = bits & 0x7f_ffff;
    if !(1..=30).contains(&exp) || mant & 0x1fff != 0 {
        return None;
    }
    let h = sign | ((exp as u16) << 10) | ((mant >> 13) as u16);
    (layered_ao::peel::half_to_f32(h) == x).then_some(h)
}

/// Runs `body` on a validated context and fails on any validation message or allocation left
/// when `body` has dropped everything it made.
fn validated(body: impl FnOnce(&Gpu)) {
    let v = Validated::new();
    body(&v.gpu);
    v.finish();
}

/// A pipeline over geometry in `layout`, the default peel (up to four layers, normals), the
/// crate's own output.
fn peel_desc(layout: VertexLayout, ao: AoSettings, frames_in_flight: u32) -> PipelineDesc {
    PipelineDesc {
        input: InputDesc::Peel {
            peel: PeelSettings::default(),
            layout,
        },
        frames_in_flight,
        ..PipelineDesc::for_mesh(W, H, ao, PeelSettings::default().max_layers)
    }
}

/// ssao-normal medium: reads normals, so every peel here stores them.
fn ssao_normal(radius: f32) -> AoSettings {
    AoSettings::new(AoMethod::SsaoNormal, Preset::Medium, radius)
}

/// Records one frame of `p` over `geometry` in a submission of its own and waits, without
/// reading anything back in between (as an engine's frame).
fn record_frame(
    gpu: &Gpu,
    p: &mut AoPipeline,
    geometry: &PeelGeometry<'_>,
    camera: &Camera,
) -> Result<RecordedFrame, PipelineError> {
    gpu.submit_with(|rec| p.record_with(rec, &FrameInputs::new(camera, Source::Geometry(*geometry))))
}

/// As [`record_frame`], for a frame that must be refused: its error, and that it recorded no
/// command.
fn refused(gpu: &Gpu, p: &mut AoPipeline, inputs: &FrameInputs<'_>) -> PipelineError {
    let (result, dispatches) = gpu
        .submit_once(|rec| Ok((p.record_with(rec, inputs), rec.dispatches_recorded())))
        .expect("submission");
    assert_eq!(dispatches, 0, "a refused frame recorded work");
    result.err().unwrap_or_else(|| panic!("accepted"))
}

fn layers(gpu: &Gpu, g: &GBufferView<'_>, n: u32) -> Vec<LayerData> {
    (0..n)
        .map(|k| g.read_layer(gpu, k).expect("read layer"))
        .collect()
}

/// Bitwise equality of two layers (depth bits, so -0/+0 and NaN would count as different).
fn assert_same_layer(a: &LayerData, b: &LayerData, what: &str) {
    let bits = |d: &[f32]| d.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let differ = bits(&a.depth)
        .iter()
        .zip(bits(&b.depth))
        .filter(|(x, y)| **x != *y)
        .count();
    assert_eq!(differ, 0, "{what}: {differ} depth texels differ");
    assert_eq!(a.front_facing, b.front_facing, "{what}: facing");
    assert_eq!(a.normal, b.normal, "{what}: normals");
}

/// The same depth and facing, normals within `tolerance` (the peel's own face normals or
/// cofactor matrix against the crate's vertex normals).
fn assert_close_layer(a: &LayerData, b: &LayerData, tolerance: f32, what: &str) {
    assert_eq!(a.depth, b.depth, "{what}: depth");
    assert_eq!(a.front_facing, b.front_facing, "{what}: facing");
    let worst = a
        .normal
        .iter()
        .zip(&b.normal)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0f32, f32::max);
    println!("{what}: max |dn| {worst:.2e}");
    assert!(worst < tolerance, "{what}: normal off by {worst}");
}

/// The crate's own host-driven peel of the same scene: the ground truth of the engine path.
fn crate_peel(gpu: &Gpu, flat: &FlatMesh, camera: &Camera, settings: &PeelSettings) -> LayeredGBuffer {
    let mesh = GpuMesh::upload(gpu, flat).expect("upload");
    let peeler = DepthPeeler::new(gpu).expect("peeler");
    peeler
        .peel(gpu, &mesh, camera, W, H, settings)
        .expect("crate peel")
}

/// The first frame of an engine pipeline over `engine`'s buffers (all layers recorded), its
/// layers against the crate's peel of `flat`.
fn assert_engine_layers(
    gpu: &Gpu,
    engine: &EngineMesh,
    flat: &FlatMesh,
    camera: &Camera,
    compare: impl Fn(&LayerData, &LayerData, &str),
) {
    let expected = crate_peel(gpu, flat, camera, &PeelSettings::default());
    let mut p = AoPipeline::new(gpu, &peel_desc(engine.layout, ssao_normal(0.5), 1)).expect("pipeline");
    record_frame(gpu, &mut p, &engine.geometry(), camera).expect("frame");
    let used = expected.layers_used();
    let got = layers(gpu, &p.gbuffer(), used);
    for (k, (a, b)) in got.iter().zip(layers(gpu, &expected.view(), used)).enumerate() {
        compare(a, &b, &format!("{:?} layer {k}", engine.layout.position_format));
    }
}

#[test]
fn engine_buffers_peel_exactly_like_the_crate_mesh() {
    validated(|gpu| {
        let settings = PeelSettings::default();
        for name in ["nested", "cornell"] {
            let scene = builtin(name).expect("builtin");
            let flat = scene.scene.flatten();
            let expected = crate_peel(gpu, &flat, &scene.camera, &settings);
            let engine = engine_mesh(gpu, &flat, ENGINE_LAYOUT, Encoding::F32);
            let mut p = AoPipeline::new(gpu, &peel_desc(ENGINE_LAYOUT, ssao_normal(scene.radius), 1))
                .expect("pipeline");
            let frame0 = record_frame(gpu, &mut p, &engine.geometry(), &scene.camera).expect("frame 0");
            assert_eq!(
                frame0.layers, settings.max_layers,
                "{name}: nothing known: all layers"
            );
            for (k, (a, b)) in layers(gpu, &p.gbuffer(), expected.layers_used())
                .iter()
                .zip(layers(gpu, &expected.view(), expected.layers_used()))
                .enumerate()
            {
                assert_same_layer(a, &b, &format!("{name} layer {k}"));
            }
            // Frame 1 reads frame 0's coverage: it must be the crate's, layer for layer (the crate
            // stops after its first empty layer; the record form recorded all four).
            record_frame(gpu, &mut p, &engine.geometry(), &scene.camera).expect("frame 1");
            let coverage = p.coverage_px().expect("frame 0 read back").to_vec();
            assert_eq!(
                &coverage[..expected.coverage_px.len()],
                &expected.coverage_px[..],
                "{name}: coverage"
            );
            assert!(coverage[expected.coverage_px.len()..].iter().all(|&c| c == 0));
            println!("{name}: layers {}, coverage {coverage:?}", expected.layers_used());
        }
    });
}

#[test]
fn multi_layer_ao_from_engine_buffers_equals_the_crate_path() {
    validated(|gpu| {
        let scene = builtin("cornell").expect("builtin");
        let flat = scene.scene.flatten();
        let settings = PeelSettings::default();
        assert_eq!(settings.max_layers, 4);
        let expected = crate_peel(gpu, &flat, &scene.camera, &settings);
        let engine = engine_mesh(gpu, &flat, ENGINE_LAYOUT, Encoding::F32);
        let crate_mesh = Mesh::upload(gpu, &flat);
        let used = expected.layers_used();
        assert!(
            used > 1 && used < settings.max_layers,
            "cornell: a multi-layer scene with a probe"
        );
        let mut host = Frames::new();
        for method in AoMethod::ALL {
            let ao_settings = AoSettings::new(method, Preset::Medium, scene.radius);
            // The engine's buffers and the crate's mesh through the same pipeline: the same
            // layers (the test above), the same parameters and noise, the probe recorded by
            // both: the same f32 operations on the same inputs, so tolerance 0.
            let mut engine_path =
                AoPipeline::new(gpu, &peel_desc(ENGINE_LAYOUT, ao_settings, 1)).expect("pipeline");
            let mut crate_path =
                AoPipeline::new(gpu, &peel_desc(VertexLayout::CRATE, ao_settings, 1)).expect("pipeline");
            let mut frames = Vec::new();
            for _ in 0..2 {
                let recorded =
                    record_frame(gpu, &mut engine_path, &engine.geometry(), &scene.camera).expect("frame");
                assert!(recorded.layers > used, "the probe layer is recorded");
                crate_path
                    .render(&crate_mesh.frame(&scene.camera))
                    .expect("frame");
                frames.push(recorded.layers);
            }
            let b = read_ao(gpu, &engine_path);
            assert_eq!(
                b,
                read_ao(gpu, &crate_path),
                "{method:?}: engine buffers vs crate mesh"
            );
            let occluded = b.iter().filter(|&&x| x < 0.9).count();
            assert!(
                occluded > 0,
                "{method:?}: the scene is occluded somewhere (non-trivial test)"
            );
            // The engine's layers limited to those the crate's peel found, as a caller's
            // G-buffer: bit-identical layers, so the host peel's AO to the bit.
            let g = engine_path.gbuffer();
            let limited = GBufferView {
                layers: g.layers[..used as usize].to_vec(),
                ..g.clone()
            };
            let a = host.layers_ao(gpu, &expected.view(), &scene.camera, &ao_settings);
            let limited_ao = Frames::new().layers_ao(gpu, &limited, &scene.camera, &ao_settings);
            assert_eq!(
                a, limited_ao,
                "{method:?}: the engine's layers limited to the crate's"
            );
            // With the recorded (empty) probe layer the kernels learn that a last surface has
            // nothing behind it (an open surface, not one of unknown thickness): that changes
            // hbao and gtao (measured: 29 px, max 0.12), and is reported; ssao and ssao-normal
            // treat an empty next layer exactly as no next layer.
            let max = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            let differ = a.iter().zip(&b).filter(|(x, y)| x != y).count();
            let mean = a.iter().sum::<f32>() / a.len() as f32;
            println!(
                "{method:?}: layers recorded {frames:?}; with the probe vs the crate's {used} layers: \
                 max |dAO| {max}, {differ} px differ, mean AO {mean:.4}"
            );
            if matches!(method, AoMethod::Ssao | AoMethod::SsaoNormal) {
                assert_eq!(max, 0.0, "{method:?}");
            }
        }
    });
}

#[test]
fn half_float_positions_and_face_normals() {
    validated(|gpu| {
        let scene = builtin("nested").expect("builtin");
        let flat = scene.scene.flatten();
        // nested's corners are multiples of 0.5 below 2: exact in f16, so the G-buffer is too.
        let half = VertexLayout {
            position_format: vk::Format::R16G16B16A16_SFLOAT,
            stride_bytes: 24,
            position_offset_bytes: 0,
            normal: Some((vk::Format::R32G32B32_SFLOAT, 8)),
        };
        let engine = engine_mesh(gpu, &flat, half, Encoding::F16);
        assert_engine_layers(gpu, &engine, &flat, &scene.camera, assert_same_layer);
        // No engine normals: the peel stores the face normal. nested's vertex normals are its face
        // normals, so only the derivative-based face normal's rounding and the RG16F encoding
        // separate the two: 2e-3, the normal tolerance of tests/peeling.rs.
        let no_normals = VertexLayout {
            normal: None,
            ..ENGINE_LAYOUT
        };
        let engine = engine_mesh(gpu, &flat, no_normals, Encoding::F32);
        assert_engine_layers(gpu, &engine, &flat, &scene.camera, |a, b, what| {
            assert_close_layer(a, b, 2e-3, &format!("face normals, {what}"))
        });
    });
}

#[test]
fn layers_grow_by_the_probe_and_shrink_at_once() {
    validated(|gpu| {
        let plane = builtin("plane").expect("builtin");
        let nested = builtin("nested").expect("builtin");
        let (plane_flat, nested_flat) = (plane.scene.flatten(), nested.scene.flatten());
        let settings = PeelSettings::default();
        let plane_mesh = engine_mesh(gpu, &plane_flat, ENGINE_LAYOUT, Encoding::F32);
        let nested_mesh = engine_mesh(gpu, &nested_flat, ENGINE_LAYOUT, Encoding::F32);
        // nested has 6 layers through the middle (4 kept of K = 4), plane 1.
        let plane_layers = crate_peel(gpu, &plane_flat, &plane.camera, &settings).layers_used();
        let nested_layers = crate_peel(gpu, &nested_flat, &nested.camera, &settings).layers_used();
        assert_eq!((plane_layers, nested_layers), (1, 4));
        let scenes = [(&plane_mesh, &plane.camera), (&nested_mesh, &nested.camera)];
        // Scene per frame, and the layers each frame must record with one and with two frames in
        // flight: the rule sees the coverage of the frame `frames_in_flight` back.
        let schedule = [0, 0, 1, 1, 1, 1, 1, 0, 0, 0];
        let expected = [
            (1, vec![4, 2, 2, 3, 4, 4, 4, 4, 2, 2]),
            (2, vec![4, 4, 2, 2, 3, 3, 4, 4, 4, 2]),
        ];
        for (frames_in_flight, want) in expected {
            let desc = peel_desc(ENGINE_LAYOUT, ssao_normal(0.5), frames_in_flight);
            let mut p = AoPipeline::new(gpu, &desc).expect("pipeline");
            let mut got = Vec::new();
            for &s in &schedule {
                let (mesh, camera) = scenes[s];
                let r = record_frame(gpu, &mut p, &mesh.geometry(), camera).expect("frame");
                got.push(r.layers);
                // The G-buffer holds exactly this frame's layers: no pass can read a stale one.
                assert_eq!(p.gbuffer().layers.len() as u32, r.layers);
            }
            println!("{frames_in_flight} in flight: {got:?}");
            assert_eq!(got, want, "{frames_in_flight} frame(s) in flight");
        }
    });
}

#[test]
fn misuse_is_a_typed_error() {
    validated(|gpu| {
        let scene = builtin("cornell").expect("builtin");
        let flat = scene.scene.flatten();
        let engine = engine_mesh(gpu, &flat, ENGINE_LAYOUT, Encoding::F32);
        let owner = &engine._vertex_memory;

        // Wrapping: neither vertex nor index usage, a null handle, size 0.
        // SAFETY (all three): refused before the handle is used.
        let wrap = |raw, size, usage| unsafe { Buffer::from_external(gpu, raw, size, usage) };
        for (raw, size, usage) in [
            (
                owner.handle(),
                owner.size_bytes(),
                vk::BufferUsageFlags::STORAGE_BUFFER,
            ),
            (vk::Buffer::null(), 64, vk::BufferUsageFlags::VERTEX_BUFFER),
            (owner.handle(), 0, vk::BufferUsageFlags::VERTEX_BUFFER),
        ] {
            assert!(matches!(wrap(raw, size, usage), Err(VkError::InvalidArgument(_))));
        }

        let settings = PeelSettings::default();
        let mut p =
            AoPipeline::new(gpu, &peel_desc(ENGINE_LAYOUT, ssao_normal(scene.radius), 1)).expect("pipeline");
        let mut refuse = |geometry: PeelGeometry<'_>| {
            refused(
                gpu,
                &mut p,
                &FrameInputs::new(&scene.camera, Source::Geometry(geometry)),
            )
        };
        let input = |e: PipelineError| match e {
            PipelineError::Peel(PeelError::Input(i)) => i,
            e => panic!("not an input error: {e}"),
        };
        // The vertex buffer wrapped as an index buffer only, in the vertex role.
        let as_index = external(gpu, owner, vk::BufferUsageFlags::INDEX_BUFFER);
        let g = PeelGeometry {
            vertices: &as_index,
            ..engine.geometry()
        };
        assert!(matches!(
            input(refuse(g)),
            InputError::BufferUsage { role: "vertex", .. }
        ));
        // An index count past the end of the index buffer (by one triangle).
        let capacity = engine.indices.size_bytes() / 2;
        let mut draws = engine.draws.clone();
        draws[1].index_count += 3;
        let g = PeelGeometry {
            draws: &draws,
            ..engine.geometry()
        };
        match input(refuse(g)) {
            InputError::IndexRange {
                draw: 1, capacity: c, ..
            } => assert_eq!(c, capacity),
            e => panic!("{e}"),
        }
        // Not a triangle list; a vertex offset past the vertex buffer; a NaN transform.
        let mut draws = engine.draws.clone();
        draws[0].index_count -= 1;
        let g = PeelGeometry {
            draws: &draws,
            ..engine.geometry()
        };
        assert!(matches!(input(refuse(g)), InputError::NotTriangles { .. }));
        let mut draws = engine.draws.clone();
        draws[1].vertex_offset = 1 << 20;
        let g = PeelGeometry {
            draws: &draws,
            ..engine.geometry()
        };
        assert!(matches!(input(refuse(g)), InputError::VertexOffset { .. }));
        let mut draws = engine.draws.clone();
        draws[0].placement = Placement::ViewFromModel(DMat4::from_diagonal(glam::DVec4::splat(f64::NAN)));
        let g = PeelGeometry {
            draws: &draws,
            ..engine.geometry()
        };
        assert!(matches!(
            input(refuse(g)),
            InputError::NonFinitePlacement { draw: 0 }
        ));
        // 8-bit indices; geometry of another layout than the pipeline was made for.
        let g = PeelGeometry {
            index_type: vk::IndexType::UINT8_EXT,
            ..engine.geometry()
        };
        assert!(matches!(input(refuse(g)), InputError::UnsupportedIndexType(_)));
        let g = PeelGeometry {
            layout: VertexLayout::CRATE,
            ..engine.geometry()
        };
        let e = refuse(g);
        assert!(matches!(e, PipelineError::InvalidInput(_)), "{e}");
        // Formats the peel does not read, and attributes outside the vertex or misaligned: the
        // peeler and a pipeline made for them refuse them alike.
        let bad_layouts = [
            VertexLayout {
                position_format: vk::Format::R8G8B8A8_UNORM,
                ..ENGINE_LAYOUT
            },
            VertexLayout {
                normal: Some((vk::Format::R64G64B64_SFLOAT, 8)),
                ..ENGINE_LAYOUT
            },
            VertexLayout {
                position_offset_bytes: 24,
                ..ENGINE_LAYOUT
            },
            VertexLayout {
                position_offset_bytes: 6,
                ..ENGINE_LAYOUT
            },
        ];
        for (i, layout) in bad_layouts.iter().enumerate() {
            let by_pipeline = AoPipeline::new(gpu, &peel_desc(*layout, ssao_normal(0.5), 1)).err();
            let by_pipeline = match by_pipeline {
                Some(PipelineError::Peel(e)) => Err(e),
                Some(e) => panic!("layout {i}: {e}"),
                None => Ok(()),
            };
            for result in [DepthPeeler::for_layout(gpu, layout).map(|_| ()), by_pipeline] {
                match result {
                    Err(PeelError::Input(InputError::UnsupportedFormat { .. })) if i < 2 => {}
                    Err(PeelError::Input(InputError::Layout(_))) if i >= 2 => {}
                    Err(e) => panic!("layout {i}: {e}"),
                    Ok(_) => panic!("layout {i} accepted"),
                }
            }
        }
        // Refusals recorded nothing: the pipeline still records its first frame with all layers,
        // and the engine's buffers still work after a wrapper of them was dropped.
        drop(as_index);
        let r = record_frame(gpu, &mut p, &engine.geometry(), &scene.camera).expect("frame");
        assert_eq!((r.frame, r.layers), (0, settings.max_layers));
    });
}

#[test]
fn non_uniform_scale_takes_normals_through_the_inverse_transpose() {
    validated(|gpu| {
        // Smooth normals at every angle: a transform that treats normals like positions shows.
        let scene = builtin("spheres").expect("builtin");
        let flat = scene.scene.flatten();
        // Scales by powers of two: the model-space positions (world / scale), the composed
        // model-view matrix (view columns times the scale) and every product in the vertex
        // shader are exact, so depth and facing stay bit-exact, as with the half-turns.
        let scales = [DVec3::new(2.0, 0.5, 1.0), DVec3::new(0.5, 1.0, 4.0)];
        let split = scales.map(|d| {
            let world_from_model = DMat4::from_diagonal(d.extend(1.0));
            (
                world_from_model.inverse(),
                Placement::WorldFromModel(world_from_model),
            )
        });
        let engine = placed_engine_mesh(gpu, &flat, ENGINE_LAYOUT, Encoding::F32, split);
        // The cofactor matrix is built from cross products in f32 (~1e-6 relative) and the
        // stored normal is RG16F-encoded (~1e-3): the tolerance of tests/peeling.rs.
        assert_engine_layers(gpu, &engine, &flat, &scene.camera, |a, b, what| {
            assert_close_layer(a, b, 2e-3, &format!("scaled normals, {what}"))
        });
        // The control: the model-space normals taken through the model matrix itself (as a
        // position would be) miss the world normals by far more than the tolerance.
        let plain_error = flat
            .normals
            .iter()
            .map(|n| {
                let s = scales[0].as_vec3();
                ((s * (s * *n)).normalize() - *n).length()
            })
            .fold(0.0f32, f32::max);
        assert!(plain_error > 0.3, "{plain_error}");
    });
}

#[test]
fn far_from_the_origin_the_model_view_is_composed_in_f64() {
    validated(|gpu| {
        let scene = builtin("nested").expect("builtin");
        let flat = scene.scene.flatten();
        let settings = PeelSettings::default();
        let expected = crate_peel(gpu, &flat, &scene.camera, &settings);
        // The same scene and camera moved 1e7 from the origin, where f32 steps are 1 unit: the
        // engine keeps the model in model coordinates (the small ones) and its view matrix in
        // f64. In f64, view_from_world * world_from_model is the near-origin view matrix within
        // ~1e7 * 2^-52 = 2e-9, and each of its entries is an f32 value, which rounding to f32
        // returns exactly when off by less than half its ulp (> 1e-8 for every nonzero entry
        // here): the f32 matrix the GPU gets is the crate's, and the G-buffer is bit-exact.
        let offset = DVec3::new(1.0e7, -2.5e6, 3.0e6);
        let view_from_world_far = scene.camera.view_from_world.as_dmat4() * DMat4::from_translation(-offset);
        let world_from_model = DMat4::from_translation(offset);
        let view_from_model = view_from_world_far * world_from_model;
        let split = [(DMat4::IDENTITY, Placement::ViewFromModel(view_from_model)); 2];
        let engine = placed_engine_mesh(gpu, &flat, ENGINE_LAYOUT, Encoding::F32, split);
        let mut p =
            AoPipeline::new(gpu, &peel_desc(ENGINE_LAYOUT, ssao_normal(scene.radius), 1)).expect("pipeline");
        // The camera's own (f32) view matrix is not used by a ViewFromModel draw: only its
        // projection is.
        let far_camera = Camera {
            view_from_world: view_from_world_far.as_mat4(),
            ..scene.camera
        };
        record_frame(gpu, &mut p, &engine.geometry(), &far_camera).expect("frame");
        let want = layers(gpu, &expected.view(), expected.layers_used());
        let got = layers(gpu, &p.gbuffer(), expected.layers_used());
        for (k, (a, b)) in got.iter().zip(&want).enumerate() {
            assert_same_layer(a, b, &format!("far layer {k}"));
        }
        // The control: composing with the f32 view matrix far from the origin (what a
        // WorldFromModel draw does with that camera) rounds the translation to whole units and
        // moves the surfaces visibly.
        let naive = [(DMat4::IDENTITY, Placement::WorldFromModel(world_from_model)); 2];
        let engine = placed_engine_mesh(gpu, &flat, ENGINE_LAYOUT, Encoding::F32, naive);
        record_frame(gpu, &mut p, &engine.geometry(), &far_camera).expect("frame");
        let naive0 = p.gbuffer().read_layer(gpu, 0).expect("read");
        let off = naive0
            .depth
            .iter()
            .zip(&want[0].depth)
            .filter(|(a, b)| b.is_finite() && (!a.is_finite() || (*a - *b).abs() > 0.01 * *b))
            .count();
        let covered = want[0].depth.iter().filter(|d| d.is_finite()).count();
        println!("f32 composition at 1e7: {off} of {covered} covered px off by > 1%");
        assert!(off * 10 > covered, "{off} of {covered}");
    });
}

/// Vertex and index buffers the engine made, wrapped for the crate.
struct EngineBuffers {
    vertices: Buffer,
    indices: Buffer,
    draws: Vec<MeshDraw>,
}

impl EngineBuffers {
    fn new(engine: &mut Engine, gpu: &Gpu, flat: &FlatMesh) -> Self {
        let turns = [0, 1].map(|axis| (half_turn(axis), Placement::WorldFromModel(half_turn(axis))));
        let (v, i, draws) = engine_data(flat, ENGINE_LAYOUT, Encoding::F32, turns);
        let wrap = |raw, size: usize, usage| {
            // SAFETY: the engine made `raw` on the device the context wraps, with this size and
            // usage, and destroys it only after the context is gone; the indices name vertices
            // of their own mesh's range.
            unsafe { Buffer::from_external(gpu, raw, size as u64, usage) }.expect("wrap")
        };
        let usage = vk::BufferUsageFlags::VERTEX_BUFFER;
        let vertices = wrap(engine.buffer(&v, usage), v.len(), usage);
        let usage = vk::BufferUsageFlags::INDEX_BUFFER;
        let indices = wrap(engine.buffer(&i, usage), i.len(), usage);
        Self {
            vertices,
            indices,
            draws,
        }
    }

    fn geometry(&self) -> PeelGeometry<'_> {
        PeelGeometry {
            vertices: &self.vertices,
            layout: ENGINE_LAYOUT,
            indices: &self.indices,
            index_type: vk::IndexType::UINT16,
            draws: &self.draws,
        }
    }
}

/// The crate path's AO of `flat` (the host-driven peel's layers, three on cornell, through a
/// pipeline as a caller's G-buffer), for an engine path whose last frame saw the same view.
fn host_peel_ao(gpu: &Gpu, flat: &FlatMesh, camera: &Camera, settings: &AoSettings) -> Vec<f32> {
    let g = crate_peel(gpu, flat, camera, &PeelSettings::default());
    assert_eq!(g.layers_used(), 3);
    Frames::new().layers_ao(gpu, &g.view(), camera, settings)
}

#[test]
fn an_engine_records_peel_and_ao_with_two_frames_in_flight() {
    const FRAMES_IN_FLIGHT: usize = 2;
    let mut engine = Engine::new(FRAMES_IN_FLIGHT);
    let monitor = engine.validation.as_ref().expect("validation").monitor().clone();
    {
        // SAFETY: the context and everything made with it are dropped at the end of this block,
        // before the engine; the queue is used from this thread only.
        let gpu = unsafe { engine.context() };
        let gpu = &gpu;
        let plane = builtin("plane").expect("plane");
        let cornell = builtin("cornell").expect("cornell");
        let plane_buffers = EngineBuffers::new(&mut engine, gpu, &plane.scene.flatten());
        let cornell_flat = cornell.scene.flatten();
        let cornell_buffers = EngineBuffers::new(&mut engine, gpu, &cornell_flat);
        let scenes = [
            (&plane_buffers, &plane.camera),
            (&cornell_buffers, &cornell.camera),
        ];
        let ao_settings = ssao_normal(cornell.radius);
        let mut p = AoPipeline::new(
            gpu,
            &peel_desc(ENGINE_LAYOUT, ao_settings, FRAMES_IN_FLIGHT as u32),
        )
        .expect("pipeline");
        // Each frame is recorded while the one before may still execute: the rule sees the
        // coverage of the frame two back (as in `layers_grow_by_the_probe_and_shrink_at_once`),
        // and the barriers between frames come from the tracked state of the shared layers.
        let schedule = [0, 0, 1, 1, 1, 1, 1, 0, 0, 0, 1, 1, 1, 1, 1];
        let want = [4, 4, 2, 2, 3, 3, 4, 4, 4, 2, 2, 2, 3, 3, 4];
        let mut got = Vec::new();
        for (frame, &s) in schedule.iter().enumerate() {
            let (buffers, camera) = scenes[s];
            let cmd = engine.begin(frame % FRAMES_IN_FLIGHT);
            let inputs = FrameInputs::new(camera, Source::Geometry(buffers.geometry()));
            // SAFETY: `cmd` is the engine's, recording, outside rendering, on this thread; the
            // crate's resources outlive its execution (the idle wait below).
            let r = unsafe { p.record(cmd, &inputs) }.expect("frame");
            engine.submit(frame % FRAMES_IN_FLIGHT);
            got.push(r.layers);
        }
        engine.wait_idle();
        println!("layers recorded per frame: {got:?}");
        assert_eq!(got, want);
        // The last frame peeled cornell's three layers and an empty probe. Its AO must be the
        // crate path's (three layers) bit for bit: the layers are identical (see the tests
        // above), and this kernel treats an empty next layer exactly as no next layer (a
        // surface without a peeled exit gets the assumed thickness either way), so it runs
        // the same f32 operations on the same inputs.
        let a = host_peel_ao(gpu, &cornell_flat, &cornell.camera, &ao_settings);
        let b = read_ao(gpu, &p);
        assert_eq!(a, b, "AO of the last frame");
        assert!(a.iter().any(|&x| x < 0.9), "cornell is occluded somewhere");
        drop((p, plane_buffers, cornell_buffers));
        assert_eq!(gpu.live_allocations(), 0, "{:?}", gpu.live_allocation_list());
    }
    drop(engine);
    monitor.assert_clean();
}

/// An engine's output image of the context (the engine would wrap its own with
/// `Image::from_external`): sampled by the engine afterwards, read back by the test.
fn output_image(gpu: &Gpu, format: vk::Format, (w, h): (u32, u32), usage: vk::ImageUsageFlags) -> Image {
    Image::new(
        gpu,
        &ImageDesc::single_layer(format, w, h, usage),
        "engine output",
    )
    .expect("image")
}

const SAMPLED_NEXT: ExternalState = ExternalState::new(
    vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
    vk::PipelineStageFlags2::FRAGMENT_SHADER,
    vk::AccessFlags2::SHADER_SAMPLED_READ,
);

/// A frame of `geometry` into the engine's `output`.
fn into_output<'a>(
    camera: &'a Camera,
    geometry: PeelGeometry<'a>,
    output: EngineImage<'a>,
) -> FrameInputs<'a> {
    FrameInputs {
        output: Some(output),
        ..FrameInputs::new(camera, Source::Geometry(geometry))
    }
}

#[test]
fn a_pipeline_writes_multi_layer_ao_of_engine_buffers_into_the_engine_image() {
    validated(|gpu| {
        let scene = builtin("cornell").expect("builtin");
        let flat = scene.scene.flatten();
        let engine = engine_mesh(gpu, &flat, ENGINE_LAYOUT, Encoding::F32);
        // ssao-normal: an empty probe layer changes nothing for it (see the two-frames test),
        // so the pipeline's AO, which reads every recorded layer, must equal the crate path's.
        let ao_settings = ssao_normal(scene.radius);
        let desc = PipelineDesc {
            output: OutputDesc::Engine {
                format: vk::Format::R32_SFLOAT,
                mode: OutputMode::Store,
            },
            ..peel_desc(ENGINE_LAYOUT, ao_settings, 1)
        };
        let mut p = AoPipeline::new(gpu, &desc).expect("pipeline");
        let usage = vk::ImageUsageFlags::COLOR_ATTACHMENT
            | vk::ImageUsageFlags::SAMPLED
            | vk::ImageUsageFlags::TRANSFER_SRC;
        let image = |size| output_image(gpu, vk::Format::R32_SFLOAT, size, usage);
        let output = image((W, H));
        let frame = |output| {
            into_output(
                &scene.camera,
                engine.geometry(),
                EngineImage {
                    image: output,
                    before: ExternalState::UNDEFINED,
                    after: SAMPLED_NEXT,
                },
            )
        };
        let first = p.render(&frame(&output)).expect("frame 0");
        let second = p.render(&frame(&output)).expect("frame 1");
        assert_eq!((first.layers, second.layers), (4, 4), "3 layers + probe");
        let a = host_peel_ao(gpu, &flat, &scene.camera, &ao_settings);
        let b = gpu.read_image_f32(&output, 0).expect("read");
        // The output pass stores the AO texel of its own pixel in R32F: nothing is rounded.
        assert_eq!(a, b, "engine output");
        assert!(a.iter().any(|&x| x < 0.9));

        // Refusals, each before a command is recorded.
        let small = image((W / 2, H));
        assert!(matches!(
            refused(gpu, &mut p, &frame(&small)),
            PipelineError::SizeMismatch { image: "output", .. }
        ));
        let mut draws = engine.draws.clone();
        draws[0].first_index = u32::MAX - 2;
        let bad = FrameInputs {
            source: Source::Geometry(PeelGeometry {
                draws: &draws,
                ..engine.geometry()
            }),
            ..frame(&output)
        };
        assert!(matches!(
            refused(gpu, &mut p, &bad),
            PipelineError::Peel(PeelError::Input(InputError::IndexRange { .. }))
        ));
        let no_normals = PipelineDesc {
            input: InputDesc::Peel {
                peel: PeelSettings {
                    normals: false,
                    ..PeelSettings::default()
                },
                layout: ENGINE_LAYOUT,
            },
            ..desc
        };
        assert!(matches!(
            AoPipeline::new(gpu, &no_normals),
            Err(PipelineError::InvalidDesc(_))
        ));
        // Resize (odd size) and reconfigure, then a frame at the new size.
        p.resize(37, 23).expect("resize");
        p.set_ao(&AoSettings::new(AoMethod::Gtao, Preset::Low, scene.radius))
            .expect("reconfigure");
        let resized = image((37, 23));
        let r = p.render(&frame(&resized)).expect("resized frame");
        assert_eq!(r.frame, 0, "a new size starts a new frame sequence");
        let k = gpu.read_image_f32(&resized, 0).expect("read");
        assert!(k.iter().all(|x| (0.0..=1.0).contains(x)));
    });
}

#[test]
fn ten_resize_and_reconfigure_cycles_of_an_engine_peel_leak_nothing() {
    validated(|gpu| {
        let scene = builtin("cornell").expect("builtin");
        let engine = engine_mesh(gpu, &scene.scene.flatten(), ENGINE_LAYOUT, Encoding::F32);
        let mut settings = AoSettings::new(AoMethod::Gtao, Preset::Low, scene.radius);
        let desc = PipelineDesc {
            output: OutputDesc::Engine {
                format: vk::Format::R8_UNORM,
                mode: OutputMode::Store,
            },
            ..peel_desc(ENGINE_LAYOUT, settings, 2)
        };
        // Refused at creation, typed: an output format Store mode cannot write, and a frame
        // count outside 1..=8.
        let rgba = PipelineDesc {
            output: OutputDesc::Engine {
                format: vk::Format::R8G8B8A8_UNORM,
                mode: OutputMode::Store,
            },
            ..desc
        };
        let refusal = AoPipeline::new(gpu, &rgba).err();
        assert!(
            matches!(
                refusal,
                Some(PipelineError::Vk(VkError::UnsupportedFormat { .. }))
            ),
            "{refusal:?}"
        );
        for frames_in_flight in [0, 9] {
            let refusal = AoPipeline::new(
                gpu,
                &PipelineDesc {
                    frames_in_flight,
                    ..desc
                },
            )
            .err();
            assert!(
                matches!(refusal, Some(PipelineError::InvalidDesc(_))),
                "{refusal:?}"
            );
        }
        let mut p = AoPipeline::new(gpu, &desc).expect("pipeline");
        // Live allocations with the blur off and on (its scratch image is one more): each must
        // stay what it was the first time, whatever the size.
        let mut allocations_by_blur = [Some(gpu.live_allocations()), None];
        let (mut width, mut height) = (W, H);
        for cycle in 0..10u32 {
            if cycle.is_multiple_of(2) {
                // Odd sizes too: the kernels' workgroups do not divide them.
                (width, height) = (W - 11 * cycle, H + 5 * cycle);
                p.resize(width, height).expect("resize");
            } else {
                settings.method = AoMethod::ALL[(cycle as usize / 2) % AoMethod::ALL.len()];
                settings.blur = (cycle % 4 == 3).then(BlurSettings::default);
                p.set_ao(&settings).expect("reconfigure");
            }
            let usage = vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC;
            let output = output_image(gpu, vk::Format::R8_UNORM, (width, height), usage);
            let frame = into_output(
                &scene.camera,
                engine.geometry(),
                EngineImage {
                    image: &output,
                    before: ExternalState::UNDEFINED,
                    after: ExternalState::UNDEFINED,
                },
            );
            if cycle == 0 {
                // An after-layout the image's usage does not allow is refused up front.
                let unsampled = FrameInputs {
                    output: frame.output.map(|o| EngineImage {
                        after: SAMPLED_NEXT,
                        ..o
                    }),
                    ..frame
                };
                let refusal = refused(gpu, &mut p, &unsampled);
                assert!(
                    matches!(refusal, PipelineError::Vk(VkError::MissingUsage { .. })),
                    "{refusal:?}"
                );
            }
            // Two frames: what a reconfiguration retires (the blur scratch when the blur goes
            // off) is freed once the frames in flight have passed, i.e. after the first frame
            // of the cycle it is still live (measured: 17 allocations against 16 at cycle 5).
            for _ in 0..2 {
                p.render(&frame).expect("frame");
            }
            let bytes = gpu.read_image_layer(&output, 0).expect("read");
            assert_eq!(bytes.len() as u32, width * height);
            assert!(
                bytes.iter().any(|&b| b < 230),
                "cycle {cycle}: cornell shows occlusion"
            );
            drop(output);
            let live = gpu.live_allocations();
            let expected = allocations_by_blur[settings.blur.is_some() as usize].get_or_insert(live);
            assert_eq!(live, *expected, "cycle {cycle}: {:?}", gpu.live_allocation_list());
        }
        drop(p);
        drop(engine);
        // `validated` then checks that no allocation is live, and the validation layer reports
        // any Vulkan object still alive when the device is destroyed.
    });
}

#[test]
fn a_pipeline_records_into_an_engines_command_buffers_with_two_frames_in_flight() {
    const FRAMES_IN_FLIGHT: usize = 2;
    const FRAMES: usize = 6;
    let mut engine = Engine::new(FRAMES_IN_FLIGHT);
    let monitor = engine.validation.as_ref().expect("validation").monitor().clone();
    {
        // SAFETY: as in `an_engine_records_peel_and_ao_with_two_frames_in_flight`. The frames
        // are the engine's submissions; the context's queue serves only the readbacks after
        // the idle wait.
        let gpu = unsafe { engine.context() };
        let gpu = &gpu;
        let cornell = builtin("cornell").expect("cornell");
        let flat = cornell.scene.flatten();
        let buffers = EngineBuffers::new(&mut engine, gpu, &flat);
        let settings = ssao_normal(cornell.radius);
        let desc = PipelineDesc {
            output: OutputDesc::Engine {
                format: vk::Format::R16_SFLOAT,
                mode: OutputMode::Store,
            },
            ..peel_desc(ENGINE_LAYOUT, settings, FRAMES_IN_FLIGHT as u32)
        };
        let mut p = AoPipeline::new(gpu, &desc).expect("pipeline");
        // One output image, sampled by the engine's lighting after each frame.
        let usage = vk::ImageUsageFlags::COLOR_ATTACHMENT
            | vk::ImageUsageFlags::SAMPLED
            | vk::ImageUsageFlags::TRANSFER_SRC;
        let output = output_image(gpu, vk::Format::R16_SFLOAT, (W, H), usage);
        let mut layers = Vec::new();
        for frame in 0..FRAMES {
            let cmd = engine.begin(frame % FRAMES_IN_FLIGHT);
            let inputs = into_output(
                &cornell.camera,
                buffers.geometry(),
                EngineImage {
                    image: &output,
                    // The engine's last use of the image: nothing before the first frame, the
                    // previous frame's lighting after that.
                    before: if frame == 0 {
                        ExternalState::UNDEFINED
                    } else {
                        SAMPLED_NEXT
                    },
                    after: SAMPLED_NEXT,
                },
            );
            // SAFETY: `cmd` is the engine's, recording, outside rendering; the pipeline, the
            // buffers and the output outlive its execution (the idle wait below).
            let recorded = unsafe { p.record(cmd, &inputs) }.expect("frame");
            engine.submit(frame % FRAMES_IN_FLIGHT);
            layers.push(recorded.layers);
        }
        engine.wait_idle();
        // cornell has three layers: all four in the first two frames (nothing read back yet),
        // then three with coverage plus the probe.
        assert_eq!(layers, vec![4; FRAMES]);
        // ssao-normal treats an empty probe as no next layer (see the two-frames test above):
        // the same f32 operations on the same layers, so the same bits.
        let a = host_peel_ao(gpu, &flat, &cornell.camera, &settings);
        let b = read_ao(gpu, &p);
        assert_eq!(a, b, "the pipeline's AO");
        // The R16F attachment write rounds k_A in [0, 1] to a half float; the rounding mode is
        // the implementation's, so one half-float ulp at 1.0's binade below (2^-11) bounds it.
        let stored: Vec<f32> = gpu
            .read_image_layer(&output, 0)
            .expect("read")
            .chunks_exact(2)
            .map(|c| half_to_f32(u16::from_le_bytes([c[0], c[1]])))
            .collect();
        let worst = a
            .iter()
            .zip(&stored)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max);
        assert!(worst <= 2f32.powi(-11), "R16F output differs by {worst}");
        assert!(a.iter().any(|&x| x < 0.9), "cornell is occluded somewhere");
        drop((output, p, buffers));
        assert_eq!(gpu.live_allocations(), 0, "{:?}", gpu.live_allocation_list());
    }
    drop(engine);
    monitor.assert_clean();
}
