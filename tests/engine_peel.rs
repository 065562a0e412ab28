//! The depth peel over an engine's own vertex and index buffers (issue 10, second input path),
//! recorded with no host round trip into persistent targets. Validated on lavapipe
//! (synchronization validation on); any message or a live allocation at the end fails a test.
//!
//! The engine's buffers are laid out unlike the crate's (32-byte vertices, position at byte 8,
//! normal at byte 20, 8 bytes of unrelated data first, UINT16 indices), a built-in scene is
//! split into two meshes drawn with two different transforms, and the result must equal the
//! crate's own peel of the same scene. Most tests wrap buffers of the crate's own context; the
//! last one is an engine written with plain ash (its own instance, device, memory, command
//! buffers and fences) that records the peel and AO into its command buffers with two frames
//! in flight.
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

use common::Validated;
use glam::{DMat4, DVec3, Vec3};
use layered_ao::ao::{AoMethod, AoPass, AoSettings, AoTargets, Preset};
use layered_ao::camera::Camera;
use layered_ao::peel::{
    DepthPeeler, GpuMesh, InputError, LayerData, LayeredGBuffer, MeshDraw, PeelError, PeelGeometry,
    PeelSettings, PeelTargets, Placement, RecordedPeel, VertexLayout,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::scene::FlatMesh;
use layered_ao::vk::ash::vk;
use layered_ao::vk::{Buffer, Gpu, VkError};

/// Big enough that every face of the scenes covers many pixels, small enough for lavapipe.
const W: u32 = 96;
const H: u32 = 72;

/// The engine's vertex layout: 8 bytes of something else (a texture coordinate, say), the
/// position, the normal.
const ENGINE_LAYOUT: VertexLayout = VertexLayout {
    position_format: vk::Format::R32G32B32_SFLOAT,
    stride_bytes: 32,
    position_offset_bytes: 8,
    normal: Some((vk::Format::R32G32B32_SFLOAT, 20)),
};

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

/// Records one frame of the engine path in a submission of its own and waits.
fn record_frame(
    gpu: &Gpu,
    peeler: &DepthPeeler,
    geometry: &PeelGeometry<'_>,
    camera: &Camera,
    targets: &mut PeelTargets,
    ao: Option<(&AoPass, &AoSettings, &AoTargets, u32)>,
) -> Result<RecordedPeel, PeelError> {
    let mut result = None;
    gpu.submit_once(|rec| {
        let recorded = match peeler.record(rec, gpu, geometry, camera, targets) {
            Err(PeelError::Vk(e)) => return Err(e),
            other => other,
        };
        // The kernels read at most `max_layers` of the layers this frame recorded.
        if let (Ok(r), Some((pass, settings, ao_targets, max_layers))) = (&recorded, ao) {
            let layers = r.layers_recorded.min(max_layers);
            pass.record(rec, targets.gbuffer(), camera, settings, layers, ao_targets)
                .expect("AO records");
        }
        result = Some(recorded);
        Ok(())
    })?;
    result.expect("the closure ran")
}

fn layers(gpu: &Gpu, g: &LayeredGBuffer, n: u32) -> Vec<LayerData> {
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

/// The crate's own peel of the same scene: the ground truth of the engine path.
fn crate_peel(gpu: &Gpu, flat: &FlatMesh, camera: &Camera, settings: &PeelSettings) -> LayeredGBuffer {
    let mesh = GpuMesh::upload(gpu, flat).expect("upload");
    let peeler = DepthPeeler::new(gpu).expect("peeler");
    peeler
        .peel(gpu, &mesh, camera, W, H, settings)
        .expect("crate peel")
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
            let peeler = DepthPeeler::for_layout(gpu, &ENGINE_LAYOUT).expect("peeler");
            let mut targets = PeelTargets::new(gpu, W, H, &settings, 1).expect("targets");
            let frame0 = record_frame(
                gpu,
                &peeler,
                &engine.geometry(),
                &scene.camera,
                &mut targets,
                None,
            )
            .expect("frame 0");
            assert_eq!(
                frame0.layers_recorded, settings.max_layers,
                "{name}: nothing known: all layers"
            );
            for (k, (a, b)) in layers(gpu, targets.gbuffer(), expected.layers_used())
                .iter()
                .zip(layers(gpu, &expected, expected.layers_used()))
                .enumerate()
            {
                assert_same_layer(a, &b, &format!("{name} layer {k}"));
            }
            // Frame 1 reads frame 0's coverage: it must be the crate's, layer for layer (the crate
            // stops after its first empty layer; the record form recorded all four).
            record_frame(
                gpu,
                &peeler,
                &engine.geometry(),
                &scene.camera,
                &mut targets,
                None,
            )
            .expect("frame 1");
            let coverage = targets.coverage_px().expect("frame 0 read back").to_vec();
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
        let ao = AoPass::new(gpu).expect("AO pipelines");
        let engine = engine_mesh(gpu, &flat, ENGINE_LAYOUT, Encoding::F32);
        let peeler = DepthPeeler::for_layout(gpu, &ENGINE_LAYOUT).expect("peeler");
        let mut targets = PeelTargets::new(gpu, W, H, &settings, 1).expect("targets");
        let used = expected.layers_used();
        assert!(
            used > 1 && used < settings.max_layers,
            "cornell: a multi-layer scene with a probe"
        );
        for method in [
            AoMethod::Ssao,
            AoMethod::SsaoNormal,
            AoMethod::Hbao,
            AoMethod::Gtao,
        ] {
            let ao_settings = AoSettings::new(method, Preset::Medium, scene.radius);
            let ao_targets = AoTargets::new(gpu, W, H, ao_settings.blur.is_some()).expect("AO targets");
            let crate_ao = ao
                .run(gpu, &expected, &scene.camera, &ao_settings)
                .expect("crate AO");
            let a = gpu.read_image_f32(&crate_ao.image, 0).expect("read");
            let mean = a.iter().sum::<f32>() / a.len() as f32;
            let occluded = a.iter().filter(|&&x| x < 0.9).count();
            assert!(
                occluded > 0,
                "{method:?}: the scene is occluded somewhere (non-trivial test)"
            );
            // Limited to the crate's layers, the kernel reads bit-identical layers (the test
            // above), with the same parameters and noise: the same f32 operations on the same
            // inputs, so tolerance 0. With the recorded (empty) probe layer as well, the kernels
            // learn that a last surface has nothing behind it (an open surface, not one of unknown
            // thickness): that may change HBAO and GTAO, and is reported, not compared.
            for (max_layers, exact) in [(used, true), (settings.max_layers, false)] {
                let recorded = record_frame(
                    gpu,
                    &peeler,
                    &engine.geometry(),
                    &scene.camera,
                    &mut targets,
                    Some((&ao, &ao_settings, &ao_targets, max_layers)),
                )
                .expect("engine frame");
                assert!(recorded.layers_recorded > used, "the probe layer is recorded");
                let b = gpu.read_image_f32(&ao_targets.image, 0).expect("read");
                let max = a
                    .iter()
                    .zip(&b)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0f32, f32::max);
                let differ = a.iter().zip(&b).filter(|(x, y)| x != y).count();
                println!(
                "{method:?}: kernel reads {} layers: max |dAO| {max}, {differ} px differ, mean AO {mean:.4}",
                recorded.layers_recorded.min(max_layers)
            );
                if exact {
                    assert_eq!(max, 0.0, "{method:?}");
                }
            }
        }
    });
}

