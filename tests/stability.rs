//! Numerical stability on lavapipe, validated (synchronization validation on; any message fails
//! a test): the whole pipeline at the edges of its input range.
//!
//! Every case checks that each output is finite and in [0, 1]; where a reference exists, that
//! the error stays within a bound the case derives or measures; where two set-ups must agree,
//! that they do; and that validation stayed silent. The cases:
//!
//! - depth range: near/far 1e-4 / 1e6 in standard, reversed and reversed-infinite depth;
//! - far from the origin: the scene and the camera translated by 1e5 and 1e7, rendered through
//!   the camera-relative path (`Scene::flatten_relative`, `WorldCamera::relative_to`);
//! - radius: 1e-5 and 1e4 times the scene size (below one pixel, beyond the screen);
//! - grazing: a plane seen at 89.9 degrees from its normal, and `grazing` to the horizon;
//! - degenerate geometry: zero-area and duplicated triangles, zero and NaN normals, NaN and
//!   infinite positions;
//! - sizes: 1x1, 2x3, 4097x3 and the device's limit;
//! - sample counts at both ends, temporal history weights 0 and 1;
//! - the camera inside a closed box, geometry in front of the near plane;
//! - orthographic projection for every method.
//!
//! Images are small (at most 64x48 outside the size cases) and references use 128-256 rays,
//! so the file runs in well under a minute in the debug profile. Every measured number is
//! printed (`-- --nocapture`); README.md ("Numerical stability") tabulates them.
#![cfg(feature = "reference")]

mod common;

use common::frames::{layers_desc, read_ao, Frames};
use common::Validated;
use glam::{DMat4, DVec3, Vec3};
use layered_ao::ao::{AoError, AoMethod, AoSettings, Preset, MAX_SAMPLES_PER_PIXEL};
use layered_ao::camera::{Camera, DepthMode, Projection, WorldCamera};
use layered_ao::peel::{max_size_px, DepthPeeler, GpuMesh, LayeredGBuffer, PeelError, PeelSettings};
use layered_ao::pipeline::{AoPipeline, FrameInputs, PipelineDesc, PipelineError, Resolution, Source};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{compute_reference, error_metrics, ReferenceImage, ReferenceSettings};
use layered_ao::scene::builtin::{builtin, quad_mesh, BuiltinScene};
use layered_ao::scene::{FlatMesh, GeometryError, Mesh, Node, Scene};
use layered_ao::temporal::TemporalSettings;
use layered_ao::vk::VkError;
use std::cell::RefCell;

/// The size of most cases: enough pixels for creases and contact to span several of them, few
/// enough that a reference of [`RAYS`] rays takes a fraction of a second.
const SIZE: (u32, u32) = (64, 48);
/// Rays per pixel of the references where an RMSE is bounded: the mean standard error on
/// `cornell` is then ~0.013, below every RMSE difference the bounds allow. Cases that only
/// compare two references of the same pixels use 128.
const RAYS: u32 = 256;
/// Layers peeled everywhere (cornell has at most 3).
const LAYERS: u32 = 4;

/// A validated GPU with the host-driven peel, whose G-buffers every case hands to one
/// [`AoPipeline`] as a caller's layers (`InputDesc::Layers`): the kernels see exactly the
/// layers the peel found.
struct Rig {
    v: Validated,
    peeler: DepthPeeler,
    frames: RefCell<Frames>,
}

impl Rig {
    fn new() -> Self {
        let v = Validated::new();
        let peeler = DepthPeeler::new(&v.gpu).expect("peeling pipelines");
        Self {
            v,
            peeler,
            frames: RefCell::new(Frames::new()),
        }
    }

    fn peel(&self, mesh: &FlatMesh, camera: &Camera, (w, h): (u32, u32)) -> LayeredGBuffer {
        self.try_peel(mesh, camera, (w, h)).expect("peel")
    }

    fn try_peel(
        &self,
        mesh: &FlatMesh,
        camera: &Camera,
        (w, h): (u32, u32),
    ) -> Result<LayeredGBuffer, PeelError> {
        let gpu_mesh = GpuMesh::upload(&self.v.gpu, mesh)?;
        self.peeler.peel(
            &self.v.gpu,
            &gpu_mesh,
            camera,
            w,
            h,
            &PeelSettings {
                max_layers: LAYERS,
                ..Default::default()
            },
        )
    }

    /// The AO of a frame of `g` in `resolution`, or the pipeline's refusal.
    fn try_ao(
        &self,
        g: &LayeredGBuffer,
        camera: &Camera,
        settings: &AoSettings,
        resolution: Resolution,
    ) -> Result<Vec<f32>, PipelineError> {
        let view = g.view();
        let desc = PipelineDesc {
            resolution,
            ..layers_desc(&view, settings)
        };
        let mut frames = self.frames.borrow_mut();
        let p = frames.render(
            &self.v.gpu,
            &desc,
            &FrameInputs::new(camera, Source::Layers(&view)),
        )?;
        Ok(read_ao(&self.v.gpu, p))
    }

    fn ao(&self, g: &LayeredGBuffer, camera: &Camera, settings: &AoSettings) -> Vec<f32> {
        self.try_ao(g, camera, settings, Resolution::Full).expect("AO")
    }

    fn dual_ao(&self, g: &LayeredGBuffer, camera: &Camera, settings: &AoSettings) -> Vec<f32> {
        self.try_ao(g, camera, settings, Resolution::dual())
            .expect("dual AO")
    }

    /// Layer-0 linear view depth (+inf for sky).
    fn depth0(&self, g: &LayeredGBuffer) -> Vec<f32> {
        g.read_layer(&self.v.gpu, 0).expect("layer 0").depth
    }

    fn finish(self) {
        drop((self.peeler, self.frames));
        self.v.finish();
    }
}

fn scene(name: &str) -> BuiltinScene {
    builtin(name).unwrap_or_else(|| panic!("built-in scene {name}"))
}

fn reference(mesh: &FlatMesh, camera: &Camera, (w, h): (u32, u32), radius: f32, rays: u32) -> ReferenceImage {
    compute_reference(
        mesh,
        &RayCaster::new(mesh),
        camera,
        w,
        h,
        &ReferenceSettings::new(radius, rays),
    )
    .expect("reference")
}

fn rmse(ao: &[f32], r: &ReferenceImage) -> f64 {
    error_metrics(ao, r).expect("metrics").rmse
}

/// Pixels that are not finite or outside [0, 1].
fn out_of_range(ao: &[f32]) -> usize {
    ao.iter()
        .filter(|a| !(a.is_finite() && (0.0..=1.0).contains(*a)))
        .count()
}

/// Largest |a - b| (+inf if a difference is NaN: `f32::max` would skip it).
fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, |m, d| if d.is_nan() { f32::INFINITY } else { m.max(d) })
}

fn mean_abs_diff(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs() as f64).sum::<f64>() / a.len().max(1) as f64
}

/// Collects failures so that one run reports every broken case, not only the first.
#[derive(Default)]
struct Failures(Vec<String>);

impl Failures {
    fn check(&mut self, ok: bool, what: impl FnOnce() -> String) {
        if !ok {
            self.0.push(what());
        }
    }

    /// Every value finite and in [0, 1].
    fn in_range(&mut self, label: &str, ao: &[f32]) {
        let bad = out_of_range(ao);
        self.check(bad == 0, || format!("{label}: {bad} values not finite in [0, 1]"));
    }

    #[track_caller]
    fn assert_none(self) {
        assert!(self.0.is_empty(), "{:#?}", self.0);
    }
}

fn perspective(fov_y_deg: f32, near: f32, far: f32, depth: DepthMode) -> Projection {
    Projection::Perspective {
        fov_y_rad: fov_y_deg.to_radians(),
        near,
        far,
        depth,
    }
}

/// The scene's camera with another projection.
fn with_projection(camera: &Camera, projection: Projection) -> Camera {
    Camera {
        view_from_world: camera.view_from_world,
        projection,
    }
}

// ---------------------------------------------------------------------------------------------
// Depth range

