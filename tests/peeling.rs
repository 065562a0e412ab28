//! The depth-peeling pass against the CPU ray caster: every layer's depth, facing and normal at
//! every pixel, in all four projections, the layer counts, and the coverage counts. GPU tests,
//! validated (synchronization validation on); any message fails them.
//!
//! What the peel must produce is derived here from first principles: the ray caster finds the
//! surfaces along each pixel's primary ray (docs/conventions.md); their depths are recomputed exactly
//! (f64, from the same f32 vertices and matrices the GPU gets), clipped to the camera's depth
//! range and merged by the peel's documented rule (a surface starts a new layer only if it lies
//! more than `max(RELATIVE_EPSILON * previous, min_separation)` behind the previous layer).
//! The depth tolerance is then only the GPU's own f32 rounding, derived per triangle. Where a
//! pixel centre lies on a crease, every triangle touching it at that depth is an acceptable
//! answer. The only pixels allowed to differ are those whose centre lies within one sub-pixel
//! step of a triangle edge, where the rasteriser's fixed-point coverage decision and the exact
//! one may legitimately disagree; a negative control checks that a tenth of a pixel is caught.
#![cfg(feature = "reference")]

mod common;

use common::projections::projections;
use common::Validated;
use glam::{DMat4, DVec2, DVec3, Mat4, Vec3};
use layered_ao::camera::{Camera, Projection};
use layered_ao::peel::{self, DepthPeeler, GpuMesh, LayerData, PeelSettings, EMPTY_DEPTH};
use layered_ao::raycast::RayCaster;
use layered_ao::scene::builtin::{builtin, BuiltinScene, BUILTIN_NAMES};
use layered_ao::scene::FlatMesh;
use layered_ao::vk::Gpu;

/// Depth tolerance from the f32 arithmetic of the GPU, in units of `f32::EPSILON` times the
/// magnitude of the triangle's view-space z row (see [`depth_tolerance`]). The vertex shader's
/// `view_from_world * p` rounds each view coordinate to within ~3 ulps of the sum of the
/// magnitudes of its terms, and perspective-correct interpolation of the three corner depths
/// adds a few ulps of the largest: about 6 in all. 16 leaves a factor of ~2.5 of margin.
/// Measured on lavapipe: see the `max depth error` line the comparison tests print.
const DEPTH_ULPS_OF_MAGNITUDE: f64 = 16.0;
/// Where on the screen the rasteriser evaluates a pixel is only known to the rounding of the
/// projected vertex positions (clip transform, perspective divide, viewport), a few ulps of
/// the image size; 8 ulps of the larger side, times the depth's slope in pixels.
const SCREEN_ULPS_OF_SIZE: f64 = 8.0;
/// Stored normals are octahedral-encoded in two half floats: each coordinate is rounded to
/// 2^-11 relative (<= 2.5e-4 absolute in -1..1), and the octahedral map stretches that by at most
/// about 2 on decoding, so a decoded normal is within ~1e-3 of the exact one; 2e-3 of margin.
const NORMAL_TOLERANCE: f32 = 2e-3;
/// The fraction of pixels that may differ at all, and then only within one sub-pixel step of
/// a triangle edge (checked separately). At 128 x 128 the silhouettes of these scenes cross
/// ~1,500 pixels, and a pixel centre falls within 1/256 px of an edge, on either side, with a
/// probability of ~1/128 per crossing: ~12 pixels, 0.07%. Measured on lavapipe: at most 1.
/// 0.2% leaves room for another rasteriser's rounding without letting a real defect (which
/// moves whole rows, edges or layers) pass.
const MAX_EDGE_PIXEL_FRACTION: f64 = 0.002;
/// Side of the images of the per-pixel comparison: enough pixels to cross every face and edge
/// of the scenes many times, few enough that the CPU side runs in a fraction of a second.
const SIZE_PX: u32 = 128;

/// One surface a pixel's ray crosses, as the peel should store it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Surface {
    /// Exact view depth of the surface at the pixel centre (see [`ExactDepth`]).
    depth: f64,
    /// How far the GPU's f32 depth may be from `depth` (see [`depth_tolerance`]).
    tolerance: f64,
    front_facing: bool,
    /// View-space interpolated vertex normal, not flipped.
    normal_view: Vec3,
}

/// One layer at one pixel: the nearest surface, then any others at the same depth (within
/// both tolerances). Where a pixel centre lies exactly on a crease, such as the edge where two
/// of Cornell's walls meet, two triangles reach it at one depth; the depth test keeps
/// whichever the rasteriser draws first, so the stored facing and normal may be either's.
#[derive(Clone, Debug, PartialEq)]
struct Expected {
    candidates: Vec<Surface>,
}

impl Expected {
    fn nearest(&self) -> &Surface {
        &self.candidates[0]
    }
}

