//! Temporal filtering on lavapipe, validated: a static camera converges towards the
//! full-quality result, a camera cut leaves no trace of the previous view, disoccluded
//! pixels take the fresh value, and a slow orbit keeps the history of grazing surfaces.
#![cfg(feature = "reference")]

mod common;

use common::Validated;
use glam::Vec3;
use layered_ao::ao::{AoMethod, AoPass, AoSettings, Preset};
use layered_ao::camera::Camera;
use layered_ao::peel::{DepthPeeler, GpuMesh, PeelSettings};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{compute_reference, error_metrics, ReferenceSettings};
use layered_ao::scene::builtin::{builtin, BuiltinScene};
use layered_ao::scene::FlatMesh;
use layered_ao::temporal::{TemporalFilter, TemporalSettings};

const SIZE: (u32, u32) = (64, 48);

/// What both tests start from: cornell on the GPU, four-layer peel settings, the peeler, the
/// AO pass and a fresh filter.
struct Cornell {
    scene: BuiltinScene,
    peel: PeelSettings,
    flat: FlatMesh,
    mesh: GpuMesh,
    peeler: DepthPeeler,
    pass: AoPass,
    filter: TemporalFilter,
}

impl Cornell {
    fn new(v: &Validated) -> Self {
        let scene = builtin("cornell").expect("cornell");
        let flat = scene.scene.flatten();
        let mesh = GpuMesh::upload(&v.gpu, &flat).expect("mesh");
        Self {
            scene,
            peel: PeelSettings {
                max_layers: 4,
                ..Default::default()
            },
            flat,
            mesh,
            peeler: DepthPeeler::new(&v.gpu).expect("peeler"),
            pass: AoPass::new(&v.gpu).expect("ao"),
            filter: TemporalFilter::new(&v.gpu, TemporalSettings::default()).expect("temporal"),
        }
    }
}