#[test]
fn extreme_depth_range_in_every_depth_mode() {
    let rig = Rig::new();
    let b = scene("cornell");
    let flat = b.scene.flatten();
    let (near, far) = (1e-4f32, 1e6f32);
    let modes = [
        DepthMode::Standard,
        DepthMode::Reversed,
        DepthMode::ReversedInfinite,
    ];
    let cameras = modes.map(|m| with_projection(&b.camera, perspective(50.0, near, far, m)));
    let buffers = cameras.each_ref().map(|c| rig.peel(&flat, c, SIZE));
    let depths = buffers.each_ref().map(|g| rig.depth0(g));
    let mut f = Failures::default();
    let used = buffers.each_ref().map(|g| g.layers_used());
    println!("depth range: layers used std/rev/inf {used:?}");
    f.check(used[0] == used[1] && used[1] == used[2], || {
        format!("layers used {used:?}")
    });

    // Coverage is the same in every mode: x, y and w of the clip position do not depend on
    // the depth mapping, so the same pixels are covered.
    for k in 1..3 {
        let differ = depths[0]
            .iter()
            .zip(&depths[k])
            .filter(|(a, b)| a.is_infinite() != b.is_infinite())
            .count();
        f.check(differ == 0, || {
            format!("{:?}: coverage differs at {differ} px", modes[k])
        });
    }
    // Reversed and reversed-infinite: z = n/d (times f/(f-n) = 1 + 1e-10, which f32 rounds
    // away) is a float with full relative precision at every depth, so both hardware tests
    // pick the same fragment and the stored linear depth (the interpolated view z, identical in
    // both) agrees to the bit.
    let rev_inf = max_abs_diff(&finite(&depths[1]), &finite(&depths[2]));
    println!("depth range: layer 0 reversed vs infinite: max |dd| {rev_inf:e}");
    f.check(rev_inf == 0.0, || {
        format!("reversed vs infinite layer 0 differs by {rev_inf}")
    });
    // Standard: z = f/(f-n) (1 - n/d) ~ 1 - n/d, stored in D32 whose spacing below 1 is 2^-24.
    // One z step is d^2/n * 2^-24 of view depth (0.0095 units at d = 4, 0.038 at d = 8 for
    // n = 1e-4): two surfaces closer than that get the same z and the test may keep either,
    // so the stored depth may be off by up to a few steps. The bound is 4 steps: the z of each
    // of the two competing fragments is rounded once (vertex transform and interpolation),
    // the z-buffer rounds once more, and one step of margin.
    let (mut worst, mut differing) = (0.0f32, 0usize);
    for (s, r) in depths[0].iter().zip(&depths[1]) {
        if s.is_infinite() || r.is_infinite() {
            continue;
        }
        let step = r * r / near * 2f32.powi(-24);
        let ratio = (s - r).abs() / step;
        differing += (s != r) as usize;
        worst = worst.max(ratio);
    }
    let max_std = max_abs_diff(&finite(&depths[0]), &finite(&depths[1]));
    println!(
        "depth range: layer 0 standard vs reversed: {differing} px differ, max |dd| {max_std:e} \
         = {worst:.2} z-steps (bound 4)"
    );
    f.check(worst <= 4.0, || {
        format!("standard vs reversed: {worst} z-steps apart")
    });

    // AO. A kernel reads only the layers and the image-space projection (tan of the half field
    // of view), never near or far, so the AO follows the G-buffer: bit-identical between
    // reversed and infinite, and between standard and reversed differing only around the
    // pixels whose depth differs.
    let r = reference(&flat, &cameras[1], SIZE, b.radius, RAYS);
    println!("depth range: reference mean stderr {:.4}", r.mean_stderr);
    let default_g = rig.peel(&flat, &b.camera, SIZE);
    for method in AoMethod::ALL {
        let s = AoSettings::new(method, Preset::Medium, b.radius);
        let ao: Vec<Vec<f32>> = buffers
            .iter()
            .zip(&cameras)
            .map(|(g, c)| rig.ao(g, c, &s))
            .collect();
        let base = rig.ao(&default_g, &b.camera, &s);
        let e: Vec<f64> = ao.iter().map(|a| rmse(a, &r)).collect();
        let e_default = rmse(&base, &r);
        let d_rev_inf = max_abs_diff(&ao[1], &ao[2]);
        let d_std_rev = mean_abs_diff(&ao[0], &ao[1]);
        let d_std_rev_max = max_abs_diff(&ao[0], &ao[1]);
        println!(
            "depth range {}: RMSE std {:.4} rev {:.4} inf {:.4} (default near 2 / far 10: {e_default:.4}); \
             rev vs inf max |dAO| {d_rev_inf:e}; std vs rev mean |dAO| {d_std_rev:.2e} max {d_std_rev_max:.4}",
            method.name(),
            e[0],
            e[1],
            e[2]
        );
        for (k, a) in ao.iter().enumerate() {
            f.in_range(&format!("depth range {} {:?}", method.name(), modes[k]), a);
        }
        f.check(d_rev_inf == 0.0, || {
            format!(
                "{}: reversed vs infinite AO differs by {d_rev_inf}",
                method.name()
            )
        });
        // Standard depth changes the G-buffer only where two surfaces lie within a few z-steps
        // (under 1% of the pixels here): the mean AO difference stays below 2e-3.
        f.check(d_std_rev < 2e-3, || {
            format!("{}: standard vs reversed mean |dAO| {d_std_rev}", method.name())
        });
        // The extreme range must not cost accuracy: each mode's RMSE within 0.005 (under half
        // the reference's mean standard error, printed above) of the default projection's.
        for (k, ek) in e.iter().enumerate() {
            f.check((ek - e_default).abs() <= 0.005, || {
                format!(
                    "{} {:?}: RMSE {ek:.4} vs {e_default:.4} with the default projection",
                    method.name(),
                    modes[k]
                )
            });
        }
    }
    drop((buffers, default_g));
    rig.finish();
    f.assert_none();
}

/// The finite entries of a depth image (sky is +inf in both images of a comparison, which
/// [`max_abs_diff`] would turn into NaN).
fn finite(d: &[f32]) -> Vec<f32> {
    d.iter().map(|&x| if x.is_finite() { x } else { 0.0 }).collect()
}

// ---------------------------------------------------------------------------------------------
// Far from the origin

/// `cornell` baked into one mesh (its own f32 flatten at the origin) placed by a single node
/// translation of `offset`. The offsets used are not representable in f32 (1e7 + 0.3 would
/// round to 1e7): node transforms are f64, so the placement is exact and the relative path
/// below must reproduce the origin's mesh bit for bit.
fn translated_cornell(b: &BuiltinScene, offset: f64) -> Scene {
    let flat = b.scene.flatten();
    Scene {
        meshes: vec![Mesh {
            positions: flat.positions,
            normals: flat.normals,
            indices: flat.indices,
            albedo: Mesh::DEFAULT_ALBEDO,
        }],
        nodes: vec![Node {
            mesh: 0,
            world_from_object: DMat4::from_translation(DVec3::splat(offset)),
        }],
    }
}

/// A view of `cornell` from above and to the side, so that the view matrix is a real rotation
/// (the builtin camera looks straight down -Z, where f32 and f64 round alike), moved by
/// `offset` (eye and target).
fn translated_camera(b: &BuiltinScene, offset: f64) -> WorldCamera {
    let o = DVec3::splat(offset);
    WorldCamera::look_at(
        DVec3::new(1.3, 2.7, 6.2) + o,
        DVec3::new(-0.4, 1.1, 0.0) + o,
        DVec3::Y,
        b.camera.projection,
    )
}