/// The exact (f64) depth an ideal rasteriser stores for a triangle: the f32 vertices and the
/// f32 view and projection matrices the GPU is given, taken as exact numbers, intersected with
/// the exact view ray through the pixel centre. The ray caster's own `t` (f32, with an error
/// that grows with the triangle's size) only tells which triangles a ray meets; the depths
/// compared are these, so that the test measures the GPU alone.
struct ExactDepth {
    view_from_world: DMat4,
    /// Clip-space x and y scale of the projection (`sx`, `sy` of `Camera::clip_from_view`).
    scale: DVec2,
    orthographic: bool,
    size_px: DVec2,
}

impl ExactDepth {
    fn new(camera: &Camera, (w, h): (u32, u32)) -> Self {
        let clip = camera.clip_from_view(w as f32 / h as f32).as_dmat4();
        Self {
            view_from_world: camera.view_from_world.as_dmat4(),
            scale: DVec2::new(clip.x_axis.x, clip.y_axis.y),
            orthographic: matches!(camera.projection, Projection::Orthographic { .. }),
            size_px: DVec2::new(w as f64, h as f64),
        }
    }

    /// The view-space ray through the point `p_px` of the image (pixel units, y down), as
    /// origin and direction with depth = the ray parameter (direction z = -1).
    fn ray(&self, p_px: DVec2) -> (DVec3, DVec3) {
        let ndc = 2.0 * p_px / self.size_px - 1.0;
        // Inverse of clip = (sx x, sy y, ..) / w with w = depth (perspective) or 1 (ortho).
        let lateral = DVec3::new(ndc.x / self.scale.x, ndc.y / self.scale.y, 0.0);
        if self.orthographic {
            (lateral, DVec3::NEG_Z)
        } else {
            (DVec3::ZERO, lateral + DVec3::NEG_Z)
        }
    }

    fn view_corners(&self, corners: [Vec3; 3]) -> [DVec3; 3] {
        corners.map(|p| self.view_from_world.transform_point3(p.as_dvec3()))
    }

    /// Depth where the ray through `p_px` meets the plane of `corners` (world space).
    fn depth(&self, corners: [Vec3; 3], p_px: DVec2) -> f64 {
        let [a, b, c] = self.view_corners(corners);
        let n = (b - a).cross(c - a);
        let (origin, dir) = self.ray(p_px);
        n.dot(a - origin) / n.dot(dir)
    }

    /// Triangle `t` of `flat` as the rasteriser would store it at `p_px`: exact depth, its
    /// tolerance, the facing (the winding seen along the ray) and the interpolated normal.
    fn surface(&self, flat: &FlatMesh, t: usize, p_px: DVec2) -> Surface {
        let corners = flat.triangle(t);
        let [a, b, c] = self.view_corners(corners);
        let n = (b - a).cross(c - a);
        let (origin, dir) = self.ray(p_px);
        let depth = n.dot(a - origin) / n.dot(dir);
        // Barycentrics of the hit point from sub-triangle areas along the normal.
        let q = origin + depth * dir;
        let area = |u: DVec3, v: DVec3, w: DVec3| (v - u).cross(w - u).dot(n);
        let total = n.length_squared();
        let (wa, wb) = (area(q, b, c) / total, area(a, q, c) / total);
        let idx = &flat.indices[3 * t..3 * t + 3];
        let normal_world = wa * flat.normals[idx[0] as usize].as_dvec3()
            + wb * flat.normals[idx[1] as usize].as_dvec3()
            + (1.0 - wa - wb) * flat.normals[idx[2] as usize].as_dvec3();
        Surface {
            depth,
            tolerance: self.tolerance(corners, p_px),
            front_facing: n.dot(dir) < 0.0,
            normal_view: self
                .view_from_world
                .transform_vector3(normal_world)
                .normalize()
                .as_vec3(),
        }
    }

    /// [`depth_tolerance`] for the triangle `corners` at `p_px`.
    fn tolerance(&self, corners: [Vec3; 3], p_px: DVec2) -> f64 {
        let z_row = self.view_from_world.row(2);
        let magnitude = corners
            .iter()
            .map(|p| (z_row.abs() * p.as_dvec3().abs().extend(1.0)).element_sum())
            .fold(0.0, f64::max);
        let d = self.depth(corners, p_px);
        let slope_px = (self.depth(corners, p_px + DVec2::X) - d).abs()
            + (self.depth(corners, p_px + DVec2::Y) - d).abs();
        depth_tolerance(magnitude, slope_px, self.size_px.max_element())
    }
}

/// How far the GPU's f32 depth may be from the exact one: [`DEPTH_ULPS_OF_MAGNITUDE`] ulps of
/// `magnitude` (the largest sum of absolute terms of a corner's view z) plus
/// [`SCREEN_ULPS_OF_SIZE`] ulps of the image size in pixels, times the slope in depth per
/// pixel.
fn depth_tolerance(magnitude: f64, slope_per_px: f64, size_px: f64) -> f64 {
    let eps = f32::EPSILON as f64;
    DEPTH_ULPS_OF_MAGNITUDE * eps * magnitude + SCREEN_ULPS_OF_SIZE * eps * size_px * slope_per_px
}

