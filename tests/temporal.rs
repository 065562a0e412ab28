//! Temporal filtering through the pipeline on lavapipe, validated: a static camera converges
//! towards the full-quality result, a camera cut leaves no trace of the previous view, disoccluded
//! pixels take the fresh value, and a slow orbit keeps the history of grazing surfaces.
#![cfg(feature = "reference")]

mod common;

use common::frames::{read_ao, Mesh};
use common::Validated;
use glam::Vec3;
use layered_ao::ao::{AoMethod, AoSettings, Preset};
use layered_ao::camera::Camera;
use layered_ao::pipeline::{AoPipeline, FrameInputs, PipelineDesc};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{compute_reference, error_metrics, ReferenceSettings};
use layered_ao::scene::builtin::{builtin, BuiltinScene};
use layered_ao::temporal::TemporalSettings;
use layered_ao::vk::Gpu;

const SIZE: (u32, u32) = (64, 48);

/// What both tests start from: cornell on the GPU and frames of its four-layer peel, with or
/// without the temporal filter.
struct Cornell {
    scene: BuiltinScene,
    mesh: Mesh,
}

impl Cornell {
    fn new(v: &Validated) -> Self {
        let scene = builtin("cornell").expect("cornell");
        let mesh = Mesh::upload(&v.gpu, &scene.scene.flatten());
        Self { scene, mesh }
    }

    fn pipeline(&self, gpu: &Gpu, ao: AoSettings, temporal: bool) -> AoPipeline {
        let desc = PipelineDesc {
            temporal: temporal.then(TemporalSettings::default),
            ..PipelineDesc::for_mesh(SIZE.0, SIZE.1, ao, 4)
        };
        AoPipeline::new(gpu, &desc).expect("pipeline")
    }
}

/// The unfiltered and the filtered AO of the pipeline's last frame.
fn both(gpu: &Gpu, p: &AoPipeline) -> (Vec<f32>, Vec<f32>) {
    (
        gpu.read_image_f32(p.unfiltered_ao_image(), 0).expect("read"),
        read_ao(gpu, p),
    )
}

#[test]
fn static_camera_converges_cut_resets_disocclusion_is_fresh() {
    let v = Validated::new();
    let cornell = Cornell::new(&v);
    let (scene, mesh) = (&cornell.scene, &cornell.mesh);
    let (w, h) = SIZE;
    let flat = scene.scene.flatten();
    let reference = compute_reference(
        &flat,
        &RayCaster::new(&flat),
        &scene.camera,
        w,
        h,
        &ReferenceSettings::new(scene.radius, 512),
    )
    .expect("reference");
    let rmse = |ao: &[f32]| error_metrics(ao, &reference).expect("m").rmse;

    // 1. Static camera: 24 frames of the low preset, noise rotated every frame (and, from the
    // fourth, the accumulating frames' directions traded for steps).
    let low = AoSettings::new(AoMethod::SsaoNormal, Preset::Low, scene.radius);
    let mut single = cornell.pipeline(&v.gpu, low, false);
    single.render(&mesh.frame(&scene.camera)).expect("frame");
    let single_rmse = rmse(&read_ao(&v.gpu, &single));
    let mut filter = cornell.pipeline(&v.gpu, low, true);
    for _ in 0..24 {
        filter.render(&mesh.frame(&scene.camera)).expect("frame");
    }
    let filtered_ao = read_ao(&v.gpu, &filter);
    let filtered_rmse = rmse(&filtered_ao);
    let ultra = AoSettings::new(AoMethod::SsaoNormal, Preset::Ultra, scene.radius);
    let mut ultra_frame = cornell.pipeline(&v.gpu, ultra, false);
    ultra_frame.render(&mesh.frame(&scene.camera)).expect("frame");
    let ultra_rmse = rmse(&read_ao(&v.gpu, &ultra_frame));
    // The filter removes the noise of the low preset; what remains is the method's bias, which
    // the ultra preset shares. Measured (64x48, 512 rays, lavapipe): single 0.0604, filtered
    // 0.0304, ultra 0.0306 (with the low preset's directions and steps on every frame, before
    // the pipeline traded them in accumulating frames: filtered 0.0314; before the last point
    // of each ray sat at the radius: 0.0621, 0.0372, 0.0307). Bounds: filtering gains at least
    // 25% over one frame (measured 50%) and ends within 35% of ultra (measured 1% below it;
    // the margin covers a march that steps over a thin occluder on every frame).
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
    let other = Camera::look_at(
        Vec3::new(0.5, 1.5, 1.0),
        Vec3::new(-1.0, 0.5, -2.0),
        Vec3::Y,
        scene.camera.projection,
    );
    let cut = FrameInputs {
        camera_cut: true,
        ..mesh.frame(&other)
    };
    filter.render(&cut).expect("frame");
    let (fresh, hist_values) = both(&v.gpu, &filter);
    assert_eq!(hist_values, fresh, "no trace of the previous view after a cut");
    let then = filter.gbuffer().read_layer(&v.gpu, 0).expect("layer");

    // 3. Disocclusion: with history of a view, move sideways; pixels whose reprojection finds
    // a different surface must equal the fresh value, all others are blends.
    let moved = Camera::look_at(
        Vec3::new(0.9, 1.5, 1.0),
        Vec3::new(-0.6, 0.5, -2.0),
        Vec3::Y,
        scene.camera.projection,
    );
    filter.render(&mesh.frame(&moved)).expect("frame");
    let (fresh_values, out_values) = both(&v.gpu, &filter);
    let now = filter.gbuffer().read_layer(&v.gpu, 0).expect("layer");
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
    drop((single, filter, ultra_frame, cornell));
    v.finish();
}