#[test]
fn half_float_positions_and_face_normals() {
    validated(|gpu| {
        let scene = builtin("nested").expect("builtin");
        let flat = scene.scene.flatten();
        let settings = PeelSettings::default();
        let expected = crate_peel(gpu, &flat, &scene.camera, &settings);
        let want = layers(gpu, &expected, expected.layers_used());

        // nested's corners are multiples of 0.5 below 2: exact in f16, so the G-buffer is too.
        let half = VertexLayout {
            position_format: vk::Format::R16G16B16A16_SFLOAT,
            stride_bytes: 24,
            position_offset_bytes: 0,
            normal: Some((vk::Format::R32G32B32_SFLOAT, 8)),
        };
        // No engine normals: the peel stores the face normal. nested's vertex normals are its face
        // normals, so only the derivative-based face normal's rounding and the RG16F encoding
        // separate the two: 2e-3, the normal tolerance of tests/peeling.rs.
        let no_normals = VertexLayout {
            normal: None,
            ..ENGINE_LAYOUT
        };
        for (layout, encoding, exact_normals) in
            [(half, Encoding::F16, true), (no_normals, Encoding::F32, false)]
        {
            let engine = engine_mesh(gpu, &flat, layout, encoding);
            let peeler = DepthPeeler::for_layout(gpu, &layout).expect("peeler");
            let mut targets = PeelTargets::new(gpu, W, H, &settings, 1).expect("targets");
            record_frame(
                gpu,
                &peeler,
                &engine.geometry(),
                &scene.camera,
                &mut targets,
                None,
            )
            .expect("frame");
            let got = layers(gpu, targets.gbuffer(), expected.layers_used());
            for (k, (a, b)) in got.iter().zip(&want).enumerate() {
                let what = format!("{:?} layer {k}", layout.position_format);
                if exact_normals {
                    assert_same_layer(a, b, &what);
                    continue;
                }
                assert_eq!(a.depth, b.depth, "{what}: depth");
                assert_eq!(a.front_facing, b.front_facing, "{what}: facing");
                let worst = a
                    .normal
                    .iter()
                    .zip(&b.normal)
                    .map(|(x, y)| (*x - *y).length())
                    .fold(0.0f32, f32::max);
                println!("face normals, layer {k}: max |dn| {worst:.2e}");
                assert!(worst < 2e-3, "{what}: face normal off by {worst}");
            }
        }
    });
}