/// One scene on both sides: the geometry the caster and the exact depths use, and the mesh the
/// GPU peels (the same geometry, except where a test peels a variant of it).
struct Fixture {
    builtin: BuiltinScene,
    flat: FlatMesh,
    caster: RayCaster,
    mesh: GpuMesh,
}

impl Fixture {
    fn new(gpu: &Gpu, name: &str) -> Self {
        let builtin = builtin(name).unwrap_or_else(|| panic!("no built-in {name}"));
        let flat = builtin.scene.flatten();
        let peeled = flat.clone();
        Self::peeling(gpu, builtin, flat, &peeled)
    }

    fn peeling(gpu: &Gpu, builtin: BuiltinScene, flat: FlatMesh, peeled: &FlatMesh) -> Self {
        let caster = RayCaster::new(&flat);
        let mesh = GpuMesh::upload(gpu, peeled).expect("upload");
        Self {
            builtin,
            flat,
            caster,
            mesh,
        }
    }
}

/// What the caster and exact arithmetic say one camera's image holds.
struct Reference<'a> {
    fixture: &'a Fixture,
    camera: &'a Camera,
    size: (u32, u32),
    exact: ExactDepth,
    screen: ScreenTriangles,
}

impl<'a> Reference<'a> {
    fn new(gpu: &Gpu, fixture: &'a Fixture, camera: &'a Camera, size: (u32, u32)) -> Self {
        Self {
            fixture,
            camera,
            size,
            exact: ExactDepth::new(camera, size),
            screen: ScreenTriangles::new(&fixture.flat, camera, size, sub_pixel_step_px(gpu)),
        }
    }

    /// The layers along pixel (x, y)'s primary ray, nearest first, as the peel should keep
    /// them: surfaces inside the camera's depth range, merged by the peel's gap rule.
    fn expected(&self, (x, y): (u32, u32), min_separation: f32) -> Vec<Expected> {
        let (camera, (w, h)) = (self.camera, self.size);
        let (flat, exact) = (&self.fixture.flat, &self.exact);
        let ray = camera.primary_ray_world(x, y, w, h);
        // View depth per unit of ray length: the cosine to the view axis (1 for ortho rays).
        let cos = -camera.primary_ray_view(x, y, w, h).dir.z;
        let (near, far) = (camera.near() as f64, camera.far() as f64);
        let centre_px = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
        let view = camera.view_from_world;
        let mut kept: Vec<Expected> = Vec::new();
        for hit in self
            .fixture
            .caster
            .hits_along(ray.origin, ray.dir, camera.far() / cos, 64)
        {
            let corners = flat.triangle(hit.triangle);
            let depth = exact.depth(corners, centre_px);
            // Vulkan clips to 0 <= z_ndc <= 1, i.e. near <= depth <= far. No built-in surface
            // lies within 0.1% of a clip plane, which the assertion keeps true.
            assert!(
                (depth - near).abs() > 1e-3 * near && (far.is_infinite() || (depth - far).abs() > 1e-3 * far),
                "pixel ({x}, {y}): a surface at depth {depth} sits on a clip plane ({near}, {far})"
            );
            if depth < near || depth > far {
                continue;
            }
            let surface = Surface {
                depth,
                tolerance: exact.tolerance(corners, centre_px),
                front_facing: hit.front_facing,
                normal_view: view.transform_vector3(hit.shading_normal).normalize(),
            };
            if let Some(layer) = kept.last_mut() {
                let prev = *layer.nearest();
                let gap = (peel::RELATIVE_EPSILON as f64 * prev.depth).max(min_separation as f64);
                // The peel's rule is `keep if depth > prev + gap`; exact depths are never NaN.
                if depth <= prev.depth + gap {
                    // Peeled away with the previous layer; if it is just as near, the rasteriser
                    // may have stored it instead.
                    if depth - prev.depth <= prev.tolerance + surface.tolerance {
                        layer.candidates.push(surface);
                    }
                    continue;
                }
            }
            // The caster reports one hit per depth (`same_layer`); triangles that touch the
            // pixel centre at the same depth, on a crease, are found here.
            let mut candidates = vec![surface];
            for t in self.screen.touching(centre_px).filter(|&t| t != hit.triangle) {
                let other = exact.surface(flat, t, centre_px);
                if (other.depth - depth).abs() <= surface.tolerance + other.tolerance {
                    candidates.push(other);
                }
            }
            kept.push(Expected { candidates });
        }
        kept
    }
}

/// Every triangle projected to pixel coordinates (f64, so that edge distances are exact to far
/// below a sub-pixel step), for the edge and crease checks.
struct ScreenTriangles {
    /// `(mesh triangle index, corners in pixels)`; triangles reaching behind the eye plane are
    /// left out (none of the tested scenes has one).
    triangles: Vec<(usize, [DVec2; 3])>,
    /// The rasteriser's coverage grid step, pixels.
    step_px: f64,
}