#[test]
fn far_from_the_origin_matches_the_origin() {
    let rig = Rig::new();
    let b = scene("cornell");
    let mut f = Failures::default();
    // The plain f32 path at the origin: what every other test renders.
    let plain_mesh = b.scene.flatten();
    let origin_view = translated_camera(&b, 0.0);
    let plain_cam = Camera::look_at(
        origin_view.eye.as_vec3(),
        origin_view.target.as_vec3(),
        Vec3::Y,
        origin_view.projection,
    );
    let plain_g = rig.peel(&plain_mesh, &plain_cam, SIZE);
    let plain_depth = rig.depth0(&plain_g);
    let settings = AoMethod::ALL.map(|m| AoSettings::new(m, Preset::Medium, b.radius));
    let plain_ao = settings.each_ref().map(|s| rig.ao(&plain_g, &plain_cam, s));
    let r_plain = reference(&plain_mesh, &plain_cam, SIZE, b.radius, 128);

    // The camera-relative path at the origin, the baseline of the bit-identity checks.
    let at = |offset: f64| {
        let world = translated_camera(&b, offset);
        let mesh = translated_cornell(&b, offset).flatten_relative(world.eye);
        (world.relative_to(world.eye), mesh)
    };
    let (cam0, mesh0) = at(0.0);
    let g0 = rig.peel(&mesh0, &cam0, SIZE);
    let depth0 = rig.depth0(&g0);
    let ao0 = settings.each_ref().map(|s| rig.ao(&g0, &cam0, s));
    // Relative vs plain at the origin: the same geometry rounded differently (vertices
    // relative to the eye instead of the world origin, a rotation-only view matrix), so the
    // depths agree to f32 rounding (relative 1e-6) and the AO to what that moves.
    let dd = max_rel_diff(&depth0, &plain_depth);
    println!("far: relative vs plain at the origin: layer 0 max relative |dd| {dd:.2e}");
    f.check(dd < 1e-5, || format!("relative vs plain depth {dd}"));
    for (k, s) in settings.iter().enumerate() {
        let d = max_abs_diff(&ao0[k], &plain_ao[k]);
        let m = mean_abs_diff(&ao0[k], &plain_ao[k]);
        println!(
            "far: relative vs plain at the origin {}: max |dAO| {d:.2e}, mean {m:.2e}",
            s.method.name()
        );
        // Rounding could flip a binary sample (a point just inside or outside a layer) at a
        // few pixels; the continuous kernels move by ulps: the mean stays below 1e-4.
        f.check(m < 1e-4, || {
            format!("{} relative vs plain mean |dAO| {m}", s.method.name())
        });
    }

    for offset in [1e5 + 0.3, 1e7 + 0.3] {
        let (cam, mesh) = at(offset);
        // With the eye as origin, the offset cancels in f64 up to its rounding of (offset +
        // coordinate): 2^-29 units at 1e7, 2^-36 at 1e5, far below the f32 spacing of the
        // relative coordinates (2^-21 at the 4-8 units between the eye and the room). So the
        // rounded mesh and camera the GPU sees are the origin's, bit for bit (a coordinate
        // within 2^-29 of an f32 rounding tie could flip one ulp; none does here)...
        f.check(mesh == mesh0, || {
            format!("{offset:e}: relative mesh differs from the origin's")
        });
        f.check(cam == cam0, || {
            format!("{offset:e}: relative camera differs from the origin's")
        });
        // ... and so is everything computed from them.
        let g = rig.peel(&mesh, &cam, SIZE);
        let depth = rig.depth0(&g);
        f.check(depth == depth0, || format!("{offset:e}: layer 0 differs"));
        for (k, s) in settings.iter().enumerate() {
            let ao = rig.ao(&g, &cam, s);
            f.in_range(&format!("far {offset:e} {}", s.method.name()), &ao);
            let d = max_abs_diff(&ao, &ao0[k]);
            let e = rmse(&ao, &r_plain);
            println!(
                "far {offset:e} {}: max |dAO| vs origin {d:e}, RMSE vs the origin's reference {e:.4} \
                 (plain path at the origin {:.4})",
                s.method.name(),
                rmse(&plain_ao[k], &r_plain)
            );
            f.check(d == 0.0, || {
                format!("far {offset:e} {}: AO differs by {d}", s.method.name())
            });
        }
        // The reference works in the same relative coordinates.
        let r = reference(&mesh, &cam, SIZE, b.radius, 128);
        let dr = max_abs_diff(&r.ao, &r_plain.ao);
        let mr = mean_abs_diff(&r.ao, &r_plain.ao);
        println!("far {offset:e}: reference vs the origin's: max |dk| {dr:.3}, mean {mr:.2e}");
        // Same rays (the seed is per pixel) on geometry equal to f32 rounding: a few rays flip
        // at creases; 128 rays make one flip 1/128 = 0.008.
        f.check(mr < 2e-3, || format!("far {offset:e}: reference mean |dk| {mr}"));

        // The naive path, for contrast: flattened to world space in f32 and viewed through an
        // f32 view matrix. At 1e7 the vertex spacing is 1 unit: the blocks' corners snap to
        // a 1-unit grid and the view matrix's translation (-R eye, ~1.7e7) cancels in f32, so
        // the layer-0 depth of most pixels is off by more than 1%. This guards the case
        // itself: were the naive path fine here, the checks above would prove nothing.
        let naive_scene = translated_cornell(&b, offset);
        let world = translated_camera(&b, offset);
        let naive_cam = Camera::look_at(
            world.eye.as_vec3(),
            world.target.as_vec3(),
            world.up.as_vec3(),
            world.projection,
        );
        let naive = rig.peel(&naive_scene.flatten(), &naive_cam, SIZE);
        let naive_depth = rig.depth0(&naive);
        // Pixels whose layer-0 depth is off by more than 1% (or that changed coverage).
        let naive_off = naive_depth
            .iter()
            .zip(&plain_depth)
            .filter(|(n, p)| {
                let both_sky = n.is_infinite() && p.is_infinite();
                // NaN-safe: a NaN depth counts as off.
                let close = (*n - *p).abs() <= 0.01 * *p;
                !both_sky && !close
            })
            .count();
        let naive_ao = rig.ao(&naive, &naive_cam, &settings[3]);
        let naive_dao = mean_abs_diff(&naive_ao, &plain_ao[3]);
        println!(
            "far {offset:e}: naive f32 path: {naive_off} of {} px off by > 1% in depth, gtao mean |dAO| {naive_dao:.3}",
            naive_depth.len()
        );
        f.in_range(&format!("far {offset:e} naive"), &naive_ao);
        if offset >= 1e7 {
            f.check(naive_off > naive_depth.len() / 10, || {
                format!("the naive path at {offset:e} is accurate ({naive_off} px off)")
            });
        }
    }
    drop((plain_g, g0));
    rig.finish();
    f.assert_none();
}

/// Largest |a - b| / |b| over pixels finite in both (0 where both are infinite).
fn max_rel_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            if x.is_infinite() && y.is_infinite() {
                0.0
            } else {
                let d = (x - y).abs() / y.abs();
                if d.is_nan() {
                    f32::INFINITY
                } else {
                    d
                }
            }
        })
        .fold(0.0, f32::max)
}

// ---------------------------------------------------------------------------------------------
// Radius

#[test]
fn radius_below_a_pixel_and_beyond_the_screen() {
    let rig = Rig::new();
    let b = scene("cornell");
    let flat = b.scene.flatten();
    let size_world = flat.bounds().diagonal();
    let g = rig.peel(&flat, &b.camera, SIZE);
    let mut f = Failures::default();
    // 1e-5 of the scene (7e-5 units) covers ~8e-4 px at the nearest depth (4.2, where a unit
    // is 0.5 * 48 / (tan 25 deg * 4.2) = 12 px): every kernel's early out must return exactly
    // 1. The reference agrees except where a pixel's surface point lies exactly on a crease
    // (k_A ~ 0.5 at any radius): at this size the four room creases that run into the
    // vanishing point pass through pixel centres along the image diagonals. Every reference
    // pixel below 1 must be such a point (within 1e-4 of two of the room's planes).
    let tiny = 1e-5 * size_world;
    let r_tiny = reference(&flat, &b.camera, SIZE, tiny, 128);
    let caster = RayCaster::new(&flat);
    let (mut on_crease, mut elsewhere) = (0, 0);
    for (i, &k) in r_tiny.ao.iter().enumerate() {
        if k < 1.0 {
            let (x, y) = (i as u32 % SIZE.0, i as u32 / SIZE.0);
            let ray = b.camera.primary_ray_world(x, y, SIZE.0, SIZE.1);
            let p = caster
                .nearest(ray.origin, ray.dir, b.camera.far())
                .map_or(Vec3::NAN, |h| h.position);
            let planes = [p.x + 2.0, p.x - 2.0, p.y, p.y - 4.0, p.z + 2.0];
            if planes.iter().filter(|d| d.abs() < 1e-4).count() >= 2 {
                on_crease += 1;
            } else {
                elsewhere += 1;
            }
        }
    }
    println!(
        "radius {tiny:.2e}: reference below 1 at {on_crease} px exactly on a room crease, {elsewhere} px elsewhere"
    );
    f.check(elsewhere == 0, || {
        format!("tiny-radius reference occluded at {elsewhere} px off the creases")
    });
    // 1e4 of the scene (6.9e4 units) is clamped to radius_px_max at every pixel: once
    // clamped, the world radius no longer enters any kernel, so 1e4 and 1e3 times the scene
    // must give the same image, bit for bit (a kernel that used the unclamped radius anywhere,
    // in a falloff, a thickness or a squared distance, would differ or overflow).
    let huge = 1e4 * size_world;
    for method in AoMethod::ALL {
        let name = method.name();
        let ao = rig.ao(&g, &b.camera, &AoSettings::new(method, Preset::Medium, tiny));
        f.in_range(&format!("radius tiny {name}"), &ao);
        let not_one = ao.iter().filter(|&&a| a != 1.0).count();
        println!("radius {tiny:.2e} {name}: {not_one} px not exactly 1");
        f.check(not_one == 0, || {
            format!("{name}: {not_one} px not 1 at a sub-pixel radius")
        });

        let mut s = AoSettings::new(method, Preset::Medium, huge);
        let ao_huge = rig.ao(&g, &b.camera, &s);
        s.radius = 1e3 * size_world;
        let ao_1e3 = rig.ao(&g, &b.camera, &s);
        // For comparison (printed): the clamp at the screen height instead of 256 px.
        s.radius_px_max = SIZE.1 as f32;
        let ao_screen = rig.ao(&g, &b.camera, &s);
        let default = rig.ao(&g, &b.camera, &AoSettings::new(method, Preset::Medium, b.radius));
        let mean = |a: &[f32]| a.iter().map(|&x| x as f64).sum::<f64>() / a.len() as f64;
        let d = max_abs_diff(&ao_huge, &ao_1e3);
        println!(
            "radius {huge:.2e} {name}: mean AO {:.4} (radius_px_max = screen height: {:.4}, default \
             radius: {:.4}); 1e4 vs 1e3 x scene max |dAO| {d:e}",
            mean(&ao_huge),
            mean(&ao_screen),
            mean(&default)
        );
        f.in_range(&format!("radius huge {name}"), &ao_huge);
        f.in_range(&format!("radius screen {name}"), &ao_screen);
        f.check(d == 0.0, || {
            format!("{name}: clamped radius depends on the world radius ({d})")
        });
        // Sane: a larger radius can only find more occluders (k_A is non-increasing in R), so
        // the clamped image is on average no brighter than at the default radius, allowing
        // 0.01 for the kernels' falloff, which is relative to the radius.
        f.check(mean(&ao_huge) <= mean(&default) + 0.01, || {
            format!(
                "{name}: huge radius brighter than the default ({} > {})",
                mean(&ao_huge),
                mean(&default)
            )
        });
    }
    drop(g);
    rig.finish();
    f.assert_none();
}

