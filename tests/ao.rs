//! The AO kernels and the bilateral blur on the GPU, validated (synchronization validation on;
//! any message fails a test), against exact expectations and the CPU ray-traced reference.
//! Every frame is the pipeline's own ([`AoPipeline`] over the crate's peel of the scene).
//!
//! - `plane`: one plane must come out unoccluded (k_A >= 0.99) for every method and preset.
//! - Every method on every built-in scene writes finite values in [0, 1], and exactly 1 on sky.
//! - `spheres` and `cornell`: RMSE against the reference (256 rays per pixel) below a bound per
//!   method. Each bound is the RMSE measured on lavapipe (quoted next to it) plus a margin; the
//!   kernels are deterministic, so the margin only absorbs driver rounding and small tuning,
//!   and a kernel that loses a quarter of its accuracy fails.
//! - `halo` and `thin`: with four layers the RMSE and the edge-band RMSE are at least 30% below
//!   the single-layer ones for every method (the multi-layer target).
//! - The blur does not cross a depth edge and does reduce noise: on a rendered step edge (two
//!   parallel quads at different depths side by side) and on a synthetic noisy image whose two
//!   halves lie at different depths.
//!
//! Every measurement is printed (`-- --nocapture`), so a bound can be re-derived from one run.
#![cfg(feature = "reference")]

mod common;

use common::frames::{mesh_desc, Frames, Mesh};
use common::Validated;
use glam::{DMat4, Vec3};
use layered_ao::ao::blur::{BlurPass, BlurTargets, SCRATCH_USAGE};
use layered_ao::ao::{AoMethod, AoSettings, BlurSettings, Preset};
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::peel::LayerData;
use layered_ao::pipeline::AoPipeline;
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{compute_reference, error_metrics, ReferenceImage, ReferenceSettings};
use layered_ao::scene::builtin::{builtin, quad_mesh, BuiltinScene, BUILTIN_NAMES};
use layered_ao::scene::{Node, Scene};
use layered_ao::vk::ash::vk;
use layered_ao::vk::{Gpu, Image, ImageDesc};

/// Small enough that every method on every scene runs in well under a second on lavapipe.
const SMALL: (u32, u32) = (48, 36);
/// For the error bounds: enough pixels that contact regions span several pixels, few enough
/// that the reference (256 rays per pixel) takes a fraction of a second.
const MEASURE: (u32, u32) = (64, 48);
/// Rays per pixel of the reference. Its mean standard error is then ~0.01 on these scenes, far
/// below every RMSE bound, so the bounds measure the kernels and not the reference's noise.
const REFERENCE_RAYS: u32 = 256;

/// One view of a scene through one pipeline: the crate's own peel of `layers` layers (with or
/// without normals) at `size`, re-rendered with whatever AO settings a check asks for.
struct View<'a> {
    mesh: Mesh,
    camera: &'a Camera,
    size: (u32, u32),
    layers: u32,
    normals: bool,
    frames: Frames,
}

impl<'a> View<'a> {
    fn new(
        gpu: &Gpu,
        scene: &Scene,
        camera: &'a Camera,
        size: (u32, u32),
        layers: u32,
        normals: bool,
    ) -> Self {
        Self {
            mesh: Mesh::upload(gpu, &scene.flatten()),
            camera,
            size,
            layers,
            normals,
            frames: Frames::new(),
        }
    }

    fn ao(&mut self, gpu: &Gpu, settings: &AoSettings) -> Vec<f32> {
        let desc = mesh_desc(self.size.0, self.size.1, settings, self.layers, self.normals);
        self.frames.ao(gpu, &desc, &self.mesh.frame(self.camera))
    }

    fn pipeline(&self) -> &AoPipeline {
        self.frames.pipeline().expect("a frame was rendered")
    }

    /// Layer 0 of the last frame's G-buffer.
    fn layer0(&self, gpu: &Gpu) -> LayerData {
        self.pipeline()
            .gbuffer()
            .read_layer(gpu, 0)
            .expect("layer 0 readback")
    }