#[test]
fn layers_grow_by_the_probe_and_shrink_at_once() {
    validated(|gpu| {
        let plane = builtin("plane").expect("builtin");
        let nested = builtin("nested").expect("builtin");
        let (plane_flat, nested_flat) = (plane.scene.flatten(), nested.scene.flatten());
        let settings = PeelSettings::default();
        let peeler = DepthPeeler::for_layout(gpu, &ENGINE_LAYOUT).expect("peeler");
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
            let mut targets = PeelTargets::new(gpu, W, H, &settings, frames_in_flight).expect("targets");
            let mut got = Vec::new();
            for &s in &schedule {
                let (mesh, camera) = scenes[s];
                let r =
                    record_frame(gpu, &peeler, &mesh.geometry(), camera, &mut targets, None).expect("frame");
                got.push(r.layers_recorded);
                // The G-buffer holds exactly this frame's layers: no pass can read a stale one.
                assert_eq!(targets.gbuffer().layers_used(), r.layers_recorded);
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

        let peeler = DepthPeeler::for_layout(gpu, &ENGINE_LAYOUT).expect("peeler");
        let settings = PeelSettings::default();
        let mut targets = PeelTargets::new(gpu, W, H, &settings, 1).expect("targets");
        let refuse = |geometry: &PeelGeometry<'_>, targets: &mut PeelTargets| {
            record_frame(gpu, &peeler, geometry, &scene.camera, targets, None)
                .err()
                .unwrap_or_else(|| panic!("accepted"))
        };
        // The vertex buffer wrapped as an index buffer only, in the vertex role.
        let as_index = external(gpu, owner, vk::BufferUsageFlags::INDEX_BUFFER);
        let g = PeelGeometry {
            vertices: &as_index,
            ..engine.geometry()
        };
        assert!(matches!(
            refuse(&g, &mut targets),
            PeelError::Input(InputError::BufferUsage { role: "vertex", .. })
        ));
        // An index count past the end of the index buffer (by one triangle).
        let capacity = engine.indices.size_bytes() / 2;
        let mut draws = engine.draws.clone();
        draws[1].index_count += 3;
        let g = PeelGeometry {
            draws: &draws,
            ..engine.geometry()
        };
        match refuse(&g, &mut targets) {
            PeelError::Input(InputError::IndexRange {
                draw: 1, capacity: c, ..
            }) => assert_eq!(c, capacity),
            e => panic!("{e}"),
        }
        // Not a triangle list; a vertex offset past the vertex buffer; a NaN transform.
        let mut draws = engine.draws.clone();
        draws[0].index_count -= 1;
        let g = PeelGeometry {
            draws: &draws,
            ..engine.geometry()
        };
        assert!(matches!(
            refuse(&g, &mut targets),
            PeelError::Input(InputError::NotTriangles { .. })
        ));
        let mut draws = engine.draws.clone();
        draws[1].vertex_offset = 1 << 20;
        let g = PeelGeometry {
            draws: &draws,
            ..engine.geometry()
        };
        assert!(matches!(
            refuse(&g, &mut targets),
            PeelError::Input(InputError::VertexOffset { .. })
        ));
        let mut draws = engine.draws.clone();
        draws[0].placement = Placement::ViewFromModel(DMat4::from_diagonal(glam::DVec4::splat(f64::NAN)));
        let g = PeelGeometry {
            draws: &draws,
            ..engine.geometry()
        };
        assert!(matches!(
            refuse(&g, &mut targets),
            PeelError::Input(InputError::NonFinitePlacement { draw: 0 })
        ));
        // 8-bit indices; geometry of another layout than the peeler's.
        let g = PeelGeometry {
            index_type: vk::IndexType::UINT8_EXT,
            ..engine.geometry()
        };
        assert!(matches!(
            refuse(&g, &mut targets),
            PeelError::Input(InputError::UnsupportedIndexType(_))
        ));
        let g = PeelGeometry {
            layout: VertexLayout::CRATE,
            ..engine.geometry()
        };
        assert!(matches!(
            refuse(&g, &mut targets),
            PeelError::Input(InputError::LayoutMismatch { .. })
        ));
        // Formats the peel does not read, and attributes outside the vertex or misaligned.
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
            match DepthPeeler::for_layout(gpu, layout) {
                Err(PeelError::Input(InputError::UnsupportedFormat { .. })) if i < 2 => {}
                Err(PeelError::Input(InputError::Layout(_))) if i >= 2 => {}
                Err(e) => panic!("layout {i}: {e}"),
                Ok(_) => panic!("layout {i} accepted"),
            }
        }
        // Refusals recorded nothing: the targets still record their first frame with all layers,
        // and the engine's buffers still work after a wrapper of them was dropped.
        drop(as_index);
        let r = record_frame(
            gpu,
            &peeler,
            &engine.geometry(),
            &scene.camera,
            &mut targets,
            None,
        )
        .expect("frame");
        assert_eq!((r.frame, r.layers_recorded), (0, settings.max_layers));
    });
}

