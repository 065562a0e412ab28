//! Terrain: a 32 m height field of smooth value noise (two octaves, 2.5-4.5 m of relief) with
//! overhanging and cave-like solids: two round arches and a tunnel (extruded arch profiles
//! whose feet sink below the ground), capped rock pillars and leaning slabs whose low end is
//! buried. The ground is seen under and behind them: three or more surfaces along a ray.
//!
//! All overhang sizes scale with one drawn clearance, the scene's feature size (1.6-2.4 m).
//!
//! Cameras: an overview from beyond one edge, a view of the first arch's span (ray through
//! span front, span back, ground), a view into the tunnel, and an off-screen-occluder camera
//! looking down at the ground with its top edge 0.3 R outside an arch leg.

use glam::{DMat4, DQuat, DVec3, Vec2, Vec3};

use super::rng::Rng;
use super::shapes::{
    circle, cylinder, extrude_band, mesh, orient, place, sphere, yaw, Builder, Footprints, Sweep,
};
use super::view::{aim_edge_through, camera, Edge};
use super::{CameraRole, Closure, Generated, Part, RADIUS_PER_FEATURE};
use crate::scene::builtin::box_mesh;

/// Half the side of the terrain square, metres.
const HALF_M: f32 = 16.0;
/// Grid cells per side: 48 x 48 x 2 = 4608 triangles, cells of 0.67 m.
const CELLS: usize = 48;

/// The height field: heights at the grid vertices, and queries over them.
struct HeightField {
    heights: Vec<f32>,
}

impl HeightField {
    fn new(rng: &mut Rng) -> Self {
        let relief_m = rng.range(2.5, 4.5);
        let octaves = [(4usize, relief_m), (10usize, 0.25 * relief_m)];
        let lattices: Vec<(usize, f32, Vec<f32>)> = octaves
            .iter()
            .map(|&(n, amp)| (n, amp, (0..(n + 1) * (n + 1)).map(|_| rng.unit()).collect()))
            .collect();
        let smooth = |t: f32| t * t * (3.0 - 2.0 * t);
        let mut heights = Vec::with_capacity((CELLS + 1) * (CELLS + 1));
        for j in 0..=CELLS {
            for i in 0..=CELLS {
                let (u, v) = (i as f32 / CELLS as f32, j as f32 / CELLS as f32);
                let mut h = 0.0;
                for (n, amp, values) in &lattices {
                    let (x, y) = (u * *n as f32, v * *n as f32);
                    let (x0, y0) = ((x as usize).min(n - 1), (y as usize).min(n - 1));
                    let (tx, ty) = (smooth(x - x0 as f32), smooth(y - y0 as f32));
                    let at = |a: usize, b: usize| values[b * (n + 1) + a];
                    let top = at(x0, y0) + tx * (at(x0 + 1, y0) - at(x0, y0));
                    let bottom = at(x0, y0 + 1) + tx * (at(x0 + 1, y0 + 1) - at(x0, y0 + 1));
                    h += amp * (top + ty * (bottom - top));
                }
                heights.push(h);
            }
        }
        Self { heights }
    }

    fn coord(k: usize) -> f32 {
        -HALF_M + 2.0 * HALF_M * k as f32 / CELLS as f32
    }

    fn at(&self, i: usize, j: usize) -> f32 {
        self.heights[j * (CELLS + 1) + i]
    }

    /// The lowest and highest vertex of every cell that meets the disc of `radius` at `c`:
    /// bounds of the triangulated surface over the disc.
    fn range_over(&self, c: Vec2, radius: f32) -> (f32, f32) {
        let cell = 2.0 * HALF_M / CELLS as f32;
        let index = |v: f32| (((v + HALF_M) / cell).floor().max(0.0) as usize).min(CELLS);
        let (i0, i1) = (index(c.x - radius), (index(c.x + radius) + 1).min(CELLS));
        let (j0, j1) = (index(c.y - radius), (index(c.y + radius) + 1).min(CELLS));
        let mut range = (f32::INFINITY, f32::NEG_INFINITY);
        for j in j0..=j1 {
            for i in i0..=i1 {
                range = (range.0.min(self.at(i, j)), range.1.max(self.at(i, j)));
            }
        }
        range
    }

    /// The surface as a mesh with smooth normals (central differences of the heights).
    fn mesh(&self) -> crate::scene::Mesh {
        let cell = 2.0 * HALF_M / CELLS as f32;
        let (mut positions, mut normals, mut indices) = (Vec::new(), Vec::new(), Vec::new());
        for j in 0..=CELLS {
            for i in 0..=CELLS {
                positions.push(Vec3::new(Self::coord(i), self.at(i, j), Self::coord(j)));
                let (il, ir) = (i.saturating_sub(1), (i + 1).min(CELLS));
                let (jl, jr) = (j.saturating_sub(1), (j + 1).min(CELLS));
                let dx = (self.at(ir, j) - self.at(il, j)) / ((ir - il) as f32 * cell);
                let dz = (self.at(i, jr) - self.at(i, jl)) / ((jr - jl) as f32 * cell);
                normals.push(Vec3::new(-dx, 1.0, -dz).normalize());
            }
        }
        let v = |i: usize, j: usize| (j * (CELLS + 1) + i) as u32;
        for j in 0..CELLS {
            for i in 0..CELLS {
                // (i, j), (i, j+1), (i+1, j+1) winds counter-clockwise seen from above.
                let (a, b, c, d) = (v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1));
                indices.extend_from_slice(&[a, d, c, a, c, b]);
            }
        }
        mesh(positions, normals, indices)
    }
}