// ---------------------------------------------------------------------------------------------
// Grazing angles

#[test]
fn plane_at_89_9_degrees_has_no_self_occlusion() {
    let rig = Rig::new();
    // A 4000 x 4000 plane seen from 1 unit above it through a 0.1 degree field of view pitched
    // 0.1 degrees down: every row meets the plane between 89.85 and 89.95 degrees from its
    // normal, 380 to 1150 units away, with depth steps of 5 to 50 units from row to row.
    let plane = Scene {
        meshes: vec![quad_mesh(Vec3::ZERO, Vec3::Z * 2000.0, Vec3::X * 2000.0)],
        nodes: vec![Node {
            mesh: 0,
            world_from_object: DMat4::IDENTITY,
        }],
    };
    let flat = plane.flatten();
    let pitch = 0.1f32.to_radians();
    let eye = Vec3::new(0.0, 1.0, 1900.0);
    let camera = Camera::look_at(
        eye,
        eye + Vec3::new(0.0, -pitch.sin(), -pitch.cos()),
        Vec3::Y,
        perspective(0.1, 1.0, 5000.0, DepthMode::Reversed),
    );
    let g = rig.peel(&flat, &camera, SIZE);
    let depth = rig.depth0(&g);
    let covered = depth.iter().filter(|d| d.is_finite()).count();
    let mut f = Failures::default();
    f.check(covered == depth.len(), || {
        format!("plane covers {covered} of {} px", depth.len())
    });
    // A radius of 1 unit spans 24-72 px at these depths (27500 px at depth 1): well
    // resolvable, so the kernels do run rather than take their early out.
    let radius = 1.0;
    let r = reference(&flat, &camera, SIZE, radius, 128);
    let r_min = r.ao.iter().cloned().fold(1.0, f32::min);
    println!("plane at 89.9 deg: reference min k {r_min}");
    f.check(r_min == 1.0, || {
        format!("the reference sees occlusion on an open plane ({r_min})")
    });
    for method in AoMethod::ALL {
        for preset in [Preset::Low, Preset::High] {
            let ao = rig.ao(&g, &camera, &AoSettings::new(method, preset, radius));
            let label = format!("plane 89.9 {} {}", method.name(), preset.name());
            f.in_range(&label, &ao);
            let min = ao.iter().cloned().fold(1.0, f32::min);
            let mean = ao.iter().map(|&a| a as f64).sum::<f64>() / ao.len() as f64;
            println!("{label}: min AO {min:.4}, mean {mean:.5}");
            // No self-occlusion: an open plane is unoccluded. The depth of a neighbour on the
            // plane is reconstructed from f32 depth (relative error 6e-8) at 380-1150 units,
            // i.e. up to 1e-4 units off the receiver's tangent plane over a 1-unit radius,
            // an elevation of 1e-4 rad: that is what the bound allows (0.5% of k_A), far below
            // any angle bias.
            f.check(min >= 0.995, || format!("{label}: min AO {min}"));
        }
    }
    drop(g);
    rig.finish();
    f.assert_none();
}

#[test]
fn grazing_scene_to_the_horizon() {
    let rig = Rig::new();
    let b = scene("grazing");
    let flat = b.scene.flatten();
    let g = rig.peel(&flat, &b.camera, SIZE);
    let r = reference(&flat, &b.camera, SIZE, b.radius, RAYS);
    let (w, h) = SIZE;
    // The horizon row: the first row from the top with a non-sky pixel. The 4 rows from it
    // see the ground from 280 units in to 5.6 (at the centre column), where one row spans
    // 0.5 to 300 units of ground and the cubes at 12-48 units are one to four pixels tall:
    // their contact occlusion is below what any screen-space method resolves there, so these
    // rows are checked for range only (their RMSE is printed).
    let horizon = (0..h)
        .find(|&y| (0..w).any(|x| !r.sky[(y * w + x) as usize]))
        .expect("the ground is visible");
    let below = |i: usize| !r.sky[i] && (i as u32 / w) >= horizon + 4;
    let band = |i: usize| !r.sky[i] && (i as u32 / w) < horizon + 4;
    let mut f = Failures::default();
    let unoccluded = masked_rmse(&vec![1.0; r.ao.len()], &r, below);
    let centre = |y: u32| r.view_depth[(y * w + w / 2) as usize];
    println!(
        "grazing: horizon at row {horizon} (centre depth {:.0}), band ends at row {} (depth {:.1}); \
         RMSE of AO = 1 below the band {unoccluded:.4}",
        centre(horizon),
        horizon + 4,
        centre(horizon + 4)
    );
    for method in AoMethod::ALL {
        let ao = rig.ao(&g, &b.camera, &AoSettings::new(method, Preset::Medium, b.radius));
        f.in_range(&format!("grazing {}", method.name()), &ao);
        let e = masked_rmse(&ao, &r, below);
        let e_all = rmse(&ao, &r);
        let bound = grazing_bound(method);
        println!(
            "grazing {}: RMSE below the horizon band {e:.4} (bound {bound}), in the band {:.4}, all rows {e_all:.4}",
            method.name(),
            masked_rmse(&ao, &r, band)
        );
        f.check(e <= bound, || {
            format!("grazing {}: RMSE {e:.4} > {bound}", method.name())
        });
    }
    drop(g);
    rig.finish();
    f.assert_none();
}

/// RMSE bounds on `grazing` away from the horizon band: the RMSE measured on lavapipe (in the
/// comment) plus 25% (the margin of tests/ao.rs), but at least 0.01. The case guards against
/// what grazing angles break (self-occlusion bands, precision loss with distance, NaN), which
/// shows as errors of several 0.01 over whole rows; errors under 0.01 (2.5 levels of an 8-bit
/// AO buffer) are the kernels' accuracy, which tests/ao.rs bounds.
fn grazing_bound(method: AoMethod) -> f64 {
    match method {
        AoMethod::Ssao => 0.025,      // measured 0.0195
        AoMethod::SsaoNormal => 0.01, // measured 0.0026
        AoMethod::Hbao => 0.01,       // measured 0.0024
        AoMethod::Gtao => 0.01,       // measured 0.0023
    }
}

/// RMSE against the reference over the pixels where `take` holds.
fn masked_rmse(ao: &[f32], r: &ReferenceImage, take: impl Fn(usize) -> bool) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for (i, (&a, &k)) in ao.iter().zip(&r.ao).enumerate() {
        if take(i) {
            let e = a as f64 - k as f64;
            sum += e * e;
            n += 1;
        }
    }
    (sum / n.max(1) as f64).sqrt()
}

// ---------------------------------------------------------------------------------------------
// Degenerate geometry

/// Appends a triangle with the given corners (and a finite normal) to `mesh`.
fn push_triangle(mesh: &mut FlatMesh, corners: [Vec3; 3]) {
    let first = mesh.positions.len() as u32;
    mesh.positions.extend_from_slice(&corners);
    mesh.normals.extend_from_slice(&[Vec3::Z; 3]);
    mesh.indices.extend_from_slice(&[first, first + 1, first + 2]);
}

/// Replaces vertex normal `i` (given the clean one).
type NormalEdit = fn(usize, Vec3) -> Vec3;

/// Every layer's depth (with the facing in the sign) of a G-buffer, for exact comparisons.
fn all_layers(rig: &Rig, g: &LayeredGBuffer) -> Vec<Vec<f32>> {
    (0..g.layers_used())
        .map(|k| {
            let l = g.read_layer(&rig.v.gpu, k).expect("layer");
            l.depth
                .iter()
                .zip(&l.front_facing)
                .map(|(&d, &front)| if front { d } else { -d })
                .collect()
        })
        .collect()
}