#[test]
fn non_uniform_scale_takes_normals_through_the_inverse_transpose() {
    validated(|gpu| {
        // Smooth normals at every angle: a transform that treats normals like positions shows.
        let scene = builtin("spheres").expect("builtin");
        let flat = scene.scene.flatten();
        let settings = PeelSettings::default();
        let expected = crate_peel(gpu, &flat, &scene.camera, &settings);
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
        let peeler = DepthPeeler::for_layout(gpu, &ENGINE_LAYOUT).expect("peeler");
        let mut targets = PeelTargets::new(gpu, W, H, &settings, 1).expect("targets");
        record_frame(
            gpu,
            &peeler,
            &engine.geometry(),
            &scene.camera,
            &mut targets,
            None,
        )
        .expect("frame");
        let want = layers(gpu, &expected, expected.layers_used());
        let got = layers(gpu, targets.gbuffer(), expected.layers_used());
        for (k, (a, b)) in got.iter().zip(&want).enumerate() {
            assert_eq!(a.depth, b.depth, "layer {k}: depth");
            assert_eq!(a.front_facing, b.front_facing, "layer {k}: facing");
            // The cofactor matrix is built from cross products in f32 (~1e-6 relative) and
            // the stored normal is RG16F-encoded (~1e-3): the tolerance of tests/peeling.rs.
            let worst = a
                .normal
                .iter()
                .zip(&b.normal)
                .map(|(x, y)| (*x - *y).length())
                .fold(0.0f32, f32::max);
            println!("scaled normals, layer {k}: max |dn| {worst:.2e}");
            assert!(worst < 2e-3, "layer {k}: normal off by {worst}");
        }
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
        let peeler = DepthPeeler::for_layout(gpu, &ENGINE_LAYOUT).expect("peeler");
        let mut targets = PeelTargets::new(gpu, W, H, &settings, 1).expect("targets");
        // The camera's own (f32) view matrix is not used by a ViewFromModel draw: only its
        // projection is.
        let far_camera = Camera {
            view_from_world: view_from_world_far.as_mat4(),
            ..scene.camera
        };
        record_frame(gpu, &peeler, &engine.geometry(), &far_camera, &mut targets, None).expect("frame");
        let want = layers(gpu, &expected, expected.layers_used());
        let got = layers(gpu, targets.gbuffer(), expected.layers_used());
        for (k, (a, b)) in got.iter().zip(&want).enumerate() {
            assert_same_layer(a, b, &format!("far layer {k}"));
        }
        // The control: composing with the f32 view matrix far from the origin (what a
        // WorldFromModel draw does with that camera) rounds the translation to whole units and
        // moves the surfaces visibly.
        let naive = [(DMat4::IDENTITY, Placement::WorldFromModel(world_from_model)); 2];
        let engine = placed_engine_mesh(gpu, &flat, ENGINE_LAYOUT, Encoding::F32, naive);
        record_frame(gpu, &peeler, &engine.geometry(), &far_camera, &mut targets, None).expect("frame");
        let naive0 = targets.gbuffer().read_layer(gpu, 0).expect("read");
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

/// A minimal engine written with plain ash: its own instance (validation with synchronization
/// validation), device, queue, command buffers and fences, and buffers in memory it allocates
/// itself. The crate sees it only through `Gpu::from_external`, `Buffer::from_external` and
/// `Recorder::external`.
mod engine {
    use layered_ao::vk::ash::{self, vk};
    use layered_ao::vk::{
        attach_validation_monitor, enable_required_features, required_device_extensions, ValidationAttachment,
    };

    pub struct Engine {
        _entry: ash::Entry,
        pub instance: ash::Instance,
        pub physical: vk::PhysicalDevice,
        pub device: ash::Device,
        pub family: u32,
        pub queue: vk::Queue,
        pool: vk::CommandPool,
        pub frames: Vec<(vk::CommandBuffer, vk::Fence)>,
        memory: Vec<(vk::Buffer, vk::DeviceMemory)>,
        pub validation: Option<ValidationAttachment>,
    }

    impl Engine {
        pub fn new(frames_in_flight: usize) -> Engine {
            // SAFETY: loading the system's Vulkan loader; everything below follows the spec's
            // valid usage for instance, device and object creation, and `Drop` destroys in
            // reverse order after the device is idle.
            unsafe {
                let entry = ash::Entry::load().expect("Vulkan loader");
                let layers = [c"VK_LAYER_KHRONOS_validation".as_ptr()];
                let extensions = [
                    ash::ext::debug_utils::NAME.as_ptr(),
                    ash::ext::validation_features::NAME.as_ptr(),
                ];
                let enabled = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
                let mut features = vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled);
                let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_3);
                let info = vk::InstanceCreateInfo::default()
                    .application_info(&app)
                    .enabled_layer_names(&layers)
                    .enabled_extension_names(&extensions)
                    .push_next(&mut features);
                let instance = entry.create_instance(&info, None).expect("engine instance");
                let validation = Some(attach_validation_monitor(&entry, &instance).expect("messenger"));
                let physical = instance.enumerate_physical_devices().expect("devices")[0];
                let family = instance
                    .get_physical_device_queue_family_properties(physical)
                    .iter()
                    .position(|q| {
                        q.queue_flags
                            .contains(vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE)
                    })
                    .expect("a graphics+compute family") as u32;
                let api = instance
                    .get_physical_device_properties(physical)
                    .api_version
                    .min(vk::API_VERSION_1_3);
                assert!(
                    api >= vk::API_VERSION_1_3,
                    "the test engine is written for Vulkan 1.3"
                );
                let ext: Vec<_> = required_device_extensions(api)
                    .iter()
                    .map(|e| e.as_ptr())
                    .collect();
                let mut core = vk::PhysicalDeviceFeatures::default();
                let mut v12 = vk::PhysicalDeviceVulkan12Features::default();
                let mut v13 = vk::PhysicalDeviceVulkan13Features::default();
                enable_required_features(&mut core, &mut v12, &mut v13);
                let priorities = [1.0];
                let queues = [vk::DeviceQueueCreateInfo::default()
                    .queue_family_index(family)
                    .queue_priorities(&priorities)];
                let info = vk::DeviceCreateInfo::default()
                    .queue_create_infos(&queues)
                    .enabled_extension_names(&ext)
                    .enabled_features(&core)
                    .push_next(&mut v12)
                    .push_next(&mut v13);
                let device = instance
                    .create_device(physical, &info, None)
                    .expect("engine device");
                let queue = device.get_device_queue(family, 0);
                let pool = device
                    .create_command_pool(
                        &vk::CommandPoolCreateInfo::default()
                            .queue_family_index(family)
                            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER),
                        None,
                    )
                    .expect("pool");
                let cmds = device
                    .allocate_command_buffers(
                        &vk::CommandBufferAllocateInfo::default()
                            .command_pool(pool)
                            .command_buffer_count(frames_in_flight as u32),
                    )
                    .expect("command buffers");
                let frames = cmds
                    .into_iter()
                    .map(|c| {
                        let signalled = vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED);
                        (c, device.create_fence(&signalled, None).expect("fence"))
                    })
                    .collect();
                Engine {
                    _entry: entry,
                    instance,
                    physical,
                    device,
                    family,
                    queue,
                    pool,
                    frames,
                    memory: Vec::new(),
                    validation,
                }
            }
        }

        /// A host-visible buffer holding `data`, as an engine's upload heap would give it.
        pub fn buffer(&mut self, data: &[u8], usage: vk::BufferUsageFlags) -> vk::Buffer {
            // SAFETY: valid create infos; the memory type is host-visible and coherent, so the
            // mapped write is visible to the device at the next submission.
            unsafe {
                let d = &self.device;
                let buffer = d
                    .create_buffer(
                        &vk::BufferCreateInfo::default()
                            .size(data.len() as u64)
                            .usage(usage),
                        None,
                    )
                    .expect("buffer");
                let req = d.get_buffer_memory_requirements(buffer);
                let props = self.instance.get_physical_device_memory_properties(self.physical);
                let want = vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT;
                let index = (0..props.memory_type_count)
                    .find(|&i| {
                        req.memory_type_bits & (1 << i) != 0
                            && props.memory_types[i as usize].property_flags.contains(want)
                    })
                    .expect("a host-visible memory type");
                let memory = d
                    .allocate_memory(
                        &vk::MemoryAllocateInfo::default()
                            .allocation_size(req.size)
                            .memory_type_index(index),
                        None,
                    )
                    .expect("memory");
                d.bind_buffer_memory(buffer, memory, 0).expect("bind");
                let ptr = d
                    .map_memory(memory, 0, req.size, vk::MemoryMapFlags::empty())
                    .expect("map");
                std::ptr::copy_nonoverlapping(data.as_ptr(), ptr as *mut u8, data.len());
                d.unmap_memory(memory);
                self.memory.push((buffer, memory));
                buffer
            }
        }

        /// Waits for frame slot `i`'s previous submission and begins its command buffer.
        pub fn begin(&self, i: usize) -> vk::CommandBuffer {
            let (cmd, fence) = self.frames[i];
            // SAFETY: the fence and command buffer are this engine's; waiting on the fence
            // first means the command buffer is no longer pending when it is reset.
            unsafe {
                self.device
                    .wait_for_fences(&[fence], true, u64::MAX)
                    .expect("wait");
                self.device.reset_fences(&[fence]).expect("reset");
                self.device
                    .reset_command_buffer(cmd, vk::CommandBufferResetFlags::empty())
                    .expect("reset");
                self.device
                    .begin_command_buffer(cmd, &vk::CommandBufferBeginInfo::default())
                    .expect("begin");
            }
            cmd
        }

        /// Ends and submits frame slot `i`'s command buffer, without waiting.
        pub fn submit(&self, i: usize) {
            let (cmd, fence) = self.frames[i];
            // SAFETY: `cmd` is recording (begun in `begin`) and the queue is used from this
            // thread only.
            unsafe {
                self.device.end_command_buffer(cmd).expect("end");
                let cmds = [cmd];
                let submit = vk::SubmitInfo::default().command_buffers(&cmds);
                self.device
                    .queue_submit(self.queue, &[submit], fence)
                    .expect("submit");
            }
        }

        pub fn wait_idle(&self) {
            // SAFETY: no other thread uses the device.
            unsafe { self.device.device_wait_idle() }.expect("idle");
        }
    }

    impl Drop for Engine {
        fn drop(&mut self) {
            // SAFETY: the crate's context and objects were dropped by the test before the
            // engine; after the idle wait nothing is in use. The messenger goes after the
            // device (so leaks reported at device destruction are counted), before the instance.
            unsafe {
                let _ = self.device.device_wait_idle();
                for (b, m) in self.memory.drain(..) {
                    self.device.destroy_buffer(b, None);
                    self.device.free_memory(m, None);
                }
                for (_, f) in &self.frames {
                    self.device.destroy_fence(*f, None);
                }
                self.device.destroy_command_pool(self.pool, None);
                self.device.destroy_device(None);
                self.validation = None;
                self.instance.destroy_instance(None);
            }
        }
    }
}

