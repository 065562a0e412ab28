//! Dual resolution on lavapipe, validated: close to full resolution against the reference,
//! no bleeding across a depth step in the upsample, and odd or one-pixel-wide sizes.
#![cfg(feature = "reference")]

mod common;

use common::Validated;
use glam::{DMat4, Vec3};
use layered_ao::ao::{AoMethod, AoPass, AoSettings, Preset};
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::dual::{half_size, DualPass, DualSettings};
use layered_ao::peel::{DepthPeeler, GpuMesh, PeelSettings};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{compute_reference, error_metrics, ReferenceSettings};
use layered_ao::scene::builtin::{builtin, quad_mesh};
use layered_ao::scene::{Node, Scene};
use layered_ao::vk::ash::vk;

fn persp() -> Projection {
    Projection::Perspective {
        fov_y_rad: 60f32.to_radians(),
        near: 0.1,
        far: 50.0,
        depth: DepthMode::Standard,
    }
}

#[test]
fn dual_stays_close_to_full_resolution_on_cornell_and_halo() {
    let v = Validated::new();
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let pass = AoPass::new(&v.gpu).expect("ao");
    let dual = DualPass::new(&v.gpu).expect("dual");
    // Odd size on purpose: the last half-resolution row and column cover one full-res pixel.
    // 161 x 121 rather than smaller: at 97 x 73 a crease is two or three pixels wide and the
    // half-resolution term's own darkening there (cornell bias -0.016) is most of the error.
    let (w, h) = (161, 121);
    for name in ["cornell", "halo"] {
        let scene = builtin(name).expect("scene");
        let flat = scene.scene.flatten();
        let reference = compute_reference(
            &flat,
            &RayCaster::new(&flat),
            &scene.camera,
            w,
            h,
            &ReferenceSettings::new(scene.radius, 256),
        )
        .expect("reference");
        let mesh = GpuMesh::upload(&v.gpu, &flat).expect("mesh");
        let g = peeler
            .peel(&v.gpu, &mesh, &scene.camera, w, h, &PeelSettings::default())
            .expect("peel");
        let settings = AoSettings::new(AoMethod::SsaoNormal, Preset::High, scene.radius);
        let full = pass.run(&v.gpu, &g, &scene.camera, &settings).expect("full");
        let half = dual
            .run(
                &v.gpu,
                &pass,
                &g,
                &scene.camera,
                &settings,
                &DualSettings::default(),
            )
            .expect("dual");
        let full_ao = v.gpu.read_image_f32(&full.image, 0).expect("read");
        let dual_ao = v.gpu.read_image_f32(&half.image, 0).expect("read");
        assert!(dual_ao.iter().all(|k| k.is_finite() && (0.0..=1.0).contains(k)));
        let full_rmse = error_metrics(&full_ao, &reference).expect("metrics").rmse;
        let dual_rmse = error_metrics(&dual_ao, &reference).expect("metrics").rmse;
        eprintln!(
            "{name}: full {full_rmse:.4} dual {dual_rmse:.4} (ref stderr {:.4})",
            reference.mean_stderr
        );
        // Half resolution loses contact detail in creases: the second-nearest depth of a 2x2
        // block puts the nearer surface of a crease into the half-resolution term, which
        // darkens it (measured here: cornell 0.0351 -> 0.0447, bias +0.0024 -> -0.0100, +27%;
        // halo 0.0101 -> 0.0074, better because the half-res term sees all layers at full
        // radius). Before ssao-normal's rays ended at the radius (K > 1) its own brightness hid
        // that darkening (cornell +9% here). 1.5x bounds it with room for noise.
        assert!(
            dual_rmse <= 1.5 * full_rmse,
            "{name}: dual {dual_rmse} vs full {full_rmse}"
        );
        drop((g, mesh, full, half));
    }
    drop((peeler, pass, dual));
    v.finish();
}

/// Two screen-filling quads side by side: the left half at depth 2, the right half at depth 4.
fn step_scene() -> (Scene, Camera) {
    let near = quad_mesh(
        Vec3::new(-2.0, 0.0, -2.0),
        Vec3::new(2.0, 0.0, 0.0),
        Vec3::new(0.0, 3.0, 0.0),
    );
    let far = quad_mesh(
        Vec3::new(4.0, 0.0, -4.0),
        Vec3::new(4.0, 0.0, 0.0),
        Vec3::new(0.0, 6.0, 0.0),
    );
    let scene = Scene {
        meshes: vec![near, far],
        nodes: vec![
            Node {
                mesh: 0,
                world_from_object: DMat4::IDENTITY,
            },
            Node {
                mesh: 1,
                world_from_object: DMat4::IDENTITY,
            },
        ],
    };
    (scene, Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, persp()))
}