#[test]
fn degenerate_triangles_and_normals() {
    let rig = Rig::new();
    let b = scene("cornell");
    let cam = &b.camera;
    let clean = b.scene.flatten();
    let settings = AoMethod::ALL.map(|m| AoSettings::new(m, Preset::Medium, b.radius));
    let g_clean = rig.peel(&clean, cam, SIZE);
    let layers_clean = all_layers(&rig, &g_clean);
    let ao_clean = settings.each_ref().map(|s| rig.ao(&g_clean, cam, s));
    let r_clean = reference(&clean, cam, SIZE, b.radius, 128);
    let mut f = Failures::default();

    // Zero-area triangles in view: all three corners equal (just in front of the back wall, and floating in
    // the room), two corners equal, three collinear corners (exactly, in f32: a slanted line
    // and one with its middle corner out of order). They cover no
    // pixel and can never be hit, so the G-buffer, the AO and the reference are unchanged, bit
    // for bit, and the ray caster leaves all five out.
    let mut zero = clean.clone();
    let (p, q) = (Vec3::new(0.0, 2.0, -1.9), Vec3::new(0.3, 1.5, 1.0));
    push_triangle(&mut zero, [p, p, p]);
    push_triangle(&mut zero, [q, q, q]);
    push_triangle(&mut zero, [q, q, p]);
    push_triangle(
        &mut zero,
        [
            Vec3::new(-1.0, 1.0, 1.0),
            Vec3::new(0.0, 1.5, 1.0),
            Vec3::new(1.0, 2.0, 1.0),
        ],
    );
    push_triangle(
        &mut zero,
        [
            Vec3::new(-1.0, 3.0, 0.5),
            Vec3::new(1.0, 3.0, 0.5),
            Vec3::new(0.0, 3.0, 0.5),
        ],
    );
    // Two copies of every triangle with their own (bit-equal) vertices: coincident surfaces
    // merge into one layer, and the depth test's tie keeps the first, so the result is again
    // the clean one, bit for bit.
    let mut twice = clean.clone();
    let n = clean.positions.len() as u32;
    twice.positions.extend_from_slice(&clean.positions);
    twice.normals.extend_from_slice(&clean.normals);
    twice.indices.extend(clean.indices.iter().map(|i| i + n));

    for (label, mesh, skipped) in [("zero-area", &zero, 5), ("duplicated", &twice, 0)] {
        let caster = RayCaster::new(mesh);
        f.check(caster.skipped_triangles() == skipped, || {
            format!(
                "{label}: ray caster skipped {} triangles",
                caster.skipped_triangles()
            )
        });
        let g = rig.peel(mesh, cam, SIZE);
        let layers = all_layers(&rig, &g);
        println!(
            "{label}: {} layers (clean {}), G-buffer equal: {}",
            layers.len(),
            layers_clean.len(),
            layers == layers_clean
        );
        f.check(layers == layers_clean, || {
            format!("{label}: G-buffer differs from the clean mesh's")
        });
        for (k, s) in settings.iter().enumerate() {
            let ao = rig.ao(&g, cam, s);
            let d = max_abs_diff(&ao, &ao_clean[k]);
            println!("{label} {}: max |dAO| vs clean {d:e}", s.method.name());
            f.check(d == 0.0, || {
                format!("{label} {}: AO differs by {d}", s.method.name())
            });
        }
        let r = compute_reference(
            mesh,
            &caster,
            cam,
            SIZE.0,
            SIZE.1,
            &ReferenceSettings::new(b.radius, 128),
        )
        .expect("reference");
        let d = max_abs_diff(&r.ao, &r_clean.ao);
        println!("{label}: reference max |dk| vs clean {d:e}");
        f.check(d == 0.0, || format!("{label}: reference differs by {d}"));
    }

    // The same duplicates with the opposite winding (a double-sided surface modelled as two
    // triangles). Both copies interpolate the same plane, so their depths tie exactly and the
    // test keeps the first drawn: the facing, and so the multi-layer rule, is the clean
    // mesh's. Were the tie broken by rounding, layer 0 would turn back-facing (the camera
    // "inside" the wall) and the AO would collapse.
    let mut flipped = twice.clone();
    let tail = clean.indices.len();
    for tri in flipped.indices[tail..].chunks_exact_mut(3) {
        tri.swap(1, 2);
    }
    {
        let g = rig.peel(&flipped, cam, SIZE);
        let layers = all_layers(&rig, &g);
        let facing_flips = layers[0]
            .iter()
            .zip(&layers_clean[0])
            .filter(|(a, b)| a.is_sign_negative() != b.is_sign_negative())
            .count();
        println!(
            "duplicated, flipped winding: {} layers (clean {}), {facing_flips} px of layer 0 changed facing",
            layers.len(),
            layers_clean.len()
        );
        f.check(layers == layers_clean, || {
            "flipped duplicates: G-buffer differs".into()
        });
        for (k, s) in settings.iter().enumerate() {
            let ao = rig.ao(&g, cam, s);
            let d = max_abs_diff(&ao, &ao_clean[k]);
            println!(
                "duplicated, flipped winding {}: max |dAO| vs clean {d:e}",
                s.method.name()
            );
            f.check(d == 0.0, || {
                format!("flipped duplicates {}: AO differs by {d}", s.method.name())
            });
        }
    }

    // Zero-length and NaN normals. GpuMesh::upload makes NaN normals zero; the peel replaces
    // a zero interpolated normal by the face normal from screen-space derivatives; the ray
    // caster counts a NaN vertex normal as zero and falls back to the face normal too. The
    // room and the blocks are flat-shaded (every vertex normal is its face's normal), so both
    // must give the clean result. On the GPU to the RG16F encoding: the stored normals agree
    // within 5e-4, which moves a horizon angle of hbao/gtao by as much (measured mean |dAO|
    // 1e-5 and below), but flips a marched ray of ssao-normal that grazes an occluder, 1/6 of
    // k_A at the ~0.6% of pixels where one does (measured mean 1.1e-3): the bound is 2e-3.
    // In the reference exactly, up to rays that graze an edge (the face normal from f64 and
    // the stored f32 one differ by 1e-7): mean below 1e-3.
    let variants: [(&str, NormalEdit); 3] = [
        ("zero normals", |_, _| Vec3::ZERO),
        ("NaN normals", |_, _| Vec3::NAN),
        ("every third normal NaN", |i, n| {
            if i.is_multiple_of(3) {
                Vec3::NAN
            } else {
                n
            }
        }),
    ];
    for (label, make) in variants {
        // The scene model accepts them (they are repaired, not refused; see Scene::validate)
        // and its flatten hands on only finite normals.
        let mut scene = b.scene.clone();
        for mesh in &mut scene.meshes {
            if mesh.normals.is_empty() {
                mesh.normals = mesh.positions.iter().map(|_| Vec3::Y).collect();
            }
            for (i, n) in mesh.normals.iter_mut().enumerate() {
                *n = make(i, *n);
            }
        }
        let validated = scene.validate();
        f.check(validated.is_ok(), || {
            format!("{label}: Scene::validate gave {validated:?}")
        });
        let flat = scene.flatten();
        let non_finite = flat.normals.iter().filter(|n| !n.is_finite()).count();
        f.check(non_finite == 0, || {
            format!("{label}: flatten kept {non_finite} non-finite normals")
        });

        let mut bad = clean.clone();
        for (i, n) in bad.normals.iter_mut().enumerate() {
            *n = make(i, *n);
        }
        let g = rig.peel(&bad, cam, SIZE);
        let normals = g.read_layer(&rig.v.gpu, 0).expect("layer").normal;
        let nan_normals = normals.iter().filter(|n| !n.is_finite()).count();
        f.check(nan_normals == 0, || {
            format!("{label}: {nan_normals} non-finite normals stored")
        });
        for (k, s) in settings.iter().enumerate() {
            let ao = rig.ao(&g, cam, s);
            f.in_range(&format!("{label} {}", s.method.name()), &ao);
            let (d, m) = (max_abs_diff(&ao, &ao_clean[k]), mean_abs_diff(&ao, &ao_clean[k]));
            println!(
                "{label} {}: vs clean max |dAO| {d:.2e}, mean {m:.2e}",
                s.method.name()
            );
            f.check(m < 2e-3, || {
                format!("{label} {}: mean |dAO| {m} vs clean", s.method.name())
            });
        }
        let r = reference(&bad, cam, SIZE, b.radius, 128);
        f.in_range(&format!("{label} reference"), &r.ao);
        let m = mean_abs_diff(&r.ao, &r_clean.ao);
        println!("{label}: reference vs clean mean |dk| {m:.2e}");
        f.check(m < 1e-3, || format!("{label}: reference mean |dk| {m}"));
    }
    drop(g_clean);
    rig.finish();
    f.assert_none();
}