/// Vertex and index buffers the engine made, wrapped for the crate.
struct EngineBuffers {
    vertices: Buffer,
    indices: Buffer,
    draws: Vec<MeshDraw>,
}

impl EngineBuffers {
    fn new(engine: &mut engine::Engine, gpu: &Gpu, flat: &FlatMesh) -> Self {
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

#[test]
fn an_engine_records_peel_and_ao_with_two_frames_in_flight() {
    const FRAMES_IN_FLIGHT: usize = 2;
    let mut engine = engine::Engine::new(FRAMES_IN_FLIGHT);
    let monitor = engine.validation.as_ref().expect("validation").monitor().clone();
    {
        // SAFETY: the engine's objects belong together, were made with the crate's required
        // extensions and features, and outlive the context (dropped at the end of this block,
        // after the idle wait); the queue is used from this thread only.
        let gpu = unsafe {
            Gpu::from_external(layered_ao::vk::ExternalDevice {
                instance: engine.instance.clone(),
                instance_api_version: vk::API_VERSION_1_3,
                physical: engine.physical,
                device: engine.device.clone(),
                queue_family: engine.family,
                queue: Some(engine.queue),
                allocator: None,
            })
        }
        .expect("context over the engine's device");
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
        let settings = PeelSettings::default();
        let peeler = DepthPeeler::for_layout(gpu, &ENGINE_LAYOUT).expect("peeler");
        let mut targets = PeelTargets::new(gpu, W, H, &settings, FRAMES_IN_FLIGHT as u32).expect("targets");
        let ao = AoPass::new(gpu).expect("AO");
        let ao_settings = AoSettings::new(AoMethod::SsaoNormal, Preset::Medium, cornell.radius);
        let ao_targets = AoTargets::new(gpu, W, H, ao_settings.blur.is_some()).expect("AO targets");
        // Each frame is recorded while the one before may still execute: the rule sees the
        // coverage of the frame two back (as in `layers_grow_by_the_probe_and_shrink_at_once`),
        // and the barriers between frames come from the tracked state of the shared layers.
        let schedule = [0, 0, 1, 1, 1, 1, 1, 0, 0, 0, 1, 1, 1, 1, 1];
        let want = [4, 4, 2, 2, 3, 3, 4, 4, 4, 2, 2, 2, 3, 3, 4];
        let mut got = Vec::new();
        for (frame, &s) in schedule.iter().enumerate() {
            let (buffers, camera) = scenes[s];
            let cmd = engine.begin(frame % FRAMES_IN_FLIGHT);
            // SAFETY: `cmd` is the engine's, recording, outside rendering, on this thread; the
            // crate's resources outlive its execution (the idle wait below).
            let mut rec = unsafe { layered_ao::vk::Recorder::external(gpu, cmd) };
            let r = peeler
                .record(&mut rec, gpu, &buffers.geometry(), camera, &mut targets)
                .expect("peel");
            ao.record(
                &mut rec,
                targets.gbuffer(),
                camera,
                &ao_settings,
                r.layers_recorded,
                &ao_targets,
            )
            .expect("AO");
            rec.flush();
            drop(rec);
            engine.submit(frame % FRAMES_IN_FLIGHT);
            got.push(r.layers_recorded);
        }
        engine.wait_idle();
        println!("layers recorded per frame: {got:?}");
        assert_eq!(got, want);
        // The last frame peeled cornell's three layers and an empty probe. Its AO must be the
        // crate path's (three layers) bit for bit: the layers are identical (see the tests
        // above), and this kernel treats an empty next layer exactly as no next layer (a
        // surface without a peeled exit gets the assumed thickness either way), so it runs
        // the same f32 operations on the same inputs.
        let crate_gbuffer = crate_peel(gpu, &cornell_flat, &cornell.camera, &settings);
        assert_eq!(crate_gbuffer.layers_used(), 3);
        let crate_ao = ao
            .run(gpu, &crate_gbuffer, &cornell.camera, &ao_settings)
            .expect("crate AO");
        let a = gpu.read_image_f32(&crate_ao.image, 0).expect("read");
        let b = gpu.read_image_f32(&ao_targets.image, 0).expect("read");
        assert_eq!(a, b, "AO of the last frame");
        assert!(a.iter().any(|&x| x < 0.9), "cornell is occluded somewhere");
        drop((
            crate_ao,
            crate_gbuffer,
            ao_targets,
            targets,
            plane_buffers,
            cornell_buffers,
        ));
        assert_eq!(gpu.live_allocations(), 0, "{:?}", gpu.live_allocation_list());
    }
    drop(engine);
    monitor.assert_clean();
}

#[test]
fn peel_renderer_writes_multi_layer_ao_into_the_engine_image() {
    use layered_ao::engine::{
        EngineError, EngineImage, OutputMode, PeelFrame, PeelRenderer, PeelRendererDesc,
    };
    use layered_ao::vk::{ExternalState, Image, ImageDesc, Recorder};
    validated(|gpu| {
        let scene = builtin("cornell").expect("builtin");
        let flat = scene.scene.flatten();
        let engine = engine_mesh(gpu, &flat, ENGINE_LAYOUT, Encoding::F32);
        let settings = PeelSettings::default();
        // ssao-normal: an empty probe layer changes nothing for it (see the two-frames test),
        // so the renderer's AO, which reads every recorded layer, must equal the crate path's.
        let ao_settings = AoSettings::new(AoMethod::SsaoNormal, Preset::Medium, scene.radius);
        let desc = PeelRendererDesc {
            width: W,
            height: H,
            settings: ao_settings,
            peel: settings,
            layout: ENGINE_LAYOUT,
            frames_in_flight: 1,
            output_format: vk::Format::R32_SFLOAT,
            output_mode: OutputMode::Store,
        };
        let mut renderer = PeelRenderer::new(gpu, &desc).expect("renderer");
        let image = |w, h| {
            // Sampled by the engine afterwards, read back by the test.
            let usage = vk::ImageUsageFlags::COLOR_ATTACHMENT
                | vk::ImageUsageFlags::SAMPLED
                | vk::ImageUsageFlags::TRANSFER_SRC;
            let desc = ImageDesc {
                format: vk::Format::R32_SFLOAT,
                width: w,
                height: h,
                layers: 1,
                usage,
            };
            Image::new(gpu, &desc, "engine output").expect("image")
        };
        let output = image(W, H);
        let sampled_next = ExternalState::new(
            vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            vk::PipelineStageFlags2::FRAGMENT_SHADER,
            vk::AccessFlags2::SHADER_SAMPLED_READ,
        );
        let frame = |output| PeelFrame {
            camera: &scene.camera,
            geometry: engine.geometry(),
            output: EngineImage {
                image: output,
                before: ExternalState::UNDEFINED,
                after: sampled_next,
            },
        };
        let run = |renderer: &mut PeelRenderer, frame: &PeelFrame<'_>| {
            let mut result = None;
            gpu.submit_once(|rec: &mut Recorder<'_>| {
                result = Some(renderer.record_with(rec, frame));
                Ok(())
            })
            .expect("submit");
            result.expect("ran")
        };
        let first = run(&mut renderer, &frame(&output)).expect("frame 0");
        let second = run(&mut renderer, &frame(&output)).expect("frame 1");
        assert_eq!(
            (first.layers_recorded, second.layers_recorded),
            (4, 4),
            "3 layers + probe"
        );
        let expected = crate_peel(gpu, &flat, &scene.camera, &settings);
        let crate_ao = AoPass::new(gpu)
            .expect("AO")
            .run(gpu, &expected, &scene.camera, &ao_settings)
            .expect("crate AO");
        let a = gpu.read_image_f32(&crate_ao.image, 0).expect("read");
        let b = gpu.read_image_f32(&output, 0).expect("read");
        // The output pass stores the AO texel of its own pixel in R32F: nothing is rounded.
        assert_eq!(a, b, "engine output");
        assert!(a.iter().any(|&x| x < 0.9));

        // Refusals, each before a command is recorded.
        let small = image(W / 2, H);
        assert!(matches!(
            run(&mut renderer, &frame(&small)),
            Err(EngineError::SizeMismatch { image: "output", .. })
        ));
        let mut draws = engine.draws.clone();
        draws[0].first_index = u32::MAX - 2;
        let bad = PeelFrame {
            geometry: PeelGeometry {
                draws: &draws,
                ..engine.geometry()
            },
            ..frame(&output)
        };
        assert!(matches!(
            run(&mut renderer, &bad),
            Err(EngineError::Peel(PeelError::Input(InputError::IndexRange { .. })))
        ));
        let no_normals = PeelRendererDesc {
            peel: PeelSettings {
                normals: false,
                ..settings
            },
            ..desc
        };
        assert!(matches!(
            PeelRenderer::new(gpu, &no_normals),
            Err(EngineError::InvalidInput(_))
        ));
        // Resize (odd size) and reconfigure, then a frame at the new size.
        renderer.resize(37, 23).expect("resize");
        renderer
            .reconfigure(&AoSettings::new(AoMethod::Gtao, Preset::Low, scene.radius))
            .expect("reconfigure");
        let resized = image(37, 23);
        let r = run(&mut renderer, &frame(&resized)).expect("resized frame");
        assert_eq!(r.frame, 0, "new targets start a new frame sequence");
        let k = gpu.read_image_f32(&resized, 0).expect("read");
        assert!(k.iter().all(|x| (0.0..=1.0).contains(x)));
    });
}

