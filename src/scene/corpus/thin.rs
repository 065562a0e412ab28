//! Thin structures: occluders a few centimetres thick, far thinner than the radius.
//!
//! - `Railing`: a deck with a balustrade (posts, a top and a bottom rail, balusters every
//!   10-14 cm), a lattice panel of crossed bars, and a café table with chairs on thin legs.
//!   Balusters and lattice bars touch the rails only end-on; the lattice's horizontal bars
//!   pass 1 cm in front of the vertical ones, so nothing is coincident.
//! - `Foliage`: bushes of one-sided cards (single quads, as alpha-tested foliage is drawn) on
//!   thin stems, behind a picket fence.
//!
//! Cameras: an overview, a close view (along the balustrade, or into a bush), and an
//! off-screen-occluder camera looking down with its top edge 0.3 R in front of the balustrade
//! or the fence.

use glam::{DQuat, Vec2, Vec3};

use super::furniture::{chair, table, SEAT_SIZE_M};
use super::rng::Rng;
use super::shapes::{cylinder, place, yaw, Builder, Footprints};
use super::view::{aim_edge_through, camera, Edge};
use super::{CameraRole, Closure, Generated, Part, RADIUS_PER_FEATURE};
use crate::scene::builtin::{box_faces, box_mesh, box_mesh_open_bottom, push_quad, quad_mesh};
use crate::scene::Mesh;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Variant {
    Railing,
    Foliage,
}

/// Balustrade height, metres (top of the top rail): the usual guard height.
const RAIL_HEIGHT_M: f32 = 1.0;

pub(crate) fn generate(seed: u64, variant: Variant) -> Generated {
    match variant {
        Variant::Railing => railing(seed),
        Variant::Foliage => foliage(seed),
    }
}

/// A bar from `min` to `max` without the faces on the planes y = min.y and y = max.y (it is
/// closed by what it stands on and what rests on it).
fn post(min: Vec3, max: Vec3) -> Mesh {
    box_faces(min, max, |out| out.y == 0.0)
}

/// A balustrade along +X at z = `z_m` from `x0` to `x1`: posts every `post_spacing_m`, a top
/// rail on the posts, a bottom rail between them, balusters every `baluster_spacing_m`.
fn balustrade(b: &mut Builder, x0: f32, x1: f32, z_m: f32, post_spacing_m: f32, baluster_spacing_m: f32) {
    let (post_half, rail_half) = (0.035, 0.04);
    let top_rail_bottom = RAIL_HEIGHT_M - 0.05;
    let (bottom_rail_y0, bottom_rail_y1) = (0.08, 0.12);
    let bays = ((x1 - x0) / post_spacing_m).round().max(1.0) as u32;
    let bay_m = (x1 - x0) / bays as f32;
    let z = |dz: f32| z_m + dz;
    b.add_world(
        box_mesh(
            Vec3::new(x0 - rail_half, top_rail_bottom, z(-rail_half)),
            Vec3::new(x1 + rail_half, RAIL_HEIGHT_M, z(rail_half)),
        ),
        Closure::Closed,
        Part::Object,
    );
    for k in 0..=bays {
        let x = x0 + k as f32 * bay_m;
        b.add_world(
            post(
                Vec3::new(x - post_half, 0.0, z(-post_half)),
                Vec3::new(x + post_half, top_rail_bottom, z(post_half)),
            ),
            Closure::ClosedBySupport,
            Part::Object,
        );
        if k == bays {
            break;
        }
        // The bottom rail runs between two posts, its ends on their faces.
        let (a, c) = (x + post_half, x + bay_m - post_half);
        b.add_world(
            box_faces(
                Vec3::new(a, bottom_rail_y0, z(-0.02)),
                Vec3::new(c, bottom_rail_y1, z(0.02)),
                |out| out.x == 0.0,
            ),
            Closure::ClosedBySupport,
            Part::Object,
        );
        let count = ((c - a) / baluster_spacing_m).floor().max(1.0) as u32;
        let step = (c - a) / count as f32;
        for i in 0..count {
            let bx = a + (i as f32 + 0.5) * step;
            b.add_world(
                post(
                    Vec3::new(bx - 0.01, bottom_rail_y1, z(-0.01)),
                    Vec3::new(bx + 0.01, top_rail_bottom, z(0.01)),
                ),
                Closure::ClosedBySupport,
                Part::Object,
            );
        }
    }
}