/// An arch profile in local (x, y): legs from `base_y` to `spring_y`, a half ring of inner
/// radius `inner_m` and thickness `thick_m` on top, faceted in 12 steps.
fn arch_profile(inner_m: f32, thick_m: f32, base_y: f32, spring_y: f32) -> (Vec<Vec2>, Vec<Vec2>) {
    let ring = circle(24);
    let outer_m = inner_m + thick_m;
    let line = |r: f32| -> Vec<Vec2> {
        let mut p = vec![Vec2::new(-r, base_y)];
        // Circle points 12 down to 0 run from angle pi to 0: over the top, left to right.
        p.extend(
            ring[..=12]
                .iter()
                .rev()
                .map(|c| Vec2::new((c.x * r as f64) as f32, spring_y + (c.y * r as f64) as f32)),
        );
        p.push(Vec2::new(r, base_y));
        p
    };
    (line(outer_m), line(inner_m))
}

/// A placed overhang, for the cameras.
struct Arch {
    tunnel: bool,
    at: DMat4,
    centre: Vec2,
    outer_m: f32,
    depth_m: f32,
    spring_y: f32,
    inner_m: f32,
}

pub(crate) fn generate(seed: u64) -> Generated {
    let mut rng = Rng::new("terrain", seed);
    let feature_m = rng.range(1.6, 2.4);
    let ground = HeightField::new(&mut rng);
    let mut b = Builder::default();
    b.add_world(ground.mesh(), Closure::Open, Part::Ground);
    let mut taken = Footprints::default();
    let mut spot = |rng: &mut Rng, reach: f32| -> Option<Vec2> {
        (0..60)
            .map(|_| {
                let lim = HALF_M - reach - 1.0;
                Vec2::new(rng.range(-lim, lim), rng.range(-lim, lim))
            })
            .find(|&c| taken.fits(c, reach, 0.5))
            .inspect(|&c| taken.take(c, reach))
    };

    // Two arches and a tunnel: (inner radius, thickness, depth) in feature sizes.
    let mut arches = Vec::new();
    for (inner, thick, depth, tunnel) in [
        (1.1, 0.5, 1.1, false),
        (1.3, 0.45, 0.9, false),
        (0.8, 0.6, 3.5, true),
    ] {
        let (inner_m, thick_m) = (inner * feature_m * rng.range(0.9, 1.1), thick * feature_m);
        let depth_m = depth * feature_m * rng.range(0.9, 1.1);
        let outer_m = inner_m + thick_m;
        let reach = Vec2::new(outer_m, 0.5 * depth_m).length();
        let Some(centre) = spot(&mut rng, reach) else {
            continue;
        };
        let (low, high) = ground.range_over(centre, reach);
        let spring_y = high + feature_m * rng.range(0.2, 0.6);
        let (outer, inner) = arch_profile(inner_m, thick_m, low - 0.6, spring_y);
        let at = place(yaw(rng.unit_circle()), Vec3::new(centre.x, 0.0, centre.y));
        b.add(
            extrude_band(&outer, &inner, -0.5 * depth_m, 0.5 * depth_m, Sweep::AlongZ),
            Closure::Closed,
            Part::Object,
            at,
        );
        arches.push(Arch {
            tunnel,
            at,
            centre,
            outer_m,
            depth_m,
            spring_y,
            inner_m,
        });
    }

    // Capped pillars: a column closed at its buried foot, its open top inside a flattened
    // spherical cap rock.
    for _ in 0..2 + rng.below(2) {
        let cap_m = feature_m * rng.range(0.7, 1.1);
        let Some(centre) = spot(&mut rng, cap_m) else {
            continue;
        };
        let (low, high) = ground.range_over(centre, 0.3 * feature_m);
        let top_y = high + feature_m * rng.range(0.8, 1.4);
        let pillar_m = feature_m * rng.range(0.15, 0.25);
        b.add(
            cylinder(pillar_m, low - 0.5, top_y, 16, [true, false]),
            Closure::ClosedBySupport,
            Part::Object,
            place(DQuat::IDENTITY, Vec3::new(centre.x, 0.0, centre.y)),
        );
        let cap_height_m = feature_m * rng.range(0.25, 0.4);
        let cap_at = DMat4::from_scale_rotation_translation(
            DVec3::new(cap_m as f64, cap_height_m as f64, cap_m as f64),
            yaw(rng.unit_circle()),
            DVec3::new(
                centre.x as f64,
                (top_y + 0.2 * cap_height_m) as f64,
                centre.y as f64,
            ),
        );
        b.add(sphere(1.0, 24), Closure::Closed, Part::Object, cap_at);
    }

    // Leaning slabs: the low end 0.4 m under the ground, the high end `clearance` above it.
    for _ in 0..2 + rng.below(2) {
        let run_m = feature_m * rng.range(1.5, 2.5);
        let width_m = feature_m * rng.range(0.8, 1.2);
        let Some(centre) = spot(&mut rng, 0.5 * Vec2::new(run_m, width_m).length()) else {
            continue;
        };
        let d = rng.unit_circle();
        let (p0, p1) = (centre - 0.5 * run_m * d, centre + 0.5 * run_m * d);
        let low_end = ground.range_over(p0, 0.5).0 - 0.4;
        let high_end = ground.range_over(p1, 0.5 * width_m).1 + feature_m * rng.range(0.5, 1.0);
        let axis = DVec3::new(
            (p1.x - p0.x) as f64,
            (high_end - low_end) as f64,
            (p1.y - p0.y) as f64,
        );
        let half = Vec3::new(0.5 * axis.length() as f32, 0.125 * feature_m, 0.5 * width_m);
        let mid = Vec3::new(centre.x, 0.5 * (low_end + high_end), centre.y);
        b.add(
            box_mesh(-half, half),
            Closure::Closed,
            Part::Object,
            place(orient(axis, DVec3::Y), mid),
        );
    }

    let (scene, meshes) = b.finish();
    let bounds = scene.bounds();
    let radius_m = RADIUS_PER_FEATURE * feature_m;
    let fov = 55.0;
    let top = bounds.max.y;
    let mut cameras = vec![camera(
        "overview",
        CameraRole::Overview,
        Vec3::new(0.4 * HALF_M, top + 8.0, 1.45 * HALF_M),
        Vec3::new(0.0, 0.5 * (bounds.min.y + top), 0.0),
        fov,
        0.5,
        &bounds,
    )];
    // A point of the arch's local frame, in world space.
    let local = |a: &Arch, p: Vec3| a.at.transform_point3(p.as_dvec3()).as_vec3();
    let above_ground = |p: Vec2, h: f32| Vec3::new(p.x, ground.range_over(p, 0.5).1 + h, p.y);
    let taken_by_other = |a: &Arch, e: Vec2| {
        taken
            .discs()
            .any(|(c, r)| c != a.centre && (c - e).length() < r + 0.5)
    };
    // The span of the first arch that can be seen from 2-3 feature sizes in front of it, and
    // the tunnel from one feature size before its mouth, from ground clear of other features.
    for tunnel in [false, true] {
        let backs = if tunnel { [1.0, 0.7, 1.5] } else { [2.5, 2.0, 3.0] };
        'view: for a in arches.iter().filter(|a| a.tunnel == tunnel) {
            for side in [1.0f32, -1.0] {
                for back in backs {
                    let e = local(
                        a,
                        Vec3::new(0.0, 0.0, side * (0.5 * a.depth_m + back * feature_m)),
                    );
                    let eye2 = Vec2::new(e.x, e.z);
                    if eye2.abs().max_element() > HALF_M - 0.5 || taken_by_other(a, eye2) {
                        continue;
                    }
                    let (name, eye, look) = if tunnel {
                        let look = local(a, Vec3::new(0.0, a.spring_y - 0.2 * a.inner_m, -side * a.depth_m));
                        ("tunnel", above_ground(eye2, 1.4), look)
                    } else {
                        let look = local(a, Vec3::new(0.0, a.spring_y + 0.5 * a.inner_m, 0.0));
                        ("arch", above_ground(eye2, 1.7), look)
                    };
                    cameras.push(camera(name, CameraRole::Detail, eye, look, fov, 0.1, &bounds));
                    break 'view;
                }
            }
        }
    }
    // Top edge 0.3 R outside an arch leg, looking at the leg along the arch's local X.
    'edge: for a in arches.iter().filter(|a| !a.tunnel) {
        for side in [1.0f32, -1.0] {
            let q = local(a, Vec3::new(side * (a.outer_m + 0.3 * radius_m), 0.0, 0.0));
            let e = local(a, Vec3::new(side * (a.outer_m + 0.3 * radius_m + 1.8), 0.0, 0.0));
            let eye2 = Vec2::new(e.x, e.z);
            if eye2.abs().max_element() > HALF_M - 0.5 || taken_by_other(a, eye2) {
                continue;
            }
            // The plane through q must pass under the ground at the leg: q at the lowest
            // ground between q and the leg.
            let q = Vec3::new(
                q.x,
                ground.range_over(Vec2::new(q.x, q.z), 0.3 * radius_m + 0.5).0,
                q.z,
            );
            let eye = above_ground(eye2, 1.2);
            let target = aim_edge_through(eye, q, fov, Edge::Top);
            cameras.push(camera(
                "leg-edge",
                CameraRole::OffScreenOccluders,
                eye,
                target,
                fov,
                0.1,
                &bounds,
            ));
            break 'edge;
        }
    }
    Generated {
        scene,
        meshes,
        cameras,
        feature_size_m: feature_m,
    }
}