#[test]
fn ten_peel_renderer_resize_and_reconfigure_cycles_leak_nothing() {
    use layered_ao::ao::BlurSettings;
    use layered_ao::engine::{
        EngineError, EngineImage, OutputMode, PeelFrame, PeelRenderer, PeelRendererDesc,
    };
    use layered_ao::vk::{ExternalState, Image, ImageDesc};
    validated(|gpu| {
        let scene = builtin("cornell").expect("builtin");
        let engine = engine_mesh(gpu, &scene.scene.flatten(), ENGINE_LAYOUT, Encoding::F32);
        let mut settings = AoSettings::new(AoMethod::Gtao, Preset::Low, scene.radius);
        let desc = PeelRendererDesc {
            width: W,
            height: H,
            settings,
            peel: PeelSettings::default(),
            layout: ENGINE_LAYOUT,
            frames_in_flight: 2,
            output_format: vk::Format::R8_UNORM,
            output_mode: OutputMode::Store,
        };
        // Refused at creation, typed: an output format Store mode cannot write, and a frame
        // count outside 1..=8.
        let rgba = PeelRendererDesc {
            output_format: vk::Format::R8G8B8A8_UNORM,
            ..desc
        };
        let refused = PeelRenderer::new(gpu, &rgba).err();
        assert!(
            matches!(refused, Some(EngineError::Vk(VkError::UnsupportedFormat { .. }))),
            "{refused:?}"
        );
        let no_frames = PeelRendererDesc {
            frames_in_flight: 0,
            ..desc
        };
        let refused = PeelRenderer::new(gpu, &no_frames).err();
        assert!(
            matches!(refused, Some(EngineError::Peel(PeelError::InvalidSettings(_)))),
            "{refused:?}"
        );
        let mut renderer = PeelRenderer::new(gpu, &desc).expect("renderer");
        // Live allocations with the blur off and on (its scratch image is one more): each must
        // stay what it was the first time, whatever the size.
        let mut allocations_by_blur = [Some(gpu.live_allocations()), None];
        let (mut width, mut height) = (W, H);
        for cycle in 0..10u32 {
            if cycle % 2 == 0 {
                // Odd sizes too: the kernels' workgroups do not divide them.
                (width, height) = (W - 11 * cycle, H + 5 * cycle);
                renderer.resize(width, height).expect("resize");
            } else {
                settings.method = AoMethod::ALL[(cycle as usize / 2) % AoMethod::ALL.len()];
                settings.blur = (cycle % 4 == 3).then(BlurSettings::default);
                renderer.reconfigure(&settings).expect("reconfigure");
            }
            let usage = vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC;
            let image_desc = ImageDesc {
                format: vk::Format::R8_UNORM,
                width,
                height,
                layers: 1,
                usage,
            };
            let output = Image::new(gpu, &image_desc, "engine output").expect("image");
            let frame = PeelFrame {
                camera: &scene.camera,
                geometry: engine.geometry(),
                output: EngineImage {
                    image: &output,
                    before: ExternalState::UNDEFINED,
                    after: ExternalState::UNDEFINED,
                },
            };
            let mut recorded = None;
            gpu.submit_once(|rec| {
                if cycle == 0 {
                    // An after-layout the image's usage does not allow is refused up front.
                    let sampled = ExternalState::new(
                        vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                        vk::PipelineStageFlags2::FRAGMENT_SHADER,
                        vk::AccessFlags2::SHADER_SAMPLED_READ,
                    );
                    let unsampled = PeelFrame {
                        output: EngineImage {
                            after: sampled,
                            ..frame.output
                        },
                        ..frame
                    };
                    let refused = renderer.record_with(rec, &unsampled);
                    assert!(
                        matches!(refused, Err(EngineError::Vk(VkError::MissingUsage { .. }))),
                        "{:?}",
                        refused.err()
                    );
                }
                recorded = Some(renderer.record_with(rec, &frame));
                Ok(())
            })
            .expect("submit");
            recorded.expect("ran").expect("frame");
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
        drop(renderer);
        drop(engine);
        // `validated` then checks that no allocation is live, and the validation layer reports
        // any Vulkan object still alive when the device is destroyed.
    });
}

#[test]
fn peel_renderer_records_into_an_engines_command_buffers_with_two_frames_in_flight() {
    use layered_ao::engine::{EngineImage, OutputMode, PeelRenderer, PeelRendererDesc};
    use layered_ao::peel::half_to_f32;
    use layered_ao::vk::{ExternalState, Image, ImageDesc};
    const FRAMES_IN_FLIGHT: usize = 2;
    const FRAMES: usize = 6;
    let mut engine = engine::Engine::new(FRAMES_IN_FLIGHT);
    let monitor = engine.validation.as_ref().expect("validation").monitor().clone();
    {
        // SAFETY: as in `an_engine_records_peel_and_ao_with_two_frames_in_flight`. The frames
        // are the engine's submissions; the context's queue serves only the readbacks after
        // the idle wait.
        let gpu = unsafe {
            Gpu::from_external(layered_ao::vk::ExternalDevice {
                instance: engine.instance.clone(),
                instance_api_version: vk::API_VERSION_1_3,
                physical: engine.physical,
                device: engine.device.clone(),
                queue_family: engine.family,
                queue: Some(engine.queue),
                allocator: None,
            })
        }
        .expect("context over the engine's device");
        let gpu = &gpu;
        let cornell = builtin("cornell").expect("cornell");
        let flat = cornell.scene.flatten();
        let buffers = EngineBuffers::new(&mut engine, gpu, &flat);
        let peel = PeelSettings::default();
        let settings = AoSettings::new(AoMethod::SsaoNormal, Preset::Medium, cornell.radius);
        let mut renderer = PeelRenderer::new(
            gpu,
            &PeelRendererDesc {
                width: W,
                height: H,
                settings,
                peel,
                layout: ENGINE_LAYOUT,
                frames_in_flight: FRAMES_IN_FLIGHT as u32,
                output_format: vk::Format::R16_SFLOAT,
                output_mode: OutputMode::Store,
            },
        )
        .expect("renderer");
        // One output image, sampled by the engine's lighting after each frame; the image comes
        // from the context here (the engine would wrap its own with `Image::from_external`).
        let output = Image::new(
            gpu,
            &ImageDesc {
                format: vk::Format::R16_SFLOAT,
                width: W,
                height: H,
                layers: 1,
                usage: vk::ImageUsageFlags::COLOR_ATTACHMENT
                    | vk::ImageUsageFlags::SAMPLED
                    | vk::ImageUsageFlags::TRANSFER_SRC,
            },
            "engine output",
        )
        .expect("output");
        let sampled_by_lighting = ExternalState::new(
            vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            vk::PipelineStageFlags2::FRAGMENT_SHADER,
            vk::AccessFlags2::SHADER_SAMPLED_READ,
        );
        let mut layers = Vec::new();
        for frame in 0..FRAMES {
            let cmd = engine.begin(frame % FRAMES_IN_FLIGHT);
            let inputs = layered_ao::engine::PeelFrame {
                camera: &cornell.camera,
                geometry: buffers.geometry(),
                output: EngineImage {
                    image: &output,
                    // The engine's last use of the image: nothing before the first frame, the
                    // previous frame's lighting after that.
                    before: if frame == 0 {
                        ExternalState::UNDEFINED
                    } else {
                        sampled_by_lighting
                    },
                    after: sampled_by_lighting,
                },
            };
            // SAFETY: `cmd` is the engine's, recording, outside rendering; the renderer, the
            // buffers and the output outlive its execution (the idle wait below).
            let recorded = unsafe { renderer.record(cmd, &inputs) }.expect("frame");
            engine.submit(frame % FRAMES_IN_FLIGHT);
            layers.push(recorded.layers_recorded);
        }
        engine.wait_idle();
        // cornell has three layers: all four in the first two frames (nothing read back yet),
        // then three with coverage plus the probe.
        assert_eq!(layers, vec![4; FRAMES]);
        let crate_gbuffer = crate_peel(gpu, &flat, &cornell.camera, &peel);
        let crate_ao = AoPass::new(gpu)
            .expect("AO")
            .run(gpu, &crate_gbuffer, &cornell.camera, &settings)
            .expect("crate AO");
        let a = gpu.read_image_f32(&crate_ao.image, 0).expect("read");
        // ssao-normal treats an empty probe as no next layer (see the two-frames test above):
        // the same f32 operations on the same layers, so the same bits.
        let b = gpu.read_image_f32(renderer.ao_image(), 0).expect("read");
        assert_eq!(a, b, "the renderer's AO");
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
        drop((crate_ao, crate_gbuffer, output, renderer, buffers));
        assert_eq!(gpu.live_allocations(), 0, "{:?}", gpu.live_allocation_list());
    }
    drop(engine);
    monitor.assert_clean();
}