fn railing(seed: u64) -> Generated {
    let mut rng = Rng::new("thin-railing", seed);
    let mut b = Builder::default();
    let half_m = 5.0;
    b.add_world(
        quad_mesh(Vec3::ZERO, Vec3::Z * half_m, Vec3::X * half_m),
        Closure::Open,
        Part::Ground,
    );
    let rail_z = rng.range(-3.2, -2.6);
    let (rail_x0, rail_x1) = (rng.range(-4.2, -3.6), rng.range(3.0, 4.2));
    balustrade(
        &mut b,
        rail_x0,
        rail_x1,
        rail_z,
        rng.range(1.2, 1.6),
        rng.range(0.10, 0.14),
    );

    // A lattice along Z on the left: vertical bars standing on the deck, horizontal bars
    // passing 1 cm in front of them (towards +X).
    let lattice_x = rng.range(-3.8, -3.2);
    let (lz0, lz1) = (rail_z + 0.8, rail_z + 0.8 + rng.range(2.0, 3.0));
    let spacing = rng.range(0.18, 0.25);
    let lattice_top = rng.range(1.8, 2.2);
    let columns = ((lz1 - lz0) / spacing).floor() as u32;
    for k in 0..=columns {
        let zk = lz0 + k as f32 * spacing;
        b.add_world(
            box_mesh_open_bottom(
                Vec3::new(lattice_x - 0.015, 0.0, zk - 0.015),
                Vec3::new(lattice_x + 0.015, lattice_top, zk + 0.015),
            ),
            Closure::ClosedBySupport,
            Part::Object,
        );
    }
    let z_end = lz0 + columns as f32 * spacing;
    let mut y = 0.25;
    while y < lattice_top - 0.1 {
        b.add_world(
            box_mesh(
                Vec3::new(lattice_x + 0.025, y - 0.015, lz0 - 0.05),
                Vec3::new(lattice_x + 0.055, y + 0.015, z_end + 0.05),
            ),
            Closure::Closed,
            Part::Object,
        );
        y += spacing;
    }

    // A café table on thin legs with chairs round it, in front of the balustrade.
    let mut taken = Footprints::default();
    let table_centre = Vec2::new(rng.range(-0.5, 1.5), rng.range(0.3, 1.3));
    let table_size = Vec2::splat(rng.range(0.7, 0.9));
    taken.take(table_centre, 0.5 * table_size.length() + 0.75);
    let table_at = place(
        yaw(rng.unit_circle()),
        Vec3::new(table_centre.x, 0.0, table_centre.y),
    );
    table(&mut b, table_at, table_size, 0.03);
    let chairs = 2 + rng.below(3);
    for k in 0..chairs {
        // Chairs on successive sides of the square table, facing it.
        let facing = [Vec2::X, Vec2::Y, Vec2::NEG_X, Vec2::NEG_Y][k as usize];
        let out = 0.5 * table_size.x + 0.1 + 0.5 * SEAT_SIZE_M + rng.range(0.0, 0.15);
        // In the frame turned by yaw(facing), the chair stands at -Z facing +Z: the centre.
        let frame = yaw(facing);
        let local = place(
            frame,
            (frame * glam::DVec3::new(0.0, 0.0, -(out as f64))).as_vec3(),
        );
        chair(&mut b, table_at * local, 0.03);
    }

    let (scene, meshes) = b.finish();
    let bounds = scene.bounds();
    let radius_m = RADIUS_PER_FEATURE * RAIL_HEIGHT_M;
    let fov = 55.0;
    let mid_x = 0.5 * (rail_x0 + rail_x1);
    let mut cameras = vec![
        camera(
            "overview",
            CameraRole::Overview,
            Vec3::new(2.5, 2.4, rail_z + 7.5),
            Vec3::new(-0.5, 0.6, rail_z),
            fov,
            0.1,
            &bounds,
        ),
        camera(
            "along-rail",
            CameraRole::Detail,
            Vec3::new(rail_x1 - 0.8, 1.1, rail_z + 1.4),
            Vec3::new(rail_x0 + 2.0, 0.5, rail_z),
            fov,
            0.05,
            &bounds,
        ),
    ];
    for x in [mid_x, mid_x + 1.5, mid_x - 1.5] {
        let q = Vec3::new(x, 0.0, rail_z + 0.04 + 0.3 * radius_m);
        let eye = Vec3::new(x, 1.2, q.z + 1.8);
        if taken.fits(Vec2::new(eye.x, eye.z), 0.0, 0.3) {
            let target = aim_edge_through(eye, q, fov, Edge::Top);
            cameras.push(camera(
                "rail-edge",
                CameraRole::OffScreenOccluders,
                eye,
                target,
                fov,
                0.05,
                &bounds,
            ));
            break;
        }
    }
    Generated {
        scene,
        meshes,
        cameras,
        feature_size_m: RAIL_HEIGHT_M,
    }
}