    /// Layers with coverage in the last frame whose counts were read back.
    fn layers_covered(&self) -> usize {
        let coverage = self.pipeline().coverage_px().expect("counts read back");
        coverage.iter().take_while(|&&c| c > 0).count()
    }
}

fn scene(name: &str) -> BuiltinScene {
    builtin(name).unwrap_or_else(|| panic!("built-in scene {name}"))
}

fn reference(b: &BuiltinScene, size: (u32, u32)) -> ReferenceImage {
    let flat = b.scene.flatten();
    let caster = RayCaster::new(&flat);
    compute_reference(
        &flat,
        &caster,
        &b.camera,
        size.0,
        size.1,
        &ReferenceSettings::new(b.radius, REFERENCE_RAYS),
    )
    .expect("reference")
}

fn rmse(ao: &[f32], r: &ReferenceImage) -> f64 {
    error_metrics(ao, r).expect("metrics").rmse
}

// ---------------------------------------------------------------------------------------------
// Exact expectations

#[test]
fn plane_is_unoccluded_for_every_method_and_preset() {
    let v = Validated::new();
    let b = scene("plane");
    let mut failures = Vec::new();
    {
        let mut view = View::new(&v.gpu, &b.scene, &b.camera, SMALL, 1, true);
        let mut sky = None;
        for method in AoMethod::ALL {
            for preset in Preset::ALL {
                for blur in [None, Some(BlurSettings::default())] {
                    let mut s = AoSettings::new(method, preset, b.radius);
                    s.blur = blur;
                    let ao = view.ao(&v.gpu, &s);
                    let sky = sky.get_or_insert_with(|| sky_mask(&v.gpu, &view));
                    let (low, min) = ao
                        .iter()
                        .zip(sky.iter())
                        .filter(|(_, sky)| !**sky)
                        .fold((0, f32::INFINITY), |(n, m), (a, _)| {
                            (n + (*a < 0.99) as usize, m.min(*a))
                        });
                    let label = format!(
                        "plane {} {} blur={}",
                        method.name(),
                        preset.name(),
                        blur.is_some()
                    );
                    println!("{label}: min AO {min:.4}, {low} pixels below 0.99");
                    if low > 0 {
                        failures.push(format!("{label}: {low} pixels below 0.99, min {min:.4}"));
                    }
                }
            }
        }
    }
    v.finish();
    assert!(failures.is_empty(), "{failures:#?}");
}

/// True where layer 0 of the view's last frame has no surface.
fn sky_mask(gpu: &Gpu, view: &View<'_>) -> Vec<bool> {
    view.layer0(gpu).depth.iter().map(|d| d.is_infinite()).collect()
}

#[test]
fn every_method_writes_finite_values_in_range_and_one_on_sky() {
    let v = Validated::new();
    let mut failures = Vec::new();
    for &name in BUILTIN_NAMES {
        let b = scene(name);
        let mut with_normals = View::new(&v.gpu, &b.scene, &b.camera, SMALL, 4, true);
        // Crytek SSAO needs no normals and its G-buffer may have none: the blur must cope.
        let mut depth_only = View::new(&v.gpu, &b.scene, &b.camera, SMALL, 4, false);
        let mut sky = None;
        let mut runs = Vec::new();
        for method in AoMethod::ALL {
            for blur in [None, Some(BlurSettings::default())] {
                runs.push((method, blur, true));
            }
        }
        for blur in [None, Some(BlurSettings::default())] {
            runs.push((AoMethod::Ssao, blur, false));
        }
        for (method, blur, normals) in runs {
            let mut s = AoSettings::new(method, Preset::Medium, b.radius);
            s.blur = blur;
            let view = if normals {
                &mut with_normals
            } else {
                &mut depth_only
            };
            let ao = view.ao(&v.gpu, &s);
            let sky = sky.get_or_insert_with(|| sky_mask(&v.gpu, view));
            let label = format!(
                "{name} {} blur={} normals={normals}",
                method.name(),
                blur.is_some()
            );
            let bad = ao
                .iter()
                .filter(|a| !(a.is_finite() && (0.0..=1.0).contains(*a)))
                .count();
            let bad_sky = ao
                .iter()
                .zip(sky.iter())
                .filter(|(a, sky)| **sky && **a != 1.0)
                .count();
            if bad + bad_sky > 0 {
                failures.push(format!(
                    "{label}: {bad} values not finite in [0, 1], {bad_sky} sky pixels not 1"
                ));
            }
        }
    }
    v.finish();
    assert!(failures.is_empty(), "{failures:#?}");
}