#[test]
fn non_finite_positions_are_refused_or_dropped() {
    let v = Validated::new();
    let b = scene("cornell");
    let clean = b.scene.flatten();
    let mut f = Failures::default();
    for (label, bad_value) in [
        ("NaN", f32::NAN),
        ("+inf", f32::INFINITY),
        ("-inf", f32::NEG_INFINITY),
    ] {
        // Vertex 0 is a floor corner: two floor triangles use it.
        let mut flat = clean.clone();
        flat.positions[0].y = bad_value;
        // The GPU path refuses the mesh with a typed error before anything is uploaded.
        let upload = GpuMesh::upload(&v.gpu, &flat);
        println!("{label} position: GpuMesh::upload -> {:?}", upload.as_ref().err());
        f.check(matches!(upload, Err(PeelError::InvalidMesh(_))), || {
            format!("{label}: upload gave {:?}", upload.as_ref().err())
        });
        // The scene model refuses it in validate().
        let mut scene = b.scene.clone();
        scene.meshes[0].positions[0].y = bad_value;
        let validated = scene.validate();
        println!("{label} position: Scene::validate -> {validated:?}");
        f.check(
            matches!(validated, Err(GeometryError::NonFinite { mesh: 0, vertex: 0 })),
            || format!("{label}: validate gave {validated:?}"),
        );
        // The reference drops the triangles that use the vertex (they can never be hit) and
        // renders the rest: no panic, every value finite in [0, 1], and where the floor's
        // triangle is missing the primary rays see through it (more sky, never less).
        let caster = RayCaster::new(&flat);
        let triangles_using = flat.indices.chunks_exact(3).filter(|t| t.contains(&0)).count();
        f.check(caster.skipped_triangles() == triangles_using, || {
            format!(
                "{label}: {} skipped, {triangles_using} use the vertex",
                caster.skipped_triangles()
            )
        });
        let r = compute_reference(
            &flat,
            &caster,
            &b.camera,
            SIZE.0,
            SIZE.1,
            &ReferenceSettings::new(b.radius, 64),
        )
        .expect("reference");
        f.in_range(&format!("{label} reference"), &r.ao);
        let clean_sky = RayCaster::new(&clean);
        let r_clean = compute_reference(
            &clean,
            &clean_sky,
            &b.camera,
            SIZE.0,
            SIZE.1,
            &ReferenceSettings::new(b.radius, 64),
        )
        .expect("reference");
        let (sky, sky_clean) = (
            r.sky.iter().filter(|&&s| s).count(),
            r_clean.sky.iter().filter(|&&s| s).count(),
        );
        println!("{label} position: reference skipped {triangles_using} triangles, sky {sky} px (clean {sky_clean})");
        f.check(sky > sky_clean, || {
            format!("{label}: sky {sky} px, clean {sky_clean}")
        });
    }
    // glTF: a NaN in the position buffer is a typed load error.
    #[cfg(feature = "gltf")]
    {
        use layered_ao::scene::gltf_io::{export_glb_bytes, load_glb_bytes, GltfError};
        let mut glb = export_glb_bytes(&clean).expect("export");
        // GLB: 12-byte header, JSON chunk (length, type, data), BIN chunk; positions come
        // first in the BIN data (see gltf_io::glb_bytes).
        let json_len = u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
        let bin_data = 20 + json_len + 8;
        assert_eq!(
            &glb[bin_data..bin_data + 12],
            clean.positions[0]
                .to_array()
                .iter()
                .flat_map(|c| c.to_le_bytes())
                .collect::<Vec<u8>>()
                .as_slice(),
            "the first position opens the BIN chunk"
        );
        glb[bin_data + 4..bin_data + 8].copy_from_slice(&f32::NAN.to_le_bytes());
        let loaded = load_glb_bytes(&glb);
        println!("NaN position: load_glb_bytes -> {:?}", loaded.as_ref().err());
        f.check(
            matches!(loaded, Err(GltfError::NonFinitePosition { vertex: 0, .. })),
            || format!("glTF with a NaN position gave {:?}", loaded.as_ref().err()),
        );
    }
    v.finish();
    f.assert_none();
}

// ---------------------------------------------------------------------------------------------
// Sizes

#[test]
fn tiny_odd_and_limit_sizes() {
    let rig = Rig::new();
    let b = scene("cornell");
    let flat = b.scene.flatten();
    let mut f = Failures::default();
    // 1x1: one pixel, every neighbour off-screen; 2x3: the half-resolution image of dual
    // resolution is 1x2; 4097x3: one past a power of two (a partial 8x8 workgroup in x, a
    // 2049x2 half image) at an aspect of 1366, whose rays run almost sideways.
    let (mw, mh) = max_size_px(&rig.v.gpu);
    for size in [(1, 1), (2, 3), (4097, 3), (mw, 1), (1, mh)] {
        let g = rig.peel(&flat, &b.camera, size);
        let depth = rig.depth0(&g);
        let covered = depth.iter().filter(|d| d.is_finite()).count();
        let mut line = format!(
            "size {}x{}: {} layers, {covered} px covered;",
            size.0,
            size.1,
            g.layers_used()
        );
        for method in AoMethod::ALL {
            let s = AoSettings::new(method, Preset::Medium, b.radius);
            let ao = rig.ao(&g, &b.camera, &s);
            let dual = rig.dual_ao(&g, &b.camera, &s);
            for (what, img) in [("full", &ao), ("dual", &dual)] {
                let label = format!("{}x{} {} {what}", size.0, size.1, method.name());
                f.in_range(&label, img);
                let sky_not_one = img
                    .iter()
                    .zip(&depth)
                    .filter(|(a, d)| d.is_infinite() && **a != 1.0)
                    .count();
                f.check(sky_not_one == 0, || {
                    format!("{label}: {sky_not_one} sky px not 1")
                });
            }
            let mean = ao.iter().map(|&a| a as f64).sum::<f64>() / ao.len() as f64;
            line += &format!(" {} mean {mean:.3}", method.name());
        }
        println!("{line}");
    }

    // Beyond the device: a typed error naming the limit, before anything is allocated (so no
    // validation message either). The limit is the smallest of the 2D image, framebuffer and
    // viewport limits; lavapipe reports 16384 for all.
    let limits = rig.v.gpu.properties().limits;
    println!(
        "size limit: {mw}x{mh} px (max_image_dimension2_d {}, framebuffer {}x{}, viewport {:?})",
        limits.max_image_dimension2_d,
        limits.max_framebuffer_width,
        limits.max_framebuffer_height,
        limits.max_viewport_dimensions
    );
    f.check(
        mw <= limits.max_image_dimension2_d && mh <= limits.max_image_dimension2_d,
        || format!("limit {mw}x{mh} above max_image_dimension2_d"),
    );
    let live_before = rig.v.gpu.live_allocations();
    for (w, h) in [(mw + 1, 1), (1, mh + 1), (mw + 1, mh + 1), (u32::MAX, u32::MAX)] {
        let r = rig.try_peel(&flat, &b.camera, (w, h));
        let ok = matches!(
            r,
            Err(PeelError::TooLarge { width_px, height_px, max_width_px, max_height_px })
                if (width_px, height_px, max_width_px, max_height_px) == (w, h, mw, mh)
        );
        match &r {
            Err(e) => println!("size {w}x{h}: {e}"),
            Ok(_) => println!("size {w}x{h}: accepted"),
        }
        f.check(ok, || format!("{w}x{h}: {:?}", r.as_ref().err()));
    }
    f.check(rig.v.gpu.live_allocations() == live_before, || {
        "a refused peel left allocations".into()
    });
    rig.finish();
    f.assert_none();
}

/// The full G-buffer at the device's size limit: 16384^2 px on lavapipe, about 3 GiB for the
/// z-buffer, one depth and one normal layer, more than lavapipe's 2 GiB heap. Either it fits
/// (a large GPU) and the AO is finite, or it fails with a typed memory error before touching
/// the memory (the crate refuses what exceeds the heap); never a validation message, and the
/// context stays usable.
#[test]
fn gbuffer_at_the_device_limit_fits_or_fails_typed() {
    let rig = Rig::new();
    let b = scene("plane");
    let flat = b.scene.flatten();
    let (mw, mh) = max_size_px(&rig.v.gpu);
    let held_before = rig.v.gpu.device_bytes_held();
    match rig.try_peel(&flat, &b.camera, (mw, mh)) {
        Ok(g) => {
            let s = AoSettings::new(AoMethod::Gtao, Preset::Low, b.radius);
            let view = g.view();
            let frame = AoPipeline::new(&rig.v.gpu, &layers_desc(&view, &s)).and_then(|mut p| {
                p.render(&FrameInputs::new(&b.camera, Source::Layers(&view)))
                    .map(|_| p)
            });
            match frame {
                Ok(_) => println!("{mw}x{mh}: peeled {} layers, AO ran", g.layers_used()),
                Err(PipelineError::Vk(e)) => println!("{mw}x{mh}: peeled, AO refused: {e}"),
                Err(e) => panic!("{mw}x{mh}: unexpected AO error {e}"),
            }
        }
        Err(PeelError::Vk(e @ (VkError::OutOfDeviceMemory { .. } | VkError::Allocation(_)))) => {
            println!("{mw}x{mh}: refused with a typed error: {e}")
        }
        Err(e) => panic!("{mw}x{mh}: unexpected peel error {e}"),
    }
    assert_eq!(
        rig.v.gpu.device_bytes_held(),
        held_before,
        "the refusal left memory held"
    );
    let g = rig.peel(&flat, &b.camera, (16, 12));
    let s = AoSettings::new(AoMethod::Gtao, Preset::Low, b.radius);
    let ao = rig.ao(&g, &b.camera, &s);
    assert!(
        ao.iter().all(|k| (0.0..=1.0).contains(k)),
        "the context still works"
    );
    drop(g);
    rig.finish();
}