fn foliage(seed: u64) -> Generated {
    let mut rng = Rng::new("thin-foliage", seed);
    let mut b = Builder::default();
    let half_m = 6.0;
    b.add_world(
        quad_mesh(Vec3::ZERO, Vec3::Z * half_m, Vec3::X * half_m),
        Closure::Open,
        Part::Ground,
    );

    // The picket fence along X at z = fence_z, pickets towards -Z, rails 1 cm in front (+Z).
    let fence_z = rng.range(1.8, 2.4);
    let (fx0, fx1) = (-4.0, 4.0);
    let picket_spacing = rng.range(0.12, 0.16);
    let fence_height = rng.range(0.8, 1.0);
    let pickets = ((fx1 - fx0) / picket_spacing).floor() as u32;
    for k in 0..=pickets {
        let x = fx0 + k as f32 * picket_spacing;
        b.add_world(
            box_mesh_open_bottom(
                Vec3::new(x - 0.015, 0.0, fence_z - 0.015),
                Vec3::new(x + 0.015, fence_height, fence_z + 0.015),
            ),
            Closure::ClosedBySupport,
            Part::Object,
        );
    }
    for y in [0.25 * fence_height, 0.75 * fence_height] {
        b.add_world(
            box_mesh(
                Vec3::new(fx0 - 0.05, y - 0.02, fence_z + 0.025),
                Vec3::new(fx1 + 0.05, y + 0.02, fence_z + 0.055),
            ),
            Closure::Closed,
            Part::Object,
        );
    }
    let fence_front_z = fence_z + 0.055;

    // Bushes behind the fence: a canopy of random cards round the top of a thin stem.
    let mut taken = Footprints::default();
    let mut diameters_m = Vec::new();
    let mut bush_centres = Vec::new();
    let bushes = 7 + rng.below(4);
    for _ in 0..bushes {
        let r = rng.range(0.4, 0.75);
        for _ in 0..50 {
            let c = Vec2::new(
                rng.range(-4.0 + r, 4.0 - r),
                rng.range(-3.5 + r, fence_z - 0.3 - r),
            );
            if !taken.fits(c, r, 0.2) {
                continue;
            }
            taken.take(c, r);
            let centre_y = 0.8 * r + 0.25 + rng.range(0.0, 0.4);
            let stem_r = rng.range(0.02, 0.03);
            b.add(
                cylinder(stem_r, 0.0, centre_y, 12, [false, true]),
                Closure::ClosedBySupport,
                Part::Object,
                place(DQuat::IDENTITY, Vec3::new(c.x, 0.0, c.y)),
            );
            let mut cards = Mesh::default();
            let count = 80 + rng.below(41);
            let mut made = 0;
            while made < count {
                let p = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                if p.length_squared() > 1.0 {
                    continue;
                }
                let rot = rng.rotation();
                let (w, h) = (rng.range(0.06, 0.15), rng.range(0.06, 0.15));
                let u = (rot * glam::DVec3::X).as_vec3() * w;
                let v = (rot * glam::DVec3::Y).as_vec3() * h;
                let at = Vec3::new(c.x + r * p.x, centre_y + 0.8 * r * p.y, c.y + r * p.z);
                push_quad(&mut cards, at, u, v);
                made += 1;
            }
            b.add_world(cards, Closure::Open, Part::Object);
            diameters_m.push(2.0 * r);
            bush_centres.push((Vec3::new(c.x, centre_y, c.y), r));
            break;
        }
    }
    diameters_m.sort_by(f32::total_cmp);
    let feature_size_m = diameters_m.get(diameters_m.len() / 2).copied().unwrap_or(1.0);
    let radius_m = RADIUS_PER_FEATURE * feature_size_m;

    let (scene, meshes) = b.finish();
    let bounds = scene.bounds();
    let fov = 55.0;
    let mut cameras = vec![camera(
        "overview",
        CameraRole::Overview,
        Vec3::new(1.5, 2.6, fence_z + 5.0),
        Vec3::new(0.0, 0.5, -0.5),
        fov,
        0.1,
        &bounds,
    )];
    // The bush nearest the middle, seen from 0.8 m outside its canopy, from the first of
    // eight directions whose eye is clear of the other bushes and of the fence.
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let directions = [
        (s, s),
        (1.0, 0.0),
        (0.0, 1.0),
        (-s, s),
        (-1.0, 0.0),
        (s, -s),
        (0.0, -1.0),
        (-s, -s),
    ];
    if let Some(&(bush, r)) = bush_centres
        .iter()
        .min_by(|a, b| a.0.length().total_cmp(&b.0.length()))
    {
        let centre = Vec2::new(bush.x, bush.z);
        let clear = |e: Vec2| {
            taken
                .discs()
                .all(|(c, rc)| c == centre || (c - e).length() > rc + 0.2)
                && (e.y - fence_z).abs() > 0.3
        };
        if let Some(eye) = directions
            .iter()
            .map(|&(dx, dz)| centre + Vec2::new(dx, dz) * (r + 0.8))
            .find(|&e| clear(e))
        {
            cameras.push(camera(
                "bush",
                CameraRole::Detail,
                Vec3::new(eye.x, bush.y + 0.4, eye.y),
                bush,
                fov,
                0.05,
                &bounds,
            ));
        }
    }
    let q = Vec3::new(rng.range(-1.5, 1.5), 0.0, fence_front_z + 0.3 * radius_m);
    let eye = Vec3::new(q.x, 1.2, q.z + 1.8);
    let target = aim_edge_through(eye, q, fov, Edge::Top);
    cameras.push(camera(
        "fence-edge",
        CameraRole::OffScreenOccluders,
        eye,
        target,
        fov,
        0.05,
        &bounds,
    ));
    Generated {
        scene,
        meshes,
        cameras,
        feature_size_m,
    }
}