// ---------------------------------------------------------------------------------------------
// Against the reference

/// RMSE bounds against the reference at [`MEASURE`] size, four layers, preset medium, no blur:
/// the RMSE measured on lavapipe (in the comment) plus 25%, rounded up. The reference's mean
/// standard error is 0.006 on `spheres` and 0.013 on `cornell`, so even the tightest bound is
/// several times the reference's own noise. Both scenes have three layers, so the fourth
/// recorded layer is the empty probe, which tells hbao and gtao that a last surface has
/// nothing behind it (the host-driven peel, which stops before it, measured cornell hbao
/// 0.0535 and gtao 0.0519). ssao-normal on `spheres` keeps the bound set when it measured
/// 0.0289, 22% above today's figure.
fn rmse_bound(scene: &str, method: AoMethod) -> f64 {
    match (scene, method) {
        // Crytek SSAO estimates the fraction of a ball inside matter, not the visibility of
        // rays: the least accurate method by construction.
        ("spheres", AoMethod::Ssao) => 0.10,        // measured 0.0810
        ("spheres", AoMethod::SsaoNormal) => 0.037, // measured 0.0304
        ("spheres", AoMethod::Hbao) => 0.044,       // measured 0.0352
        ("spheres", AoMethod::Gtao) => 0.042,       // measured 0.0331
        ("cornell", AoMethod::Ssao) => 0.15,        // measured 0.1192
        ("cornell", AoMethod::SsaoNormal) => 0.061, // measured 0.0483
        ("cornell", AoMethod::Hbao) => 0.067,       // measured 0.0532
        ("cornell", AoMethod::Gtao) => 0.065,       // measured 0.0515
        _ => unreachable!("no bound for {scene} {}", method.name()),
    }
}