// ---------------------------------------------------------------------------------------------
// Sample counts and temporal blend factors

#[test]
fn sample_counts_at_their_extremes() {
    let rig = Rig::new();
    let b = scene("cornell");
    let flat = b.scene.flatten();
    // 4096 samples per pixel x 4 layers on lavapipe: a tiny image keeps it under a second.
    let tiny = (24, 18);
    let g = rig.peel(&flat, &b.camera, tiny);
    let r = reference(&flat, &b.camera, tiny, b.radius, RAYS);
    let mut f = Failures::default();
    for method in AoMethod::ALL {
        let name = method.name();
        let base = AoSettings::new(method, Preset::Medium, b.radius);
        let medium = rmse(&rig.ao(&g, &b.camera, &base), &r);
        let mut line = format!("samples {name}: medium RMSE {medium:.4};");
        let max = MAX_SAMPLES_PER_PIXEL;
        for (directions, steps) in [(1, 1), (max, 1), (1, max), (64, max / 64)] {
            let s = AoSettings {
                directions,
                steps,
                ..base
            };
            let ao = rig.ao(&g, &b.camera, &s);
            f.in_range(&format!("{name} {directions}x{steps}"), &ao);
            let e = rmse(&ao, &r);
            line += &format!(" {directions}x{steps} {e:.4}");
            if (directions, steps) == (64, max / 64) {
                // Many directions and many steps: no kernel may do worse than its medium preset
                // by more than the reference's noise (0.02 at 256 rays on these pixels) -- more
                // samples only remove noise.
                f.check(e <= medium + 0.02, || {
                    format!("{name} 64x{}: RMSE {e:.4} > medium {medium:.4}", max / 64)
                });
            }
        }
        println!("{line}");
        // One past the maximum is a typed error, not a multi-second dispatch.
        let over = AoSettings {
            directions: max + 1,
            steps: 1,
            ..base
        };
        let refused = matches!(
            rig.try_ao(&g, &b.camera, &over, Resolution::Full),
            Err(PipelineError::Ao(AoError::InvalidSettings(_)))
        );
        f.check(refused, || format!("{name}: {} samples accepted", max + 1));
    }
    drop(g);
    rig.finish();
    f.assert_none();
}

#[test]
fn temporal_weights_zero_and_one() {
    let rig = Rig::new();
    let b = scene("cornell");
    let flat = b.scene.flatten();
    let g = rig.peel(&flat, &b.camera, SIZE);
    let gpu = &rig.v.gpu;
    let mut f = Failures::default();
    // ssao-normal low: noisy, so each frame's rotated noise gives a different image and the
    // equalities below say something.
    let s = AoSettings::new(AoMethod::SsaoNormal, Preset::Low, b.radius);
    {
        let view = g.view();
        let filtered = |history_weight| {
            let desc = PipelineDesc {
                temporal: Some(TemporalSettings {
                    history_weight,
                    ..Default::default()
                }),
                ..layers_desc(&view, &s)
            };
            AoPipeline::new(gpu, &desc).expect("pipeline")
        };
        let (mut none, mut frozen) = (filtered(0.0), filtered(1.0));
        let frame = FrameInputs::new(&b.camera, Source::Layers(&view));
        let mut first: Option<Vec<f32>> = None;
        let mut frames_differ = 0;
        for frame_index in 0..5 {
            none.render(&frame).expect("frame");
            let current_ao = gpu.read_image_f32(none.unfiltered_ao_image(), 0).expect("read");
            // Weight 0: the output is this frame's AO, exactly.
            let out0 = read_ao(gpu, &none);
            let d0 = max_abs_diff(&out0, &current_ao);
            f.check(d0 == 0.0, || {
                format!("weight 0, frame {frame_index}: differs from the frame by {d0}")
            });
            // Weight 1 on a static camera: every pixel reprojects onto itself and keeps its
            // history, so every frame's output is the first frame's, exactly. (Both pipelines
            // render the same frames: the same noise in each.)
            frozen.render(&frame).expect("frame");
            let out1 = read_ao(gpu, &frozen);
            f.in_range(&format!("weight 1 frame {frame_index}"), &out1);
            match &first {
                None => first = Some(out1),
                Some(first) => {
                    let d1 = max_abs_diff(&out1, first);
                    let changed = out1.iter().zip(first).filter(|(a, b)| a != b).count();
                    println!("temporal weight 1, frame {frame_index}: {changed} px differ from the first frame (max {d1:e})");
                    f.check(d1 == 0.0, || {
                        format!("weight 1, frame {frame_index}: differs by {d1} at {changed} px")
                    });
                    frames_differ += (max_abs_diff(&current_ao, first) > 0.0) as usize;
                }
            }
        }
        println!("temporal: {frames_differ} of 4 later frames' AO differ from the first (noise rotation)");
        f.check(frames_differ == 4, || {
            format!("only {frames_differ} frames differ: the check is vacuous")
        });
    }
    drop(g);
    rig.finish();
    f.assert_none();
}

// ---------------------------------------------------------------------------------------------
// The camera inside geometry, geometry in front of the near plane

