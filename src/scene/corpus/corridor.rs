//! Corridors and canyons: two tall walls close together on open ground, small blocks at
//! their feet, the sky above.
//!
//! - `Narrow`: a straight corridor 1.6-2.6 m wide between smooth 5-8 m walls, closed at the
//!   far end, crates along both walls.
//! - `Canyon`: a 3-5 m wide canyon between 10-18 m cliffs whose faces step back and forth
//!   (extruded plans with chamfered steps), boulders and blocks along their feet.
//!
//! Cameras: an overview from above the open end, a view along the corridor at eye height, and
//! an off-screen-occluder camera close to the ground (a quarter of the radius up) looking
//! along one wall with its bottom edge level: the floor is just below the frame, and the
//! bottom rows show the wall within the radius of the floor it meets.

use glam::{Vec2, Vec3};

use super::rng::Rng;
use super::shapes::{drop_triangles, extrude_band, place, sphere, yaw, Builder, Footprints, Sweep};
use super::view::{aim_edge_through, camera, Edge};
use super::{CameraRole, Closure, CorpusCamera, Generated, Part, RADIUS_PER_FEATURE};
use crate::scene::builtin::{box_faces, box_mesh_open_bottom, quad_mesh};
use crate::scene::Aabb;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Variant {
    Narrow,
    Canyon,
}

pub(crate) fn generate(seed: u64, variant: Variant) -> Generated {
    match variant {
        Variant::Narrow => narrow(seed),
        Variant::Canyon => canyon(seed),
    }
}

/// The cameras both variants share (module docs). `wall_x` is the left wall's face.
fn cameras(width_m: f32, height_m: f32, length_m: f32, radius_m: f32, bounds: &Aabb) -> Vec<CorpusCamera> {
    let fov = 55.0;
    let wall_x = -0.5 * width_m;
    let low = Vec3::new(wall_x + 0.3 * width_m, 0.25 * radius_m, 1.0);
    // A level bottom edge through a point ahead, turned a little towards the left wall.
    let ahead = Vec3::new(wall_x + 0.1 * width_m, low.y, -0.5 * length_m);
    vec![
        camera(
            "overview",
            CameraRole::Overview,
            Vec3::new(0.3 * width_m, height_m + 2.0, 6.0),
            Vec3::new(0.0, 0.0, -0.25 * length_m),
            fov,
            0.2,
            bounds,
        ),
        camera(
            "along",
            CameraRole::Detail,
            Vec3::new(0.1 * width_m, 1.6, 1.5),
            Vec3::new(0.0, 1.4, -length_m),
            fov,
            0.1,
            bounds,
        ),
        camera(
            "floor-edge",
            CameraRole::OffScreenOccluders,
            low,
            aim_edge_through(low, ahead, fov, Edge::Bottom),
            fov,
            0.1,
            bounds,
        ),
    ]
}

/// Small blocks along a wall face at x = `face_x(z)` (the corridor's inside towards
/// `inward`), from z = -1 to `z_end`, 3-15 cm off the face, some gaps.
fn blocks_along(
    b: &mut Builder,
    rng: &mut Rng,
    taken: &mut Footprints,
    face_x: impl Fn(f32) -> f32,
    inward: f32,
    z_end: f32,
    size_m: (f32, f32),
) {
    let mut z = -1.0;
    while z > z_end + 1.0 {
        let (sx, sz) = (rng.range(size_m.0, size_m.1), rng.range(size_m.0, size_m.1));
        let height = rng.range(0.5 * size_m.0, size_m.1);
        let zc = z - 0.5 * sz;
        if rng.chance(0.65) {
            let x = face_x(zc) + inward * (rng.range(0.03, 0.15) + 0.5 * sx);
            let c = Vec2::new(x, zc);
            let reach = 0.5 * Vec2::new(sx, sz).length();
            if taken.fits(c, reach, 0.05) {
                taken.take(c, reach);
                b.add_world(
                    box_mesh_open_bottom(
                        Vec3::new(x - 0.5 * sx, 0.0, zc - 0.5 * sz),
                        Vec3::new(x + 0.5 * sx, height, zc + 0.5 * sz),
                    ),
                    Closure::ClosedBySupport,
                    Part::Object,
                );
            }
        }
        z -= sz + rng.range(0.2, 1.5);
    }
}

fn narrow(seed: u64) -> Generated {
    let mut rng = Rng::new("corridor-narrow", seed);
    let width_m = rng.range(1.6, 2.6);
    let height_m = rng.range(5.0, 8.0);
    let length_m = 24.0;
    let thick = 0.3;
    let hw = 0.5 * width_m;
    let mut b = Builder::default();
    b.add_world(
        quad_mesh(
            Vec3::new(0.0, 0.0, 2.0 - 0.5 * length_m),
            Vec3::Z * (0.5 * length_m + 4.0),
            Vec3::X * (hw + 12.0),
        ),
        Closure::Open,
        Part::Ground,
    );
    // Side walls stand on the ground and end on the end wall's face: no bottom, no far end.
    for (x0, x1) in [(-hw - thick, -hw), (hw, hw + thick)] {
        b.add_world(
            box_faces(
                Vec3::new(x0, 0.0, -length_m),
                Vec3::new(x1, height_m, 0.0),
                |out| out != Vec3::NEG_Y && out != Vec3::NEG_Z,
            ),
            Closure::ClosedBySupport,
            Part::Structure,
        );
    }
    b.add_world(
        box_mesh_open_bottom(
            Vec3::new(-hw - thick, 0.0, -length_m - thick),
            Vec3::new(hw + thick, height_m, -length_m),
        ),
        Closure::ClosedBySupport,
        Part::Structure,
    );
    let mut taken = Footprints::default();
    blocks_along(&mut b, &mut rng, &mut taken, |_| -hw, 1.0, -length_m, (0.25, 0.6));
    blocks_along(&mut b, &mut rng, &mut taken, |_| hw, -1.0, -length_m, (0.25, 0.6));
    let (scene, meshes) = b.finish();
    let bounds = scene.bounds();
    let cameras = cameras(width_m, height_m, length_m, RADIUS_PER_FEATURE * width_m, &bounds);
    Generated {
        scene,
        meshes,
        cameras,
        feature_size_m: width_m,
    }
}