#[test]
fn upsample_keeps_each_side_of_a_depth_step() {
    let v = Validated::new();
    let (scene, camera) = step_scene();
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let dual = DualPass::new(&v.gpu).expect("dual");
    let mesh = GpuMesh::upload(&v.gpu, &scene.flatten()).expect("mesh");
    // Odd width: the step falls inside a 2x2 block, the case where averaging would bleed.
    let (w, h) = (63, 40);
    let g = peeler
        .peel(
            &v.gpu,
            &mesh,
            &camera,
            w,
            h,
            &PeelSettings {
                max_layers: 1,
                ..Default::default()
            },
        )
        .expect("peel");
    let mut ms = 0.0;
    let (hw, hh) = (half_size(w), half_size(h));
    let half = dual
        .downsample_layers(&v.gpu, &g, hw, hh, true, &mut ms)
        .expect("downsample");
    let half_depth = half.read_layer(&v.gpu, 0).expect("half depth").depth;
    // Half-res AO: 0.2 on the near side, 0.9 on the far side, decided by the kept depth.
    let (near_ao, far_ao) = (0.2f32, 0.9f32);
    let half_values: Vec<f32> = half_depth
        .iter()
        .map(|d| if *d < 3.0 { near_ao } else { far_ao })
        .collect();
    let usage = vk::ImageUsageFlags::SAMPLED;
    let half_ao = v
        .gpu
        .upload_image_f32(&half_values, hw, hh, usage, "half ao")
        .expect("upload");
    let small_ao = v
        .gpu
        .upload_image_f32(&vec![1.0; (w * h) as usize], w, h, usage, "small ao")
        .expect("upload");
    let (out, _) = dual
        .upsample(
            &v.gpu,
            &g.layers[0],
            &half.layers[0],
            &half_ao,
            &small_ao,
            &DualSettings::default(),
        )
        .expect("upsample");
    let values = v.gpu.read_image_f32(&out, 0).expect("read");
    let depth = g.read_layer(&v.gpu, 0).expect("depth").depth;
    let (mut near_px, mut far_px) = (0, 0);
    for (i, (k, d)) in values.iter().zip(&depth).enumerate() {
        let expected = if *d < 3.0 { near_ao } else { far_ao };
        // The depth weight across the step is exp(-(relative gap 0.5..1) / 0.02) < 1e-10, so
        // each side keeps its own value to float precision.
        assert!(
            (k - expected).abs() < 1e-4,
            "pixel {i}: {k} at depth {d}, expected {expected}"
        );
        if *d < 3.0 {
            near_px += 1
        } else {
            far_px += 1
        }
    }
    assert!(near_px > 0 && far_px > 0, "both sides are on screen");
    drop((g, half, half_ao, small_ao, out, mesh, peeler, dual));
    v.finish();
}

#[test]
fn odd_and_one_pixel_wide_sizes_give_finite_output() {
    let v = Validated::new();
    let scene = builtin("spheres").expect("scene");
    let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
    let pass = AoPass::new(&v.gpu).expect("ao");
    let dual = DualPass::new(&v.gpu).expect("dual");
    let mesh = GpuMesh::upload(&v.gpu, &scene.scene.flatten()).expect("mesh");
    for (w, h) in [(641, 479), (1, 37), (37, 1), (1, 1), (3, 2)] {
        let g = peeler
            .peel(&v.gpu, &mesh, &scene.camera, w, h, &PeelSettings::default())
            .expect("peel");
        let settings = AoSettings::new(AoMethod::SsaoNormal, Preset::Low, scene.radius);
        let out = dual
            .run(
                &v.gpu,
                &pass,
                &g,
                &scene.camera,
                &settings,
                &DualSettings::default(),
            )
            .expect("dual");
        assert_eq!((out.image.width, out.image.height), (w, h));
        let values = v.gpu.read_image_f32(&out.image, 0).expect("read");
        assert!(
            values.iter().all(|k| k.is_finite() && (0.0..=1.0).contains(k)),
            "{w}x{h}"
        );
        drop((g, out));
    }
    drop((mesh, peeler, pass, dual));
    v.finish();
}