impl ScreenTriangles {
    fn new(flat: &FlatMesh, camera: &Camera, (w, h): (u32, u32), step_px: f64) -> Self {
        let clip_from_world =
            (camera.clip_from_view(w as f32 / h as f32) * camera.view_from_world).as_dmat4();
        let triangles = (0..flat.triangle_count())
            .filter_map(|t| {
                let corners = flat.triangle(t).map(|p| {
                    let c = clip_from_world * p.as_dvec3().extend(1.0);
                    // Vulkan viewport: NDC -1..1 to 0..W (and 0..H, y already down).
                    (c.w > 0.0).then(|| {
                        DVec2::new(
                            (c.x / c.w * 0.5 + 0.5) * w as f64,
                            (c.y / c.w * 0.5 + 0.5) * h as f64,
                        )
                    })
                });
                Some((t, [corners[0]?, corners[1]?, corners[2]?]))
            })
            .collect();
        Self { triangles, step_px }
    }

    /// Distance in pixels from `p` to the nearest projected triangle edge.
    fn edge_distance_px(&self, p: DVec2) -> f64 {
        self.triangles
            .iter()
            .flat_map(|(_, t)| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .map(|(a, b)| distance_to_segment(p, a, b))
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether the pixel centre `p` is within one coverage step of an edge, where the
    /// rasteriser's fixed-point decision may go either way.
    fn near_edge(&self, p: DVec2) -> bool {
        self.edge_distance_px(p) <= self.step_px
    }

    /// Triangles whose projection contains `p` or passes within one coverage step of it.
    fn touching(&self, p: DVec2) -> impl Iterator<Item = usize> + '_ {
        self.triangles.iter().filter_map(move |&(t, [a, b, c])| {
            let twice_area = (b - a).perp_dot(c - a);
            if twice_area == 0.0 {
                return None;
            }
            let inside = [(a, b), (b, c), (c, a)].iter().all(|&(u, v)| {
                let signed_px = (v - u).perp_dot(p - u) / (v - u).length() * twice_area.signum();
                signed_px >= -self.step_px
            });
            inside.then_some(t)
        })
    }
}

fn distance_to_segment(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let s = ((p - a).dot(ab) / ab.length_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
    (p - (a + s * ab)).length()
}

/// The rasteriser decides coverage on a fixed-point grid of 2^-subPixelPrecisionBits px, so a
/// pixel centre closer than one step to an edge may fall on either side of it (lavapipe: 8
/// bits, 1/256 px).
fn sub_pixel_step_px(gpu: &Gpu) -> f64 {
    0.5f64.powi(gpu.properties().limits.sub_pixel_precision_bits as i32)
}

/// The candidate surface of the expected layer that the stored texel matches (`None` where
/// both are empty), or why it matches none.
fn check_texel<'e>(
    expected: Option<&'e Expected>,
    layers: &[LayerData],
    k: usize,
    i: usize,
) -> Result<Option<&'e Surface>, String> {
    let l = &layers[k];
    let (depth, facing, normal) = (l.depth[i], l.front_facing[i], l.normal[i]);
    let why_not = |e: &Surface| -> Option<String> {
        let err = (depth as f64 - e.depth).abs();
        // Written so that a NaN from the GPU fails every check.
        if err.is_nan() || err > e.tolerance {
            Some(format!(
                "depth {depth}, expected {} (error {err:.3e}, tolerance {:.3e})",
                e.depth, e.tolerance
            ))
        } else if facing != e.front_facing {
            Some(format!("front_facing {facing}, expected {}", e.front_facing))
        } else if normal.is_nan() || (normal - e.normal_view).length() > NORMAL_TOLERANCE {
            Some(format!("normal {normal}, expected {}", e.normal_view))
        } else {
            None
        }
    };
    match expected {
        None if depth == EMPTY_DEPTH => Ok(None),
        None => Err(format!("layer {k}: depth {depth} where the ray has no surface")),
        Some(e) if depth == EMPTY_DEPTH => {
            Err(format!("layer {k}: empty, expected depth {}", e.nearest().depth))
        }
        Some(e) => match e.candidates.iter().find(|c| why_not(c).is_none()) {
            Some(matched) => Ok(Some(matched)),
            None => {
                let reasons: Vec<String> = e.candidates.iter().filter_map(why_not).collect();
                Err(format!("layer {k}: {}", reasons.join(" / ")))
            }
        },
    }
}