#[test]
fn camera_inside_a_box_and_geometry_before_the_near_plane() {
    let rig = Rig::new();
    let mut f = Failures::default();
    // Inside the inner box of `nested` (half size 0.5): every ray leaves through the inner,
    // middle and outer box from inside, so all three layers are back faces and every pixel is
    // covered.
    let nested = scene("nested");
    let flat = nested.scene.flatten();
    let inside = Camera::look_at(
        Vec3::new(0.1, 0.05, 0.2),
        Vec3::new(-0.4, -0.3, -0.5),
        Vec3::Y,
        perspective(70.0, 0.01, 10.0, DepthMode::Reversed),
    );
    let g = rig.peel(&flat, &inside, SIZE);
    let l0 = g.read_layer(&rig.v.gpu, 0).expect("layer 0");
    let back = l0.front_facing.iter().filter(|&&front| !front).count();
    let covered = l0.depth.iter().filter(|d| d.is_finite()).count();
    println!(
        "inside nested: {} layers, layer 0 covers {covered} px, {back} back-facing",
        g.layers_used()
    );
    f.check(
        g.layers_used() == 3 && back == covered && covered == l0.depth.len(),
        || {
            format!(
                "inside: {} layers, {covered} covered, {back} back-facing",
                g.layers_used()
            )
        },
    );
    let r = reference(&flat, &inside, SIZE, nested.radius, 128);
    // The layer-0 back faces are surfaces seen across free space (ao_common.glsl
    // `is_entry_layer`), so the kernels must track the reference as they do on any room.
    let unoccluded = rmse(&vec![1.0; r.ao.len()], &r);
    println!(
        "inside nested: RMSE of AO = 1 everywhere {unoccluded:.4}, reference mean stderr {:.4}",
        r.mean_stderr
    );
    for method in AoMethod::ALL {
        let ao = rig.ao(
            &g,
            &inside,
            &AoSettings::new(method, Preset::Medium, nested.radius),
        );
        f.in_range(&format!("inside {}", method.name()), &ao);
        let (e, bound) = (rmse(&ao, &r), inside_bound(method));
        println!("inside nested {}: RMSE {e:.4} (bound {bound})", method.name());
        f.check(e <= bound, || {
            format!("inside nested {}: RMSE {e:.4} > {bound}", method.name())
        });
    }
    drop(g);

    // `cornell` with the near plane at 5.2: the fronts of both blocks (4.2 to 5.6 away) are
    // cut open, so the rasteriser sees into them (back faces of the far sides, the floor
    // inside the footprint). Nothing may be stored in front of the near plane beyond what
    // sub-pixel snapping explains, the outputs stay finite, and the reference, which clips
    // its primary rays at the near plane too, sees the same cut.
    let b = scene("cornell");
    let flat = b.scene.flatten();
    let near = 5.2;
    let cut = with_projection(&b.camera, perspective(50.0, near, 10.0, DepthMode::Standard));
    let g = rig.peel(&flat, &cut, SIZE);
    let l0 = g.read_layer(&rig.v.gpu, 0).expect("layer 0");
    // The rasteriser snaps vertex positions to 2^-subPixelPrecisionBits of a pixel (lavapipe:
    // 8 bits, 1/256 px), which moves the clipped polygon's cut edge: a pixel centre that far
    // outside it is still drawn, with its depth taken along the surface. A stored depth may
    // so lie in front of the near plane by the snap (half a step in x and in y, doubled for
    // margin) times the surface's depth gradient per pixel, which follows from the stored
    // normal n and the pixel's ray r = (ndc_x a tan, ndc_y tan, -1) (view depth 1):
    // d(depth)/d(ndc_x) = -depth n_x a tan / (n . r), likewise in y, and one pixel is 2/W of
    // ndc_x and 2/H of ndc_y. Plus f32 rounding of the interpolation (1e-6 relative).
    let snap_px = 2f32.powi(-(rig.v.gpu.properties().limits.sub_pixel_precision_bits as i32));
    let (w, h) = SIZE;
    let t = 25f32.to_radians().tan();
    let aspect = w as f32 / h as f32;
    let nan = l0.depth.iter().filter(|d| d.is_nan()).count();
    f.check(nan == 0, || format!("near plane: {nan} NaN depths"));
    let (mut in_front, mut beyond, mut worst) = (0, 0, 0f32);
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let d = l0.depth[i];
            // Sky (+inf) and everything at or behind the near plane.
            if d.is_nan() || d >= near {
                continue;
            }
            in_front += 1;
            let ndc = (
                2.0 * (x as f32 + 0.5) / w as f32 - 1.0,
                1.0 - 2.0 * (y as f32 + 0.5) / h as f32,
            );
            let ray = Vec3::new(ndc.0 * aspect * t, ndc.1 * t, -1.0);
            let n = l0.normal[i];
            let per_px_x = d * (n.x * aspect * t / n.dot(ray)).abs() * 2.0 / w as f32;
            let per_px_y = d * (n.y * t / n.dot(ray)).abs() * 2.0 / h as f32;
            let allowed = snap_px * (per_px_x + per_px_y) + 1e-6 * near;
            worst = worst.max((near - d) / allowed);
            beyond += (near - d > allowed) as usize;
        }
    }
    let back = l0
        .front_facing
        .iter()
        .zip(&l0.depth)
        .filter(|(front, d)| !**front && d.is_finite())
        .count();
    println!(
        "near plane {near}: {in_front} px stored in front of it, {beyond} beyond the snapping bound \
         (worst {worst:.2} of it; {snap_px} px snap), {back} px see a back face"
    );
    f.check(beyond == 0, || {
        format!("{beyond} px further in front of the near plane than snapping explains")
    });
    f.check(back > 0, || {
        "the near plane cut no block open: the case tests nothing".into()
    });
    let r = reference(&flat, &cut, SIZE, b.radius, 128);
    let r_back = r.view_depth.iter().filter(|&&d| d < near * (1.0 - 1e-6)).count();
    f.check(r_back == 0, || {
        format!("reference: {r_back} px in front of the near plane")
    });
    for method in AoMethod::ALL {
        let ao = rig.ao(&g, &cut, &AoSettings::new(method, Preset::Medium, b.radius));
        f.in_range(&format!("near-cut {}", method.name()), &ao);
        let (e, bound) = (rmse(&ao, &r), near_cut_bound(method));
        println!("near plane {near} {}: RMSE {e:.4} (bound {bound})", method.name());
        f.check(e <= bound, || {
            format!("near plane {near} {}: RMSE {e:.4} > {bound}", method.name())
        });
    }
    drop(g);
    rig.finish();
    f.assert_none();
}

/// RMSE bounds for the camera inside `nested` (64x48, medium, 4 layers, reference 128 rays):
/// the RMSE measured on lavapipe (in the comment) plus 25%, rounded up; the kernels are
/// deterministic, so the margin only absorbs driver rounding and small tuning. The reference's
/// mean standard error is 0.028 here, so the tightest bound is still above three times it.
/// Before layer 0 counted as an entry whatever its facing the same case measured
/// 0.27 / 0.27 / 0.70 / 0.76 (ssao / ssao-normal / hbao / gtao): every bound is far below that.
fn inside_bound(method: AoMethod) -> f64 {
    match method {
        AoMethod::Ssao => 0.245,       // measured 0.1955
        AoMethod::SsaoNormal => 0.118, // measured 0.0942
        AoMethod::Hbao => 0.106,       // measured 0.0845
        AoMethod::Gtao => 0.104,       // measured 0.0828
    }
}

/// As [`inside_bound`], for `cornell` with the near plane cutting both blocks open (before:
/// 0.19 / 0.11 / 0.14 / 0.14; ssao-normal is slightly above its old value, the others below).
fn near_cut_bound(method: AoMethod) -> f64 {
    match method {
        AoMethod::Ssao => 0.228,       // measured 0.1818
        AoMethod::SsaoNormal => 0.149, // measured 0.1188
        AoMethod::Hbao => 0.12,        // measured 0.0954
        AoMethod::Gtao => 0.118,       // measured 0.0944
    }
}

// ---------------------------------------------------------------------------------------------
// Orthographic projection

#[test]
fn orthographic_projection_for_every_method() {
    let rig = Rig::new();
    let b = scene("cornell");
    let flat = b.scene.flatten();
    // From the right and a little above the centre, in front of the room's open side, so
    // that every ray enters through the opening: the floor, the back and left walls and both
    // blocks are seen from inside at useful angles. (From straight in front an orthographic
    // view sees the floor, ceiling and side walls edge-on; wider, it sees the back of a side
    // wall, which the multi-layer rule reads as "the camera is inside an object".)
    let (eye, target) = (Vec3::new(0.5, 2.5, 6.2), Vec3::new(-0.2, 1.6, 0.0));
    let half_height = 1.3;
    let ortho = Camera::look_at(
        eye,
        target,
        Vec3::Y,
        Projection::Orthographic {
            height: 2.0 * half_height,
            near: 1.0,
            far: 20.0,
        },
    );
    // The orthographic view's limit as a perspective one: 100 times as far back along the
    // same axis with the field of view that shows the same 2.6 units at the target (0.24
    // degrees). Its rays diverge by 1% over the room's depth, so it sees nearly the same
    // points in every pixel: the comparison isolates the projection from the view.
    let distance = 100.0 * (eye - target).length();
    let tele = Camera::look_at(
        target + (eye - target).normalize() * distance,
        target,
        Vec3::Y,
        perspective(
            2.0 * (half_height / distance).atan().to_degrees(),
            distance - 10.0,
            distance + 10.0,
            DepthMode::Reversed,
        ),
    );
    let g_ortho = rig.peel(&flat, &ortho, SIZE);
    let g_tele = rig.peel(&flat, &tele, SIZE);
    let r_ortho = reference(&flat, &ortho, SIZE, b.radius, RAYS);
    let r_tele = reference(&flat, &tele, SIZE, b.radius, RAYS);
    let mut f = Failures::default();
    // The set-up: the room is seen only from inside (no back face on layer 0), no sky.
    let l0 = g_ortho.read_layer(&rig.v.gpu, 0).expect("layer 0");
    let back = l0
        .front_facing
        .iter()
        .zip(&l0.depth)
        .filter(|(f, d)| !**f && d.is_finite())
        .count();
    let sky = l0.depth.iter().filter(|d| d.is_infinite()).count();
    f.check(back == 0 && sky == 0, || {
        format!("ortho: {back} back-facing, {sky} sky px on layer 0")
    });
    let dk = mean_abs_diff(&r_ortho.ao, &r_tele.ao);
    println!(
        "ortho: reference vs telephoto reference mean |dk| {dk:.4}; reference mean stderr {:.4}",
        r_ortho.mean_stderr
    );
    for method in AoMethod::ALL {
        let s = AoSettings::new(method, Preset::Medium, b.radius);
        let ao = rig.ao(&g_ortho, &ortho, &s);
        f.in_range(&format!("ortho {}", method.name()), &ao);
        let ao_tele = rig.ao(&g_tele, &tele, &s);
        let (e, e_tele) = (rmse(&ao, &r_ortho), rmse(&ao_tele, &r_tele));
        let d = mean_abs_diff(&ao, &ao_tele);
        println!(
            "ortho {}: RMSE {e:.4}, telephoto perspective {e_tele:.4}; mean |dAO| between them {d:.4}",
            method.name()
        );
        // The kernels reconstruct positions from the projection's half extents (orthographic
        // only swaps which term is zero), so the orthographic error must be the telephoto
        // one's: within 0.01 (the two references differ by 0.002 on average, the kernels'
        // noise patterns land on points up to 1% apart).
        f.check((e - e_tele).abs() <= 0.01, || {
            format!("ortho {}: RMSE {e:.4} vs telephoto {e_tele:.4}", method.name())
        });
    }
    drop((g_ortho, g_tele));
    rig.finish();
    f.assert_none();
}