#[test]
fn static_camera_converges_cut_resets_disocclusion_is_fresh() {
    let v = Validated::new();
    let Cornell {
        scene,
        peel,
        flat,
        mesh,
        peeler,
        pass,
        mut filter,
    } = Cornell::new(&v);
    let (w, h) = SIZE;
    let reference = compute_reference(
        &flat,
        &RayCaster::new(&flat),
        &scene.camera,
        w,
        h,
        &ReferenceSettings::new(scene.radius, 512),
    )
    .expect("reference");
    let g = peeler
        .peel(&v.gpu, &mesh, &scene.camera, w, h, &peel)
        .expect("peel");

    // 1. Static camera: 24 frames of the low preset, noise rotated every frame.
    let mut low = AoSettings::new(AoMethod::SsaoNormal, Preset::Low, scene.radius);
    let single = pass.run(&v.gpu, &g, &scene.camera, &low).expect("ao");
    let single_rmse = error_metrics(&v.gpu.read_image_f32(&single.image, 0).expect("read"), &reference)
        .expect("m")
        .rmse;
    let mut filtered = None;
    for frame in 0..24 {
        low.frame_index = frame;
        let ao = pass.run(&v.gpu, &g, &scene.camera, &low).expect("ao");
        filtered = Some(filter.apply(&v.gpu, &ao, &g, &scene.camera).expect("temporal"));
    }
    let filtered = filtered.expect("frames ran");
    let filtered_ao = v.gpu.read_image_f32(&filtered.image, 0).expect("read");
    let filtered_rmse = error_metrics(&filtered_ao, &reference).expect("m").rmse;
    let ultra = AoSettings::new(AoMethod::SsaoNormal, Preset::Ultra, scene.radius);
    let ultra_out = pass.run(&v.gpu, &g, &scene.camera, &ultra).expect("ao");
    let ultra_rmse = error_metrics(
        &v.gpu.read_image_f32(&ultra_out.image, 0).expect("read"),
        &reference,
    )
    .expect("m")
    .rmse;
    // The filter removes the noise of the low preset; what remains is the method's bias, which
    // the ultra preset shares. Measured (64x48, 512 rays, lavapipe): single 0.0604, filtered
    // 0.0314, ultra 0.0306 (before the last point of each ray sat at the radius: 0.0621,
    // 0.0372, 0.0307). Bounds: filtering gains at least 25% over one frame (measured 48%) and
    // ends within 35% of ultra (measured 3%; the margin covers the low preset's 4 steps per
    // ray, which can step over a thin occluder on every frame).
    eprintln!("temporal: single {single_rmse:.4} filtered {filtered_rmse:.4} ultra {ultra_rmse:.4}");
    assert!(
        filtered_rmse < 0.75 * single_rmse,
        "filtered {filtered_rmse} vs single {single_rmse}"
    );
    assert!(
        filtered_rmse < 1.35 * ultra_rmse,
        "filtered {filtered_rmse} vs ultra {ultra_rmse}"
    );
    assert!(filtered_ao
        .iter()
        .all(|k| k.is_finite() && (0.0..=1.0).contains(k)));

    // 2. A camera cut to another scene view: the output is exactly that frame's AO.
    filter.reset();
    let other = Camera::look_at(
        Vec3::new(0.5, 1.5, 1.0),
        Vec3::new(-1.0, 0.5, -2.0),
        Vec3::Y,
        scene.camera.projection,
    );
    let g2 = peeler.peel(&v.gpu, &mesh, &other, w, h, &peel).expect("peel");
    let fresh = pass.run(&v.gpu, &g2, &other, &low).expect("ao");
    let after_cut = filter.apply(&v.gpu, &fresh, &g2, &other).expect("temporal");
    assert_eq!(
        v.gpu.read_image_f32(&after_cut.image, 0).expect("read"),
        v.gpu.read_image_f32(&fresh.image, 0).expect("read"),
        "no trace of the previous view after a cut"
    );

    // 3. Disocclusion: with history of a view, move sideways; pixels whose reprojection finds
    // a different surface must equal the fresh value, all others are blends.
    let moved = Camera::look_at(
        Vec3::new(0.9, 1.5, 1.0),
        Vec3::new(-0.6, 0.5, -2.0),
        Vec3::Y,
        scene.camera.projection,
    );
    let g3 = peeler.peel(&v.gpu, &mesh, &moved, w, h, &peel).expect("peel");
    low.frame_index = 99;
    let fresh3 = pass.run(&v.gpu, &g3, &moved, &low).expect("ao");
    let out3 = filter.apply(&v.gpu, &fresh3, &g3, &moved).expect("temporal");
    let fresh_values = v.gpu.read_image_f32(&fresh3.image, 0).expect("read");
    let out_values = v.gpu.read_image_f32(&out3.image, 0).expect("read");
    let hist_values = v.gpu.read_image_f32(&after_cut.image, 0).expect("read");
    let now = g3.read_layer(&v.gpu, 0).expect("layer");
    let then = g2.read_layer(&v.gpu, 0).expect("layer");
    let (depth_now, depth_then) = (&now.depth, &then.depth);
    let (prev_from_cur, aspect) = (
        other.view_from_world * moved.view_from_world.inverse(),
        w as f32 / h as f32,
    );
    let mut disoccluded = 0;
    let mut blended = 0;
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            if !depth_now[i].is_finite() {
                continue;
            }
            // The same reprojection as temporal.comp, on the host.
            let ray = moved.primary_ray_view(x, y, w, h);
            let p = ray.origin + ray.dir * (depth_now[i] / -ray.dir.z);
            let q = prev_from_cur.transform_point3(p);
            let c = other.clip_from_view(aspect) * q.extend(1.0);
            let (px, py) = (
                (c.x / c.w * 0.5 + 0.5) * w as f32,
                (c.y / c.w * 0.5 + 0.5) * h as f32,
            );
            // Bilinear taps around the reprojected position, as in temporal.comp; a tap is
            // classified with margins around the shader's thresholds (2% of the depth off the
            // tangent plane, cosine 0.9) so that rounding near a threshold cannot flip the
            // expectation.
            let (fx, fy) = (px - 0.5, py - 0.5);
            let (bx, by) = (fx.floor() as i64, fy.floor() as i64);
            let (tx, ty) = (fx - fx.floor(), fy - fy.floor());
            let (mut kept, mut dropped, mut sum_w, mut sum_h) = (0, 0, 0.0f32, 0.0f32);
            for (ox, oy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let (qx, qy) = (bx + ox, by + oy);
                let tap_w = (if ox == 1 { tx } else { 1.0 - tx }) * (if oy == 1 { ty } else { 1.0 - ty });
                if qx < 0 || qy < 0 || qx >= w as i64 || qy >= h as i64 {
                    dropped += 1;
                    continue;
                }
                let j = (qy as u32 * w + qx as u32) as usize;
                let d = depth_then[j];
                let n_then_view = prev_from_cur.transform_vector3(now.normal[i]);
                // The tap's surface point, and its distance from this pixel's tangent plane.
                let tap_ray = other.primary_ray_view(qx as u32, qy as u32, w, h);
                let tap = tap_ray.origin + tap_ray.dir * (d / -tap_ray.dir.z);
                let rel = if d.is_finite() {
                    n_then_view.dot(tap - q).abs() / -q.z
                } else {
                    f32::INFINITY
                };
                let cos = n_then_view.dot(then.normal[j]);
                if rel <= 0.01 && cos >= 0.95 {
                    kept += 1;
                    sum_w += tap_w;
                    sum_h += tap_w * hist_values[j];
                } else if rel > 0.04 || cos < 0.85 {
                    dropped += 1;
                }
            }
            if dropped == 4 {
                disoccluded += 1;
                assert_eq!(
                    out_values[i], fresh_values[i],
                    "disoccluded pixel {x},{y} kept history"
                );
            } else if kept == 4 {
                blended += 1;
                // The history holds one frame (the cut's), so the blend is the running mean of
                // two frames, w = min(0.9, n / (n + 1)) = 1/2 (temporal.comp).
                let history = sum_h / sum_w;
                let expect = fresh_values[i] * 0.5 + history * 0.5;
                assert!(
                    (out_values[i] - expect).abs() < 1e-4,
                    "pixel {x},{y}: {} vs {expect}",
                    out_values[i]
                );
            }
        }
    }
    // The move is chosen to disocclude a band at the side of the view and keep most pixels.
    assert!(
        disoccluded > 0 && blended > disoccluded,
        "disoccluded {disoccluded}, blended {blended}"
    );
    drop((
        g, g2, g3, single, filtered, ultra_out, fresh, after_cut, fresh3, out3, filter, pass, peeler, mesh,
    ));
    v.finish();
}