/// What one peel-versus-caster comparison found.
struct Comparison {
    layers_used: u32,
    coverage_px: Vec<u64>,
    /// Expected surfaces per layer (pixels whose ray has at least k + 1 surfaces).
    expected_coverage_px: Vec<u64>,
    /// Non-empty texels read back per layer used.
    stored_px: Vec<u64>,
    /// Pixels that differ within one sub-pixel step of an edge, described.
    edge_pixels: Vec<String>,
    /// Pixels that differ anywhere else, described.
    failures: Vec<String>,
    /// Largest |GPU - exact| / exact depth over matching texels.
    max_relative_error: f64,
    /// Largest |GPU - exact| / tolerance: how much of the tolerance was used.
    max_tolerance_used: f64,
}

/// Peels `peel_camera`'s view of the fixture and compares every layer at every pixel with what
/// the caster finds through `camera` (the same camera, except in the test that checks that a
/// wrong camera is caught). Returns what differs; [`compare_with_caster`] asserts.
fn compare_layers(
    v: &Validated,
    peeler: &DepthPeeler,
    fixture: &Fixture,
    (peel_camera, camera): (&Camera, &Camera),
    size: (u32, u32),
    settings: &PeelSettings,
) -> Comparison {
    let (w, h) = size;
    let g = peeler
        .peel(&v.gpu, &fixture.mesh, peel_camera, w, h, settings)
        .expect("peel");
    assert_eq!((g.width, g.height), size);
    let layers: Vec<LayerData> = (0..g.layers_used())
        .map(|k| g.read_layer(&v.gpu, k).expect("read layer"))
        .collect();
    let reference = Reference::new(&v.gpu, fixture, camera, size);
    let mut expected_coverage_px = vec![0u64; settings.max_layers as usize + 1];
    let (mut edge_pixels, mut failures) = (Vec::new(), Vec::new());
    let (mut max_relative_error, mut max_tolerance_used) = (0f64, 0f64);
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let expected = reference.expected((x, y), settings.min_separation);
            for (k, slot) in expected_coverage_px.iter_mut().enumerate() {
                *slot += u64::from(expected.len() > k);
            }
            let mut matched = Vec::new();
            let mut problems = Vec::new();
            for k in 0..layers.len() {
                match check_texel(expected.get(k), &layers, k, i) {
                    Ok(Some(surface)) => matched.push((layers[k].depth[i], surface)),
                    Ok(None) => {}
                    Err(why) => problems.push(why),
                }
            }
            if expected.len() > layers.len() {
                problems.push(format!(
                    "{} surfaces, but peeling stopped after {} layers",
                    expected.len(),
                    layers.len()
                ));
            }
            if problems.is_empty() {
                for (stored, e) in matched {
                    let err = (stored as f64 - e.depth).abs();
                    max_relative_error = max_relative_error.max(err / e.depth);
                    max_tolerance_used = max_tolerance_used.max(err / e.tolerance);
                }
                continue;
            }
            let edge_px = reference
                .screen
                .edge_distance_px(DVec2::new(x as f64 + 0.5, y as f64 + 0.5));
            let what = format!(
                "pixel ({x}, {y}), {edge_px:.5} px from the nearest edge: {}",
                problems.join("; ")
            );
            if edge_px <= reference.screen.step_px {
                edge_pixels.push(what);
            } else {
                failures.push(what);
            }
        }
    }
    // The peel's own coverage counts are the non-empty texels it stored.
    let stored_px = layers
        .iter()
        .map(|layer| layer.depth.iter().filter(|&&d| d != EMPTY_DEPTH).count() as u64)
        .collect();
    Comparison {
        layers_used: g.layers_used(),
        coverage_px: g.coverage_px.clone(),
        stored_px,
        expected_coverage_px,
        edge_pixels,
        failures,
        max_relative_error,
        max_tolerance_used,
    }
}

/// [`compare_layers`] for one camera, asserting that nothing differs away from an edge, that
/// few edge pixels differ, and that the coverage counts are the texels stored.
fn compare_with_caster(
    v: &Validated,
    peeler: &DepthPeeler,
    fixture: &Fixture,
    camera: &Camera,
    size: (u32, u32),
    settings: &PeelSettings,
    label: &str,
) -> Comparison {
    let c = compare_layers(v, peeler, fixture, (camera, camera), size, settings);
    assert!(
        c.failures.is_empty(),
        "{label}: {} pixel(s) differ from the ray caster away from any edge; first ones:\n{}",
        c.failures.len(),
        c.failures.iter().take(12).cloned().collect::<Vec<_>>().join("\n")
    );
    let fraction = c.edge_pixels.len() as f64 / (size.0 * size.1) as f64;
    assert!(
        fraction <= MAX_EDGE_PIXEL_FRACTION,
        "{label}: {} edge pixels differ ({:.3}% > {:.3}%):\n{}",
        c.edge_pixels.len(),
        100.0 * fraction,
        100.0 * MAX_EDGE_PIXEL_FRACTION,
        c.edge_pixels.join("\n")
    );
    for (k, &stored) in c.stored_px.iter().enumerate() {
        assert_eq!(
            c.coverage_px[k], stored,
            "{label}: coverage_px[{k}] vs the texels read back"
        );
        assert!(stored > 0, "{label}: layer {k} was kept but is empty");
    }
    c
}