/// One step of the 10-degree, 16-frame orbit (`render --frames 16 --path orbit`) must keep the
/// history of every surface that stays in view, grazing ones (cornell's floor, ceiling and
/// side walls) included: only the slivers the move uncovers start afresh.
#[test]
fn slow_orbit_keeps_the_history_of_grazing_surfaces() {
    let v = Validated::new();
    let cornell = Cornell::new(&v);
    let (scene, mesh) = (&cornell.scene, &cornell.mesh);
    let (w, h) = SIZE;
    // The history: a radius that reaches across the room, so that nearly every pixel's AO is
    // below 1. The new frame: a radius under a pixel, which every kernel answers with exactly
    // 1. A kept history then blends to (1 + history) / 2 < 1, a dropped one gives exactly 1.
    let wide = AoSettings::new(AoMethod::SsaoNormal, Preset::Low, 4.0 * scene.radius);
    let tiny = AoSettings::new(AoMethod::SsaoNormal, Preset::Low, 1e-5);
    let mut filter = cornell.pipeline(&v.gpu, wide, true);
    filter.render(&mesh.frame(&scene.camera)).expect("frame");
    let history_values = read_ao(&v.gpu, &filter);
    // The scene's camera looks at (0, 2, 0), the orbit's pivot; 10/15 degrees is one frame.
    let pivot = Vec3::new(0.0, 2.0, 0.0);
    let turn = glam::Mat4::from_translation(pivot)
        * glam::Mat4::from_axis_angle(Vec3::Y, -(10.0f32 / 15.0).to_radians())
        * glam::Mat4::from_translation(-pivot);
    let moved = Camera {
        view_from_world: scene.camera.view_from_world * turn,
        projection: scene.camera.projection,
    };
    // New settings keep the history: its images stay.
    filter.set_ao(&tiny).expect("settings");
    assert!(filter.has_history());
    filter.render(&mesh.frame(&moved)).expect("frame");
    let (fresh, out_values) = both(&v.gpu, &filter);
    assert!(fresh.iter().all(|&k| k == 1.0), "a sub-pixel radius gives 1");
    let depth = filter.gbuffer().read_layer(&v.gpu, 0).expect("layer").depth;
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
    drop((filter, cornell));
    v.finish();
}