/// One step of the 10-degree, 16-frame orbit (`render --frames 16 --path orbit`) must keep the
/// history of every surface that stays in view, grazing ones (cornell's floor, ceiling and
/// side walls) included: only the slivers the move uncovers start afresh.
#[test]
fn slow_orbit_keeps_the_history_of_grazing_surfaces() {
    let v = Validated::new();
    let Cornell {
        scene,
        peel,
        flat: _,
        mesh,
        peeler,
        pass,
        mut filter,
    } = Cornell::new(&v);
    let (w, h) = SIZE;
    // The history: a radius that reaches across the room, so that nearly every pixel's AO is
    // below 1. The new frame: a radius under a pixel, which every kernel answers with exactly
    // 1. A kept history then blends to (1 + history) / 2 < 1, a dropped one gives exactly 1.
    let wide = AoSettings::new(AoMethod::SsaoNormal, Preset::Low, 4.0 * scene.radius);
    let tiny = AoSettings::new(AoMethod::SsaoNormal, Preset::Low, 1e-5);
    let g0 = peeler
        .peel(&v.gpu, &mesh, &scene.camera, w, h, &peel)
        .expect("peel");
    let ao0 = pass.run(&v.gpu, &g0, &scene.camera, &wide).expect("ao");
    let history = filter.apply(&v.gpu, &ao0, &g0, &scene.camera).expect("temporal");
    let history_values = v.gpu.read_image_f32(&history.image, 0).expect("read");
    // The scene's camera looks at (0, 2, 0), the orbit's pivot; 10/15 degrees is one frame.
    let pivot = Vec3::new(0.0, 2.0, 0.0);
    let turn = glam::Mat4::from_translation(pivot)
        * glam::Mat4::from_axis_angle(Vec3::Y, -(10.0f32 / 15.0).to_radians())
        * glam::Mat4::from_translation(-pivot);
    let moved = Camera {
        view_from_world: scene.camera.view_from_world * turn,
        projection: scene.camera.projection,
    };
    let g1 = peeler.peel(&v.gpu, &mesh, &moved, w, h, &peel).expect("peel");
    let ao1 = pass.run(&v.gpu, &g1, &moved, &tiny).expect("ao");
    let fresh = v.gpu.read_image_f32(&ao1.image, 0).expect("read");
    assert!(fresh.iter().all(|&k| k == 1.0), "a sub-pixel radius gives 1");
    let out = filter.apply(&v.gpu, &ao1, &g1, &moved).expect("temporal");
    let out_values = v.gpu.read_image_f32(&out.image, 0).expect("read");
    let depth = g1.read_layer(&v.gpu, 0).expect("layer").depth;
    // The move is under half a pixel at this size, so a pixel's history taps lie among its
    // own 3x3 neighbours of last frame: where all of those are below 1, an output of exactly
    // 1 means the history was dropped.
    let below_one_around = |x: u32, y: u32| {
        (-1i64..=1).all(|dy| {
            (-1i64..=1).all(|dx| {
                let (qx, qy) = (x as i64 + dx, y as i64 + dy);
                let inside = (0..w as i64).contains(&qx) && (0..h as i64).contains(&qy);
                inside && history_values[(qy as u32 * w + qx as u32) as usize] < 1.0
            })
        })
    };
    let (mut candidates, mut dropped) = (0usize, 0usize);
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            if depth[i].is_finite() && below_one_around(x, y) {
                candidates += 1;
                dropped += usize::from(out_values[i] == 1.0);
            }
        }
    }
    // Measured (64x48, lavapipe): 1692 candidates, 1 dropped (a sliver at a block's edge);
    // with the relative depth test temporal.comp used before the tangent-plane test, 35
    // (2.1%: grazing taps of one surface whose depths differ by more than 2% per texel).
    // Bound 1%: 17 times the slivers measured, half of what the depth test lost.
    eprintln!("orbit step: candidates {candidates}, dropped {dropped}");
    assert!(candidates > 1000, "only {candidates} pixels to judge");
    assert!(
        (dropped as f64) < 0.01 * candidates as f64,
        "dropped {dropped} of {candidates}"
    );
    drop((g0, g1, ao0, ao1, history, out, filter, pass, peeler, mesh));
    v.finish();
}