/// Checks that the layer count and coverage agree with the caster: peeling went exactly as deep
/// as the scene (or the request) and stopped with an empty probe when the scene ran out.
fn assert_layer_counts(c: &Comparison, settings: &PeelSettings, label: &str) {
    let deepest = c.expected_coverage_px.iter().take_while(|&&n| n > 0).count() as u32;
    assert_eq!(
        c.layers_used,
        deepest.min(settings.max_layers),
        "{label}: layers used vs the deepest surface count of any pixel"
    );
    if deepest < settings.max_layers {
        assert_eq!(
            c.coverage_px.len() as u32,
            c.layers_used + 1,
            "{label}: the empty probe is recorded"
        );
        assert_eq!(c.coverage_px.last(), Some(&0), "{label}: the probe is empty");
    } else {
        assert_eq!(
            c.coverage_px.len() as u32,
            c.layers_used,
            "{label}: no probe past max_layers"
        );
    }
    for k in 0..c.layers_used as usize {
        let (got, want) = (c.coverage_px[k], c.expected_coverage_px[k]);
        // Only edge pixels may differ, and each by at most one texel per layer.
        assert!(
            got.abs_diff(want) as usize <= c.edge_pixels.len(),
            "{label}: layer {k} covers {got} px, the caster {want} ({} edge pixels)",
            c.edge_pixels.len()
        );
    }
}

/// A validated context with the peeling pipelines, torn down in order by [`Rig::finish`].
struct Rig {
    v: Validated,
    peeler: DepthPeeler,
}

impl Rig {
    fn new() -> Self {
        let v = Validated::new();
        let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
        Self { v, peeler }
    }

    fn gpu(&self) -> &Gpu {
        &self.v.gpu
    }

    fn fixture(&self, name: &str) -> Fixture {
        Fixture::new(self.gpu(), name)
    }

    fn compare(
        &self,
        fixture: &Fixture,
        camera: &Camera,
        size: (u32, u32),
        settings: &PeelSettings,
        label: &str,
    ) -> Comparison {
        compare_with_caster(&self.v, &self.peeler, fixture, camera, size, settings, label)
    }

    /// Frees the pipelines, then checks validation and leaks (fixtures must be dropped first).
    #[track_caller]
    fn finish(self) {
        drop(self.peeler);
        self.v.finish();
    }
}

fn classic(max_layers: u32) -> PeelSettings {
    PeelSettings {
        max_layers,
        min_separation: 0.0,
        normals: true,
        ..PeelSettings::default()
    }
}

/// Every layer of `name` in every projection, against the caster.
fn every_layer_in_every_projection(name: &str, expected_layers: u32) {
    let rig = Rig::new();
    let fixture = rig.fixture(name);
    let settings = classic(peel::MAX_LAYERS);
    for (projection, camera) in projections(&fixture.builtin) {
        let label = format!("{name} {projection} {SIZE_PX}x{SIZE_PX}");
        let c = rig.compare(&fixture, &camera, (SIZE_PX, SIZE_PX), &settings, &label);
        assert_layer_counts(&c, &settings, &label);
        assert_eq!(c.layers_used, expected_layers, "{label}: layers used");
        println!(
            "{label}: {} layers, coverage {:?}, {} edge pixels differ, max depth error {:.2e} \
             relative, {:.0}% of the tolerance",
            c.layers_used,
            c.coverage_px,
            c.edge_pixels.len(),
            c.max_relative_error,
            100.0 * c.max_tolerance_used
        );
    }
    drop(fixture);
    rig.finish();
}

#[test]
fn nested_matches_the_ray_caster_in_every_projection() {
    // Three closed boxes: an entry and an exit each (scene doc); every projection sees all six.
    every_layer_in_every_projection("nested", 6);
}

#[test]
fn cornell_matches_the_ray_caster_in_every_projection() {
    // Through a block: block front, block back, then the floor or a wall.
    every_layer_in_every_projection("cornell", 3);
}

#[test]
fn a_camera_off_by_a_tenth_of_a_pixel_is_caught() {
    // The negative control of the comparison: the reference rays turned by a tenth of a pixel
    // must make it fail on every tilted face, so the tolerances cannot be hiding such an error.
    let rig = Rig::new();
    let fixture = rig.fixture("nested");
    let camera = fixture.builtin.camera;
    let Projection::Perspective { fov_y_rad, .. } = camera.projection else {
        panic!("built-in cameras are perspective");
    };
    let pixel_rad = fov_y_rad / SIZE_PX as f32;
    let turned = Camera {
        view_from_world: Mat4::from_rotation_y(0.1 * pixel_rad) * camera.view_from_world,
        projection: camera.projection,
    };
    let c = compare_layers(
        &rig.v,
        &rig.peeler,
        &fixture,
        (&camera, &turned),
        (SIZE_PX, SIZE_PX),
        &classic(8),
    );
    println!(
        "turned by 0.1 px: {} pixels differ, {} of them at edges",
        c.failures.len(),
        c.edge_pixels.len()
    );
    // Layer 0 alone covers ~9,500 pixels of tilted faces; all of them must notice.
    assert!(c.failures.len() > 9000, "only {} pixels differ", c.failures.len());
    drop(fixture);
    rig.finish();
}

