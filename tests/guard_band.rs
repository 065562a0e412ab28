//! The guard band: a G-buffer border beyond the frame, rendered with the projection widened so
//! that every visible pixel keeps its ray. It changes nothing where nothing is off screen, and
//! where an occluder stands just outside the frame it removes the error it caused at the border.
//! Validated, synchronization validation on.

mod common;

use common::Validated;
use glam::Vec3;
use layered_ao::ao::{AoMethod, AoSettings, Preset, TileLists};
use layered_ao::camera::{Camera, Projection};
use layered_ao::peel::GpuMesh;
use layered_ao::pipeline::{AoPipeline, FrameInputs, GuardBand, PipelineDesc, Resolution, Source};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{compute_reference, ReferenceSettings};
use layered_ao::scene::builtin::{builtin, quad_mesh};
use layered_ao::scene::{FlatMesh, Mesh, Node, Scene};

/// Frames of `flat` seen by `camera`: two (the second has the settled layer count); the AO.
fn render(v: &Validated, flat: &FlatMesh, camera: &Camera, desc: &PipelineDesc) -> Vec<f32> {
    let mesh = GpuMesh::upload(&v.gpu, flat).expect("mesh");
    let draws = [mesh.draw()];
    let mut p = AoPipeline::new(&v.gpu, desc).expect("pipeline");
    for _ in 0..2 {
        p.render(&FrameInputs::new(camera, Source::Geometry(mesh.geometry(&draws))))
            .expect("frame");
    }
    let plan = p.plan();
    let guard = desc.guard_px();
    assert_eq!(
        plan.left_out.iter().any(|l| l.what == "guard band"),
        guard == 0,
        "the plan says whether there is a guard band"
    );
    let layer0 = plan
        .images
        .iter()
        .find(|i| i.name == "depth layer 0")
        .expect("layer 0");
    assert_eq!(
        (layer0.width, layer0.height),
        (desc.width + 2 * guard, desc.height + 2 * guard),
        "the layers cover the frame and the band"
    );
    v.gpu.read_image_f32(p.ao_image(), 0).expect("read")
}

#[test]
fn with_nothing_off_screen_the_guard_band_changes_no_pixel() {
    let v = Validated::new();
    let plane = builtin("plane").expect("plane");
    let flat = plane.scene.flatten();
    for method in AoMethod::ALL {
        for resolution in [Resolution::Full, Resolution::dual()] {
            let base = PipelineDesc {
                resolution,
                ..PipelineDesc::for_mesh(64, 48, AoSettings::new(method, Preset::Low, plane.radius), 4)
            };
            let without = render(&v, &flat, &plane.camera, &base);
            let with = render(
                &v,
                &flat,
                &plane.camera,
                &PipelineDesc {
                    guard_band: GuardBand::Px(12),
                    outputs: Default::default(),
                    ..base
                },
            );
            let differ = without
                .iter()
                .zip(&with)
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            let max_diff = without
                .iter()
                .zip(&with)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            // The plane's large triangles are clipped at the widened frustum instead of the
            // frame's, so their interpolated depth can differ in the last bit. SSAO, its
            // normal-oriented form and HBAO still give the same bits (an open plane is exactly
            // 1 for them); GTAO's slice integral, not exactly 1 even without the band (1 - k
            // about 1e-7), moves by that much.
            match method {
                AoMethod::Gtao => assert!(max_diff <= 1e-6, "{method:?}: {max_diff}"),
                _ => assert_eq!(
                    differ,
                    0,
                    "{method:?} {}: pixels changed by the guard band",
                    resolution.name()
                ),
            }
        }
    }
    v.finish();
}

/// A floor seen from straight above and a block standing on it just beyond the frame's right
/// edge: the floor next to that edge is occluded by the block, which the frame does not show.
/// The camera sees the block's side face (it faces the camera's axis) just past the edge, in
/// the guard band.
fn floor_and_hidden_wall() -> (FlatMesh, Camera, f32) {
    let floor = quad_mesh(Vec3::ZERO, Vec3::new(0.0, 0.0, 6.0), Vec3::new(6.0, 0.0, 0.0));
    // The visible floor spans x in [-2, 2] (view height 3 at 4:3); the block spans x in
    // [2.05, 3.05], 2 units tall, closed.
    let (min, max) = (Vec3::new(2.05, 0.0, -6.0), Vec3::new(3.05, 2.0, 6.0));
    let (c, e) = (0.5 * (min + max), 0.5 * (max - min));
    let faces = [
        quad_mesh(c + Vec3::Y * e.y, Vec3::Z * e.z, Vec3::X * e.x),
        quad_mesh(c - Vec3::X * e.x, Vec3::Z * e.z, Vec3::Y * e.y),
        quad_mesh(c + Vec3::X * e.x, Vec3::Y * e.y, Vec3::Z * e.z),
        quad_mesh(c + Vec3::Z * e.z, Vec3::X * e.x, Vec3::Y * e.y),
        quad_mesh(c - Vec3::Z * e.z, Vec3::Y * e.y, Vec3::X * e.x),
    ];
    let mut scene = Scene::default();
    for mesh in std::iter::once(floor).chain(faces) {
        scene.meshes.push(Mesh { ..mesh });
        scene.nodes.push(Node {
            mesh: scene.meshes.len() - 1,
            world_from_object: glam::DMat4::IDENTITY,
        });
    }
    // From 4 units up, the floor's x in [-2, 2] fills the width at 4:3: tan(fov_x / 2) = 0.5,
    // so tan(fov_y / 2) = 0.375.
    let camera = Camera::look_at(
        Vec3::new(0.0, 4.0, 0.0),
        Vec3::ZERO,
        Vec3::NEG_Z,
        Projection::Perspective {
            fov_y_rad: 2.0 * 0.375f32.atan(),
            near: 0.1,
            far: 20.0,
            depth: layered_ao::camera::DepthMode::Standard,
        },
    );
    (scene.flatten(), camera, 0.5)
}