#[test]
fn error_against_the_reference_is_bounded() {
    let v = Validated::new();
    let mut failures = Vec::new();
    for name in ["spheres", "cornell"] {
        let b = scene(name);
        let r = reference(&b, MEASURE);
        let mut view = View::new(&v.gpu, &b.scene, &b.camera, MEASURE, 4, true);
        // The RMSE of an image of 1s (no occlusion at all, what a placeholder kernel writes):
        // every bound must be well below it, or it would not tell a kernel from no kernel.
        let unoccluded = rmse(&vec![1.0; r.ao.len()], &r);
        println!("{name}: RMSE of AO = 1 everywhere {unoccluded:.4}");
        for method in AoMethod::ALL {
            let ao = view.ao(&v.gpu, &AoSettings::new(method, Preset::Medium, b.radius));
            let e = rmse(&ao, &r);
            let bound = rmse_bound(name, method);
            println!(
                "{name} {}: RMSE {e:.4} (bound {bound}, reference mean stderr {:.4})",
                method.name(),
                r.mean_stderr
            );
            if e.is_nan() || e > bound {
                failures.push(format!("{name} {}: RMSE {e:.4} > {bound}", method.name()));
            }
            if bound > 0.75 * unoccluded {
                failures.push(format!(
                    "{name} {}: bound {bound} is not below 3/4 of the RMSE of no AO ({unoccluded:.4})",
                    method.name()
                ));
            }
        }
    }
    v.finish();
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The multi-layer target: on `halo` and `thin`, K = 4 cuts the RMSE of the same
/// method with K = 1 by at least 30%, and the edge-band RMSE by at least as much.
const LAYER_GAIN: f64 = 0.30;

#[test]
fn layers_remove_the_halo_and_thin_occluder_errors() {
    let v = Validated::new();
    let mut failures = Vec::new();
    for (name, layers_at_centre) in [("halo", 3), ("thin", 7)] {
        let b = scene(name);
        let r = reference(&b, MEASURE);
        let mut one = View::new(&v.gpu, &b.scene, &b.camera, MEASURE, 1, true);
        let mut four = View::new(&v.gpu, &b.scene, &b.camera, MEASURE, 4, true);
        let e_ones = error_metrics(&vec![1.0; r.ao.len()], &r).expect("metrics");
        println!(
            "{name}: RMSE of AO = 1 everywhere {:.4}, reference mean stderr {:.4}",
            e_ones.rmse, r.mean_stderr
        );
        for method in AoMethod::ALL {
            let s = AoSettings::new(method, Preset::Medium, b.radius);
            let m1 = error_metrics(&one.ao(&v.gpu, &s), &r).expect("metrics");
            let m4 = error_metrics(&four.ao(&v.gpu, &s), &r).expect("metrics");
            assert_eq!(
                four.layers_covered(),
                4.min(layers_at_centre),
                "{name}: layers with coverage"
            );
            let (edge1, edge4) = (m1.edge_rmse.unwrap_or(f64::NAN), m4.edge_rmse.unwrap_or(f64::NAN));
            println!(
                "{name} {}: RMSE K=1 {:.4}, K=4 {:.4} ({:+.0}%); edge band {edge1:.4} -> {edge4:.4} ({:+.0}%)",
                method.name(),
                m1.rmse,
                m4.rmse,
                100.0 * (m4.rmse / m1.rmse - 1.0),
                100.0 * (edge4 / edge1 - 1.0)
            );
            // The margin must stand out of the reference's noise: an RMSE is only meaningful
            // above about twice the reference's mean standard error (`reference::rmse_below_noise_floor`), so
            // that noise must be well below the margin itself.
            let margin = LAYER_GAIN * m1.rmse;
            // Written so that NaN counts as failing.
            let above_noise = 4.0 * f64::from(r.mean_stderr) < margin;
            if !above_noise {
                failures.push(format!(
                    "{name} {}: margin {margin:.4} is not 4x the reference's stderr {:.4}: raise its rays",
                    method.name(),
                    r.mean_stderr
                ));
            }
            let required = 1.0 - LAYER_GAIN;
            // False for NaN too.
            let gained = |k1: f64, k4: f64| k4 <= required * k1;
            if !gained(m1.rmse, m4.rmse) || !gained(edge1, edge4) {
                failures.push(format!(
                    "{name} {}: K=4 RMSE {:.4} / edge {edge4:.4} not {:.0}% below K=1 {:.4} / {edge1:.4}",
                    method.name(),
                    m4.rmse,
                    100.0 * (1.0 - required),
                    m1.rmse
                ));
            }
        }
    }
    v.finish();
    assert!(failures.is_empty(), "{failures:#?}");
}

// ---------------------------------------------------------------------------------------------
// The blur

/// Two camera-facing quads side by side, the right one 1.5 further away (a 30% depth step at
/// the centre column), filling the frame.
fn step_edge_scene() -> (Scene, Camera) {
    let near = quad_mesh(Vec3::new(-2.0, 0.0, 0.0), Vec3::X * 2.0, Vec3::Y * 3.0);
    let far = quad_mesh(Vec3::new(2.5, 0.0, -1.5), Vec3::X * 2.5, Vec3::Y * 3.5);
    let scene = Scene {
        meshes: vec![near, far],
        nodes: (0..2)
            .map(|mesh| Node {
                mesh,
                world_from_object: DMat4::IDENTITY,
            })
            .collect(),
    };
    let camera = Camera::look_at(
        Vec3::new(0.0, 0.0, 5.0),
        Vec3::ZERO,
        Vec3::Y,
        Projection::Perspective {
            fov_y_rad: 50f32.to_radians(),
            near: 0.5,
            far: 20.0,
            depth: DepthMode::Standard,
        },
    );
    (scene, camera)
}

/// The separable Gaussian the blur must reduce to where every neighbour either lies on the
/// centre's own camera-facing plane (depth and normal weights 1) or across a depth edge
/// (weight 0): horizontal then vertical, each normalised, the centre weight 1, the window cut
/// at the image border. `same(a, b)` says whether pixels a and b lie on the same plane.
fn ideal_blur(
    img: &[f32],
    (w, h): (u32, u32),
    settings: &BlurSettings,
    same: impl Fn(usize, usize) -> bool,
) -> Vec<f32> {
    let r = settings.radius_px as i64;
    let sigma = settings.sigma_px() as f64;
    let pass = |src: &[f32], (dx, dy): (i64, i64)| -> Vec<f32> {
        (0..(w * h) as usize)
            .map(|i| {
                let (x, y) = ((i as u32 % w) as i64, (i as u32 / w) as i64);
                let (mut sum, mut weights) = (0.0f64, 0.0f64);
                for k in -r..=r {
                    let (qx, qy) = (x + k * dx, y + k * dy);
                    if qx < 0 || qy < 0 || qx >= w as i64 || qy >= h as i64 {
                        continue;
                    }
                    let j = (qy * w as i64 + qx) as usize;
                    if !same(i, j) {
                        continue;
                    }
                    let wt = (-((k * k) as f64) / (2.0 * sigma * sigma)).exp();
                    sum += wt * src[j] as f64;
                    weights += wt;
                }
                (sum / weights) as f32
            })
            .collect()
    };
    pass(&pass(img, (1, 0)), (0, 1))
}

/// Mean and variance of `img` over the pixels where `take` holds.
fn stats(img: &[f32], take: impl Fn(usize) -> bool) -> (f64, f64) {
    let v: Vec<f64> = (0..img.len())
        .filter(|&i| take(i))
        .map(|i| img[i] as f64)
        .collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (
        mean,
        v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / v.len() as f64,
    )
}

/// Variance of `img` about its column means over the pixels where `take` holds: the noise along
/// the edge, without the occlusion's fall-off across it (which a blur keeps, by design).
fn within_column_variance(img: &[f32], w: u32, take: impl Fn(usize) -> bool) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for x in 0..w {
        let col: Vec<f64> = (0..img.len())
            .filter(|&i| i as u32 % w == x && take(i))
            .map(|i| img[i] as f64)
            .collect();
        let mean = col.iter().sum::<f64>() / col.len().max(1) as f64;
        sum += col.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>();
        count += col.len();
    }
    sum / count.max(1) as f64
}