#[test]
fn plane_peels_one_layer_for_a_request_of_eight() {
    let rig = Rig::new();
    let fixture = rig.fixture("plane");
    let settings = classic(8);
    let c = rig.compare(
        &fixture,
        &fixture.builtin.camera,
        (SIZE_PX, SIZE_PX),
        &settings,
        "plane",
    );
    assert_layer_counts(&c, &settings, "plane");
    assert_eq!(c.layers_used, 1);
    assert_eq!(
        c.coverage_px.len(),
        2,
        "layer 0 and the empty probe: {:?}",
        c.coverage_px
    );
    drop(fixture);
    rig.finish();
}

#[test]
fn coincident_copies_do_not_duplicate_layers() {
    // The plane three times: as given, its triangles listed again over the same vertices, and
    // a copy lifted by 1e-5 (about ten ulps of its coordinates, like independently rounded
    // z-fighting geometry, and far below the 1e-4 relative gap at its depths of 3 to 15):
    // still one layer everywhere, at the plane's own depths within the f32 tolerance.
    let rig = Rig::new();
    let builtin = builtin("plane").expect("plane");
    let flat = builtin.scene.flatten();
    let mut tripled = flat.clone();
    tripled.indices.extend_from_slice(&flat.indices);
    let base = tripled.positions.len() as u32;
    tripled
        .positions
        .extend(flat.positions.iter().map(|p| *p + Vec3::new(0.0, 1e-5, 0.0)));
    tripled.normals.extend_from_slice(&flat.normals);
    tripled.indices.extend(flat.indices.iter().map(|i| i + base));
    // The caster and the expected depths come from the single plane.
    let fixture = Fixture::peeling(rig.gpu(), builtin, flat, &tripled);
    let settings = classic(8);
    let c = rig.compare(
        &fixture,
        &fixture.builtin.camera,
        (SIZE_PX, SIZE_PX),
        &settings,
        "plane x3",
    );
    assert_layer_counts(&c, &settings, "plane x3");
    assert_eq!(c.layers_used, 1, "{:?}", c.coverage_px);
    assert_eq!(c.coverage_px.len(), 2, "{:?}", c.coverage_px);
    drop(fixture);
    rig.finish();
}

#[test]
fn nested_peels_exactly_its_depth_complexity() {
    let rig = Rig::new();
    let fixture = rig.fixture("nested");
    let (w, h) = (SIZE_PX, SIZE_PX);
    // (request, layers used, layers peeled including the empty probe)
    for (request, used, peeled) in [(8, 6, 7), (7, 6, 7), (6, 6, 6), (4, 4, 4), (1, 1, 1)] {
        let g = rig
            .peeler
            .peel(
                rig.gpu(),
                &fixture.mesh,
                &fixture.builtin.camera,
                w,
                h,
                &classic(request),
            )
            .expect("peel");
        assert_eq!(g.layers_used(), used, "request {request}: {:?}", g.coverage_px);
        // With room left the empty probe layer is peeled and recorded; at the request's limit
        // there is no probe.
        assert_eq!(
            g.coverage_px.len(),
            peeled,
            "request {request}: {:?}",
            g.coverage_px
        );
        for k in 0..used {
            let layer = g.read_layer(rig.gpu(), k).expect("read");
            let stored = layer.depth.iter().filter(|&&d| d != EMPTY_DEPTH).count() as u64;
            assert_eq!(g.coverage_px[k as usize], stored, "request {request}, layer {k}");
        }
        if peeled > used as usize {
            assert_eq!(g.coverage_px[used as usize], 0);
        }
        assert!(
            g.gbuffer_ms > 0.0 && g.gbuffer_ms.is_finite(),
            "gbuffer_ms {}",
            g.gbuffer_ms
        );
        // Depth (R32F) and normal (RG16F) per used layer.
        assert_eq!(
            g.bytes(),
            u64::from(used) * u64::from(w * h) * 8,
            "request {request}"
        );
        // Reading past the layers used is an error, not a panic or garbage.
        assert!(g.read_layer(rig.gpu(), used).is_err());
    }
    drop(fixture);
    rig.finish();
}