#[test]
fn a_guard_band_sees_the_occluder_beyond_the_edge() {
    let v = Validated::new();
    let (flat, camera, radius) = floor_and_hidden_wall();
    let (w, h) = (64u32, 48u32);
    let reference = compute_reference(
        &flat,
        &RayCaster::new(&flat),
        &camera,
        w,
        h,
        &ReferenceSettings::new(radius, 256),
    )
    .expect("reference");
    // On the floor (depth 4) 0.5 units are 0.5 * 24 / (0.375 * 4) = 8 pixels: the band that can
    // see the block is the last 8 columns. The block's face within the radius of the floor
    // (up to 0.5 above it) projects at most 5.5 px past the edge: a 12 px band holds it.
    let radius_px = (radius * 0.5 * h as f32 / (0.375 * 4.0)).ceil() as u32;
    let band = |x: u32| x + radius_px >= w;
    let rmse_in = |ao: &[f32], pick: &dyn Fn(u32) -> bool| {
        let (mut sum, mut n) = (0.0f64, 0u32);
        for y in 0..h {
            for x in (0..w).filter(|&x| pick(x)) {
                let i = (y * w + x) as usize;
                sum += ((ao[i] - reference.ao[i]) as f64).powi(2);
                n += 1;
            }
        }
        (sum / n as f64).sqrt()
    };
    for method in [AoMethod::Hbao, AoMethod::Gtao, AoMethod::SsaoNormal] {
        let base = PipelineDesc::for_mesh(w, h, AoSettings::new(method, Preset::High, radius), 2);
        let without = render(&v, &flat, &camera, &base);
        let with = render(
            &v,
            &flat,
            &camera,
            &PipelineDesc {
                guard_band: GuardBand::Px(12),
                outputs: Default::default(),
                ..base
            },
        );
        let (border_without, border_with) = (rmse_in(&without, &band), rmse_in(&with, &band));
        let interior = rmse_in(&with, &|x| !band(x) && x >= radius_px);
        println!("{method:?}: border RMSE {border_without:.4} -> {border_with:.4}, interior {interior:.4}");
        // Without the band the block's occlusion is missing at the border: next to a wall k_A
        // falls to about 0.5 (half the hemisphere is the wall), so the error there is a large
        // fraction of 0.5. With it, what is left is the kernel's own error at a contact crease,
        // which on the built-in scenes is 0.04 to 0.07 (the edge-band RMSE of hbao and gtao at
        // high): at most 0.07, and at least four times better than without.
        assert!(
            border_without > 0.1,
            "{method:?}: the hidden block must matter ({border_without})"
        );
        assert!(border_with < 0.25 * border_without, "{method:?}");
        assert!(
            border_with < 0.07,
            "{method:?}: {border_with} (interior {interior})"
        );
    }
    v.finish();
}

/// Tile lists change nothing with a guard band either: a tile whose reach crosses the frame's
/// edge may meet deeper layers in the band (here the block's far side beyond the edge), which
/// the classification, over the frame's tiles, does not see; such tiles take the multi-layer
/// list.
#[test]
fn tile_lists_change_nothing_with_a_guard_band() {
    let v = Validated::new();
    let (flat, camera, radius) = floor_and_hidden_wall();
    for method in [AoMethod::Hbao, AoMethod::Gtao, AoMethod::Ssao] {
        let mut ao = AoSettings::new(method, Preset::High, radius);
        let base = PipelineDesc {
            guard_band: GuardBand::Px(12),
            ..PipelineDesc::for_mesh(64, 48, ao, 4)
        };
        let mut results = Vec::new();
        for tiles in [TileLists::Off, TileLists::On] {
            ao.tiles = tiles;
            results.push(render(&v, &flat, &camera, &PipelineDesc { ao, ..base }));
        }
        let differing = results[0].iter().zip(&results[1]).filter(|(a, b)| a != b).count();
        assert_eq!(
            differing, 0,
            "{method:?}: {differing} pixels differ with tile lists"
        );
    }
    v.finish();
}