/// One cliff's face: x of the face at each z of a plan polyline, stepping back by up to
/// `max_setback_m` every 2-4 m with 0.3 m chamfers, from z = 0 to `-length_m`.
fn cliff_face(rng: &mut Rng, base_x: f32, outward: f32, length_m: f32, max_setback_m: f32) -> Vec<Vec2> {
    let mut points = Vec::new();
    let mut z = 0.0;
    let chamfer = 0.3;
    while z > -length_m {
        let x = base_x + outward * rng.range(0.0, max_setback_m);
        let z_next = (z - rng.range(2.0, 4.0)).max(-length_m);
        let z_next = if z_next - -length_m < 2.0 {
            -length_m
        } else {
            z_next
        };
        let start = if points.is_empty() { z } else { z - chamfer };
        let end = if z_next == -length_m {
            z_next
        } else {
            z_next + chamfer
        };
        points.push(Vec2::new(x, start));
        points.push(Vec2::new(x, end));
        z = z_next;
    }
    points
}

/// The face's x at `z`, interpolated along the polyline (z decreasing).
fn face_x_at(face: &[Vec2], z: f32) -> f32 {
    for w in face.windows(2) {
        let (a, b) = (w[0], w[1]);
        if z <= a.y && z >= b.y {
            let t = if a.y == b.y { 0.0 } else { (a.y - z) / (a.y - b.y) };
            return a.x + t * (b.x - a.x);
        }
    }
    face.last().map_or(0.0, |p| p.x)
}

fn canyon(seed: u64) -> Generated {
    let mut rng = Rng::new("corridor-canyon", seed);
    let width_m = rng.range(3.0, 5.0);
    let length_m = 40.0;
    let hw = 0.5 * width_m;
    let mut b = Builder::default();
    b.add_world(
        quad_mesh(
            Vec3::new(0.0, 0.0, 3.0 - 0.5 * length_m),
            Vec3::Z * (0.5 * length_m + 6.0),
            Vec3::X * (hw + 14.0),
        ),
        Closure::Open,
        Part::Ground,
    );
    let mut faces = Vec::new();
    let mut heights = Vec::new();
    for outward in [-1.0f32, 1.0] {
        let face = cliff_face(&mut rng, outward * hw, outward, length_m, 0.9);
        let back: Vec<Vec2> = face
            .iter()
            .map(|p| Vec2::new(outward * (hw + 2.0), p.y))
            .collect();
        let height_m = rng.range(10.0, 18.0);
        let cliff = extrude_band(&face, &back, 0.0, height_m, Sweep::AlongY);
        let cliff = drop_triangles(cliff, |t| t.iter().all(|p| p.y == 0.0));
        b.add_world(cliff, Closure::ClosedBySupport, Part::Structure);
        faces.push(face);
        heights.push(height_m);
    }
    // Boulders at the cliffs' feet, then blocks between them.
    let mut taken = Footprints::default();
    for (side, face) in faces.iter().enumerate() {
        let inward = if side == 0 { 1.0 } else { -1.0 };
        for _ in 0..6 {
            let r = rng.range(0.3, 1.0);
            let z = rng.range(-length_m + 2.0, -2.0);
            let x = face_x_at(face, z) + inward * (r + rng.range(0.05, 0.3));
            let c = Vec2::new(x, z);
            // The face may step out within the boulder's reach: keep it clear on both sides.
            let near_face = [z - r, z, z + r]
                .iter()
                .any(|&zz| (face_x_at(face, zz) - x).abs() < r + 0.05);
            if !near_face && taken.fits(c, r, 0.1) {
                taken.take(c, r);
                b.add(
                    sphere(r, 24),
                    Closure::Closed,
                    Part::Object,
                    place(glam::DQuat::IDENTITY, Vec3::new(x, r, z)),
                );
            }
        }
    }
    for _ in 0..10 {
        let size = Vec3::new(rng.range(0.4, 1.2), rng.range(0.3, 1.0), rng.range(0.4, 1.2));
        let reach = 0.5 * Vec2::new(size.x, size.z).length();
        let c = Vec2::new(
            rng.range(-hw + reach + 0.1, hw - reach - 0.1),
            rng.range(-length_m + 2.0, -2.0),
        );
        let clear_of_faces = faces.iter().all(|f| {
            [c.y - reach, c.y, c.y + reach]
                .iter()
                .all(|&zz| (face_x_at(f, zz) - c.x).abs() > reach + 0.05)
        });
        if clear_of_faces && taken.fits(c, reach, 0.1) {
            taken.take(c, reach);
            let h = 0.5 * size;
            b.add(
                box_mesh_open_bottom(Vec3::new(-h.x, 0.0, -h.z), Vec3::new(h.x, size.y, h.z)),
                Closure::ClosedBySupport,
                Part::Object,
                place(yaw(rng.unit_circle()), Vec3::new(c.x, 0.0, c.y)),
            );
        }
    }
    let (scene, meshes) = b.finish();
    let bounds = scene.bounds();
    let height_m = heights.iter().copied().fold(0.0, f32::max);
    let cameras = cameras(width_m, height_m, length_m, RADIUS_PER_FEATURE * width_m, &bounds);
    Generated {
        scene,
        meshes,
        cameras,
        feature_size_m: width_m,
    }
}