#[test]
fn minimum_separation_follows_the_documented_rule() {
    // The nested shells are 0.5 apart along the axes and further apart along oblique rays:
    // with a 0.6 minimum separation a ray keeps only the shells far enough apart along it, and
    // the caster-side rule in `Reference::expected` says exactly which, pixel by pixel.
    let rig = Rig::new();
    let fixture = rig.fixture("nested");
    let camera = fixture.builtin.camera;
    let separated = PeelSettings {
        min_separation: 0.6,
        ..classic(8)
    };
    let plain = rig
        .peeler
        .peel(rig.gpu(), &fixture.mesh, &camera, SIZE_PX, SIZE_PX, &classic(8))
        .expect("peel");
    let label = "nested, min separation 0.6";
    let c = rig.compare(&fixture, &camera, (SIZE_PX, SIZE_PX), &separated, label);
    assert_layer_counts(&c, &separated, label);
    // Layer 0 is untouched; every deeper layer loses the pixels where shells are too close.
    assert_eq!(c.coverage_px[0], plain.coverage_px[0], "{label}");
    for k in 1..c.layers_used as usize {
        assert!(
            c.coverage_px[k] < plain.coverage_px[k],
            "{label}: layer {k}: {:?} vs classic {:?}",
            c.coverage_px,
            plain.coverage_px
        );
    }
    drop((plain, fixture));
    rig.finish();
}

#[test]
fn depth_only_peel_stores_the_same_depths_and_no_normals() {
    let rig = Rig::new();
    let fixture = rig.fixture("cornell");
    let camera = fixture.builtin.camera;
    let (w, h) = (64, 48);
    let peel = |normals| {
        let settings = PeelSettings {
            normals,
            ..classic(4)
        };
        rig.peeler
            .peel(rig.gpu(), &fixture.mesh, &camera, w, h, &settings)
            .expect("peel")
    };
    let (full, bare) = (peel(true), peel(false));
    assert_eq!(full.coverage_px, bare.coverage_px);
    // Half the memory: no RG16F normal layers.
    assert_eq!(2 * bare.bytes(), full.bytes());
    for k in 0..full.layers_used() {
        let a = full.read_layer(rig.gpu(), k).expect("read");
        let d = bare.read_layer(rig.gpu(), k).expect("read");
        // The same vertex transform and interpolation: bit-identical depths and facings.
        assert_eq!(a.depth, d.depth, "layer {k}");
        assert_eq!(a.front_facing, d.front_facing, "layer {k}");
        assert!(d.normal.iter().all(|&n| n == Vec3::ZERO), "layer {k}");
    }
    drop((full, bare, fixture));
    rig.finish();
}

#[test]
fn odd_size_layer_zero_is_the_nearest_hit_of_every_builtin() {
    // 37 x 23: odd sides put no pixel centre on the image axes, a non-square aspect exercises
    // the horizontal field of view, and partial 8 x 8 tiles cover the right and bottom edges.
    let (w, h) = (37u32, 23u32);
    let rig = Rig::new();
    for &name in BUILTIN_NAMES {
        let fixture = rig.fixture(name);
        let cam = fixture.builtin.camera;
        let g = rig
            .peeler
            .peel(rig.gpu(), &fixture.mesh, &cam, w, h, &classic(1))
            .expect("peel");
        let layer = g.read_layer(rig.gpu(), 0).expect("read");
        let reference = Reference::new(rig.gpu(), &fixture, &cam, (w, h));
        let (mut edge_pixels, mut failures, mut max_tolerance_used) = (0, Vec::new(), 0f64);
        for y in 0..h {
            for x in 0..w {
                let ray = cam.primary_ray_world(x, y, w, h);
                let cos = -cam.primary_ray_view(x, y, w, h).dir.z;
                let centre_px = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                // The nearest hit by itself, not through `hits_along`: a second path to layer 0.
                let expected = fixture
                    .caster
                    .nearest_between(ray.origin, ray.dir, cam.near() / cos, cam.far() / cos)
                    .map(|hit| {
                        let corners = fixture.flat.triangle(hit.triangle);
                        let e = &reference.exact;
                        (e.depth(corners, centre_px), e.tolerance(corners, centre_px))
                    });
                let got = layer.depth[(y * w + x) as usize];
                let ok = match expected {
                    None => got == EMPTY_DEPTH,
                    Some((d, tolerance)) => {
                        let used = (got as f64 - d).abs() / tolerance;
                        if used <= 1.0 {
                            max_tolerance_used = max_tolerance_used.max(used);
                        }
                        used <= 1.0
                    }
                };
                if ok {
                    continue;
                }
                if reference.screen.near_edge(centre_px) {
                    edge_pixels += 1;
                } else {
                    failures.push(format!(
                        "({x}, {y}): {got}, expected (depth, tolerance) {expected:?}"
                    ));
                }
            }
        }
        println!(
            "{name} {w}x{h}: {edge_pixels} edge pixels differ, {:.0}% of the depth tolerance used",
            100.0 * max_tolerance_used
        );
        assert!(failures.is_empty(), "{name} {w}x{h}: {}", failures.join("; "));
        // ~100 silhouette crossings at this size: even one edge pixel is unlikely.
        assert!(
            edge_pixels <= 2,
            "{name} {w}x{h}: {edge_pixels} edge pixels differ"
        );
    }
    rig.finish();
}