/// Largest |a - b|; +inf if any difference is NaN (f32::max would skip it).
fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, |m, d| if d.is_nan() { f32::INFINITY } else { m.max(d) })
}

/// Agreement of the GPU blur with the ideal one: f32 arithmetic in a different order, and the
/// half-float normals, whose dot product on one plane is 1 to ~1e-3 (cos^8 of it ~0.99).
const IDEAL_BLUR_TOLERANCE: f32 = 2e-3;

#[test]
fn blur_keeps_a_rendered_depth_edge_and_reduces_noise() {
    let v = Validated::new();
    let (scene, camera) = step_edge_scene();
    let size = (64, 48);
    let edge = size.0 / 2;
    let near_side = |i: usize| (i as u32 % size.0) < edge;
    let settings = BlurSettings::default();
    let mut failures = Vec::new();
    // Crytek SSAO on a depth-only G-buffer (the blur has no normals) and the normal-oriented
    // kernel with normals. With one open quad in front of the other (infinite assumed
    // thickness), the far quad is occluded in a noisy band next to the edge; the near quad is 1.
    for (method, normals) in [(AoMethod::Ssao, false), (AoMethod::SsaoNormal, true)] {
        let mut view = View::new(&v.gpu, &scene, &camera, size, 4, normals);
        let mut s = AoSettings::new(method, Preset::Low, 0.5);
        let raw = view.ao(&v.gpu, &s);
        let layer = view.layer0(&v.gpu);
        let on_near_quad = |i: usize| layer.depth[i] < 5.5;
        assert!(
            (0..layer.depth.len()).all(|i| on_near_quad(i) == near_side(i)),
            "the step lies at column {edge}"
        );
        s.blur = Some(settings);
        let blurred = view.ao(&v.gpu, &s);
        let ideal = ideal_blur(&raw, size, &settings, |a, b| on_near_quad(a) == on_near_quad(b));
        // What a blur that ignored depth would give: the test must be able to tell.
        let crossing = ideal_blur(&raw, size, &settings, |_, _| true);
        let label = method.name();
        let diff = max_abs_diff(&blurred, &ideal);
        let crossing_diff = max_abs_diff(&crossing, &ideal);
        // The band where the far quad is occluded: within the blur's reach of the edge.
        let band = |i: usize| (i as u32 % size.0).abs_diff(edge) <= 2 * settings.radius_px;
        let (near_raw, _) = stats(&raw, |i| near_side(i) && band(i));
        let (near_blur, _) = stats(&blurred, |i| near_side(i) && band(i));
        let (far_raw, _) = stats(&raw, |i| !near_side(i) && band(i));
        let (far_blur, _) = stats(&blurred, |i| !near_side(i) && band(i));
        let far_raw_var = within_column_variance(&raw, size.0, |i| !near_side(i) && band(i));
        let far_blur_var = within_column_variance(&blurred, size.0, |i| !near_side(i) && band(i));
        println!(
            "step edge {label}: max |blur - ideal| {diff:.5} (a depth-blind blur: {crossing_diff:.3}); \
             near band mean {near_raw:.4} -> {near_blur:.4}, far band mean {far_raw:.4} -> {far_blur:.4}, \
             noise variance {far_raw_var:.5} -> {far_blur_var:.5}"
        );
        if diff > IDEAL_BLUR_TOLERANCE {
            failures.push(format!(
                "{label}: blur differs from the ideal edge-stopping blur by {diff}"
            ));
        }
        if crossing_diff <= 20.0 * IDEAL_BLUR_TOLERANCE {
            failures.push(format!(
                "{label}: the scene cannot tell a crossing blur ({crossing_diff})"
            ));
        }
        // Side means: the near side keeps its 1; the far band's mean moves only by what the
        // blur pulls in from the far quad's unoccluded rest.
        if !((near_blur - near_raw).abs() <= 1e-3 && (far_blur - far_raw).abs() <= 0.02) {
            failures.push(format!(
                "{label}: side means moved: near {near_raw:.4} -> {near_blur:.4}, far {far_raw:.4} -> {far_blur:.4}"
            ));
        }
        if !(far_blur_var <= 0.25 * far_raw_var && far_raw_var > 0.0) {
            failures.push(format!(
                "{label}: variance {far_raw_var} -> {far_blur_var}, not a quarter"
            ));
        }
    }
    v.finish();
    assert!(failures.is_empty(), "{failures:#?}");
}

/// A deterministic noise value in [-1, 1) for pixel i (a 32-bit integer hash).
fn noise(i: usize) -> f32 {
    let mut v = (i as u32).wrapping_mul(0x9e37_79b9) ^ 0x85eb_ca6b;
    v ^= v >> 16;
    v = v.wrapping_mul(0x7feb_352d);
    v ^= v >> 15;
    (v >> 8) as f32 / (1u32 << 23) as f32 - 1.0
}

#[test]
fn blur_keeps_a_synthetic_depth_edge_and_reduces_noise() {
    // Noisy AO of different means on two halves at view depths 5 and 5.5 (a 10% step, twice
    // the metrics' edge threshold), one sky column; the blur alone, without normals.
    let v = Validated::new();
    let gpu = &v.gpu;
    let (w, h) = (40u32, 24u32);
    let edge = w / 2;
    let column = |i: usize| i as u32 % w;
    let sky = |i: usize| column(i) == w - 1;
    let left = |i: usize| column(i) < edge;
    let (left_mean, right_mean, amplitude) = (0.3f32, 0.8f32, 0.15f32);
    let depth: Vec<f32> = (0..(w * h) as usize)
        .map(|i| {
            if sky(i) {
                f32::INFINITY
            } else if left(i) {
                5.0
            } else {
                5.5
            }
        })
        .collect();
    let raw: Vec<f32> = (0..(w * h) as usize)
        .map(|i| {
            if sky(i) {
                1.0
            } else {
                (if left(i) { left_mean } else { right_mean }) + amplitude * noise(i)
            }
        })
        .collect();
    let settings = BlurSettings::default();
    let blurred = {
        let blur = BlurPass::new(gpu).expect("blur pipeline");
        let usage =
            vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_SRC;
        let ao = gpu.upload_image_f32(&raw, w, h, usage, "ao").expect("upload");
        let depth_image = gpu
            .upload_image_f32(&depth, w, h, vk::ImageUsageFlags::SAMPLED, "depth")
            .expect("upload");
        let scratch = Image::new(
            gpu,
            &ImageDesc {
                format: vk::Format::R32_SFLOAT,
                width: w,
                height: h,
                layers: 1,
                usage: SCRATCH_USAGE,
            },
            "scratch",
        )
        .expect("scratch");
        let targets = BlurTargets {
            ao: &ao,
            scratch: &scratch,
            // The depth is the image's own size: no border.
            guard_px: 0,
            depth: &depth_image,
            normal: None,
        };
        let (_, camera) = step_edge_scene();
        gpu.submit_once(|rec| blur.record(rec, &targets, &camera, &settings))
            .expect("blur");
        gpu.read_image_f32(&ao, 0).expect("readback")
    };
    let ideal = ideal_blur(&raw, (w, h), &settings, |a, b| {
        !sky(a) && !sky(b) && left(a) == left(b)
    });
    // Sky stays 1 (the ideal blur has no weights there at all).
    let ideal: Vec<f32> = ideal
        .iter()
        .enumerate()
        .map(|(i, v)| if sky(i) { 1.0 } else { *v })
        .collect();
    let diff = max_abs_diff(&blurred, &ideal);
    let mut report = vec![format!("max |blur - ideal| {diff:.5}")];
    let mut ok =
        diff <= IDEAL_BLUR_TOLERANCE && (0..raw.len()).filter(|&i| sky(i)).all(|i| blurred[i] == 1.0);
    for (side, mean, take) in [
        ("left", left_mean, &(|i: usize| left(i)) as &dyn Fn(usize) -> bool),
        ("right", right_mean, &|i: usize| !left(i) && !sky(i)),
    ] {
        let (raw_mean, raw_var) = stats(&raw, take);
        let (blur_mean, blur_var) = stats(&blurred, take);
        // The two columns next to the edge: a crossing blur pulls them towards the other side.
        let (edge_mean, _) = stats(&blurred, |i| {
            take(i) && column(i) + 2 >= edge && column(i) <= edge + 1
        });
        report.push(format!(
            "{side}: mean {raw_mean:.4} -> {blur_mean:.4} (edge columns {edge_mean:.4}), variance {raw_var:.5} -> {blur_var:.5}"
        ));
        ok &= (blur_mean - raw_mean).abs() <= 0.01 && (edge_mean - mean as f64).abs() <= 0.03;
        ok &= blur_var <= 0.25 * raw_var;
    }
    println!("synthetic edge: {}", report.join("; "));
    v.finish();
    assert!(ok, "synthetic edge: {}", report.join("; "));
}
