//! Interiors: a room divided by a partition wall with a doorway into a front and a back room,
//! furnished with tables, chairs and cabinets, and columns in the back room.
//!
//! Cameras: an overview from a front corner under the ceiling, a view through the doorway, and
//! two off-screen-occluder cameras aimed down at the floor: one whose top edge runs just in
//! front of a table (its legs and top just past the border), one just in front of the
//! partition (the wall's foot past the border).

use glam::{DQuat, Vec2, Vec3};

use super::furniture::{cabinet, chair, table, SEAT_SIZE_M, TABLE_HEIGHT_M};
use super::rng::Rng;
use super::shapes::{cylinder, drop_triangles, extrude_band, place, yaw, Builder, Footprints, Sweep};
use super::view::{aim_edge_through, camera, Edge};
use super::{CameraRole, Closure, Generated, Part, RADIUS_PER_FEATURE};
use crate::scene::builtin::quad_mesh;

/// Partition wall thickness, metres.
const PARTITION_M: f32 = 0.15;

/// A placed table: what the table-edge camera aims at.
struct TableSet {
    centre: Vec2,
    /// World direction of the table's long (local X) axis.
    long_axis: Vec2,
    /// Half the table top's length and width.
    half_size_m: Vec2,
}

/// A table of `length_m` (long side) with `per_side` chairs on each long side, somewhere in
/// `lo..hi` (x, z) clear of everything in `taken`.
fn table_set(
    b: &mut Builder,
    rng: &mut Rng,
    taken: &mut Footprints,
    (lo, hi): (Vec2, Vec2),
    length_m: f32,
    per_side: u32,
) -> Option<TableSet> {
    let size = Vec2::new(length_m, rng.range(0.7, 0.9));
    // The chairs reach 0.1 + a seat + up to 0.2 beyond the long sides.
    let reach_m = Vec2::new(0.5 * size.x, 0.5 * size.y + 0.1 + SEAT_SIZE_M + 0.2).length();
    let mut dir = Vec2::new(1.0, rng.range(-0.3, 0.3)).normalize();
    if rng.chance(0.5) {
        dir = dir.perp();
    }
    if hi.x - lo.x < 2.0 * reach_m || hi.y - lo.y < 2.0 * reach_m {
        return None;
    }
    for _ in 0..40 {
        let centre = Vec2::new(
            rng.range(lo.x + reach_m, hi.x - reach_m),
            rng.range(lo.y + reach_m, hi.y - reach_m),
        );
        if !taken.fits(centre, reach_m, 0.1) {
            continue;
        }
        taken.take(centre, reach_m);
        let at = place(yaw(dir), Vec3::new(centre.x, 0.0, centre.y));
        table(b, at, size, 0.05);
        for side in [-1.0f32, 1.0] {
            for k in 0..per_side {
                let x = (k as f32 + 0.5) / per_side as f32 * size.x - 0.5 * size.x;
                let z = side * (0.5 * size.y + 0.1 + 0.5 * SEAT_SIZE_M + rng.range(0.0, 0.2));
                // Facing the table: the +Z side's chairs turn round.
                let facing = if side > 0.0 { Vec2::NEG_X } else { Vec2::X };
                let jitter = yaw(Vec2::new(1.0, rng.range(-0.15, 0.15)));
                let local = place(yaw(facing) * jitter, Vec3::new(x, 0.0, z));
                chair(b, at * local, 0.035);
            }
        }
        return Some(TableSet {
            centre,
            long_axis: dir,
            half_size_m: 0.5 * size,
        });
    }
    None
}

/// A cabinet against one of the walls of the rectangle `lo..hi` (3 cm from it).
fn cabinet_against_wall(b: &mut Builder, rng: &mut Rng, taken: &mut Footprints, lo: Vec2, hi: Vec2) {
    let size = Vec3::new(rng.range(0.8, 1.6), rng.range(0.9, 2.0), rng.range(0.4, 0.6));
    let reach = 0.5 * Vec2::new(size.x, size.z).length();
    for _ in 0..30 {
        // Which wall, and where along it.
        let (centre, facing) = match rng.below(4) {
            0 => (
                Vec2::new(rng.range(lo.x + reach, hi.x - reach), lo.y + 0.03 + 0.5 * size.z),
                Vec2::X,
            ),
            1 => (
                Vec2::new(rng.range(lo.x + reach, hi.x - reach), hi.y - 0.03 - 0.5 * size.z),
                Vec2::NEG_X,
            ),
            2 => (
                Vec2::new(lo.x + 0.03 + 0.5 * size.z, rng.range(lo.y + reach, hi.y - reach)),
                Vec2::Y,
            ),
            _ => (
                Vec2::new(hi.x - 0.03 - 0.5 * size.z, rng.range(lo.y + reach, hi.y - reach)),
                Vec2::NEG_Y,
            ),
        };
        if !taken.fits(centre, reach, 0.1) {
            continue;
        }
        taken.take(centre, reach);
        // Turned so that its depth (local Z) runs away from the wall.
        cabinet(b, place(yaw(facing), Vec3::new(centre.x, 0.0, centre.y)), size);
        return;
    }
}

pub(crate) fn generate(seed: u64) -> Generated {
    let mut rng = Rng::new("interior", seed);
    let width_m = rng.range(6.0, 8.0);
    let depth_m = rng.range(8.0, 10.0);
    let height_m = rng.range(2.6, 3.2);
    let (hw, hd) = (0.5 * width_m, 0.5 * depth_m);
    let partition_z = -hd + depth_m * rng.range(0.4, 0.5);
    let door_width_m = rng.range(0.9, 1.3);
    let door_height_m = rng.range(2.0, 2.2);
    let door_x = rng.range(-hw + 0.8 + 0.5 * door_width_m, hw - 0.8 - 0.5 * door_width_m);
    let (front_z0, back_z1) = (partition_z + 0.5 * PARTITION_M, partition_z - 0.5 * PARTITION_M);

    let mut b = Builder::default();
    // The room's shell, every quad facing inward; its corners are shared exactly.
    b.add_world(
        quad_mesh(Vec3::ZERO, Vec3::Z * hd, Vec3::X * hw),
        Closure::Open,
        Part::Ground,
    );
    let shell = [
        (Vec3::new(0.0, height_m, 0.0), Vec3::X * hw, Vec3::Z * hd),
        (
            Vec3::new(0.0, 0.5 * height_m, -hd),
            Vec3::X * hw,
            Vec3::Y * 0.5 * height_m,
        ),
        (
            Vec3::new(0.0, 0.5 * height_m, hd),
            Vec3::Y * 0.5 * height_m,
            Vec3::X * hw,
        ),
        (
            Vec3::new(-hw, 0.5 * height_m, 0.0),
            Vec3::Y * 0.5 * height_m,
            Vec3::Z * hd,
        ),
        (
            Vec3::new(hw, 0.5 * height_m, 0.0),
            Vec3::Z * hd,
            Vec3::Y * 0.5 * height_m,
        ),
    ];
    for (centre, u, v) in shell {
        b.add_world(quad_mesh(centre, u, v), Closure::Open, Part::Structure);
    }
    // The partition: a slab across the room with the doorway cut out; its ends, top and feet
    // touch the walls, ceiling and floor, so those faces are left out.
    let (d0, d1) = (door_x - 0.5 * door_width_m, door_x + 0.5 * door_width_m);
    let outer = [
        Vec2::new(-hw, 0.0),
        Vec2::new(-hw, height_m),
        Vec2::new(hw, height_m),
        Vec2::new(hw, 0.0),
    ];
    let opening = [
        Vec2::new(d0, 0.0),
        Vec2::new(d0, door_height_m),
        Vec2::new(d1, door_height_m),
        Vec2::new(d1, 0.0),
    ];
    let partition = extrude_band(&outer, &opening, back_z1, front_z0, Sweep::AlongZ);
    let on = |t: [Vec3; 3], f: fn(Vec3) -> f32, v: f32| t.iter().all(|&p| f(p) == v);
    let partition = drop_triangles(partition, |t| {
        on(t, |p| p.x, -hw) || on(t, |p| p.x, hw) || on(t, |p| p.y, 0.0) || on(t, |p| p.y, height_m)
    });
    b.add_world(partition, Closure::ClosedBySupport, Part::Structure);

    let mut taken = Footprints::default();
    // Keep the doorway and the doorway camera's eye free.
    taken.take(Vec2::new(door_x, front_z0 + 0.7), 0.7);
    taken.take(Vec2::new(door_x, back_z1 - 0.7), 0.7);
    let door_eye = Vec3::new(door_x + rng.range(-0.3, 0.3), 1.55, front_z0 + 2.2);
    taken.take(Vec2::new(door_eye.x, door_eye.z), 0.4);

    // Columns in the back room, between floor and ceiling.
    let back_mid_z = 0.5 * (-hd + back_z1);
    for side in [-1.0f32, 1.0] {
        // Near the side walls, leaving the middle of the back room for its table.
        let c = Vec2::new(
            side * (hw - rng.range(0.7, 1.0)),
            back_mid_z + rng.range(-0.3, 0.3),
        );
        let r = rng.range(0.15, 0.22);
        if taken.fits(c, r, 0.3) {
            taken.take(c, r);
            b.add(
                cylinder(r, 0.0, height_m, 24, [false, false]),
                Closure::ClosedBySupport,
                Part::Structure,
                place(DQuat::IDENTITY, Vec3::new(c.x, 0.0, c.y)),
            );
        }
    }

    let front = (Vec2::new(-hw, front_z0), Vec2::new(hw, hd));
    let back = (Vec2::new(-hw, -hd), Vec2::new(hw, back_z1));
    let long_m = rng.range(1.2, 1.8);
    let front_table = table_set(&mut b, &mut rng, &mut taken, front, long_m, 2);
    let short_m = rng.range(0.8, 1.1);
    table_set(&mut b, &mut rng, &mut taken, back, short_m, 1);
    for _ in 0..2 {
        cabinet_against_wall(&mut b, &mut rng, &mut taken, front.0, front.1);
    }
    cabinet_against_wall(&mut b, &mut rng, &mut taken, back.0, back.1);

    let (scene, meshes) = b.finish();
    let bounds = scene.bounds();
    let radius_m = RADIUS_PER_FEATURE * TABLE_HEIGHT_M;
    let fov = 60.0;
    let inside = |p: Vec3| p.x.abs() < hw - 0.3 && p.z < hd - 0.3 && p.z > front_z0 + 0.3;
    let corner_x = if door_x > 0.0 { -1.0 } else { 1.0 };
    let mut cameras = vec![
        camera(
            "overview",
            CameraRole::Overview,
            Vec3::new(corner_x * (hw - 0.35), height_m - 0.3, hd - 0.35),
            Vec3::new(door_x, 0.9, partition_z),
            fov,
            0.05,
            &bounds,
        ),
        camera(
            "doorway",
            CameraRole::Detail,
            door_eye,
            Vec3::new(door_x, 1.1, back_z1 - 2.0),
            fov,
            0.05,
            &bounds,
        ),
    ];
    // Table edge: looking at one end of the table, along its long axis or up to 40 degrees
    // off it, the top edge 0.3 R in front of the table's footprint there.
    if let Some(t) = front_table {
        let across = t.long_axis.perp();
        'table: for end in [1.0f32, -1.0] {
            for turn_deg in [0.0f32, 20.0, -20.0, 40.0, -40.0] {
                let d = Vec2::from_angle(turn_deg.to_radians()).rotate(end * t.long_axis);
                let support =
                    d.dot(t.long_axis).abs() * t.half_size_m.x + d.dot(across).abs() * t.half_size_m.y;
                let q = t.centre - d * (support + 0.3 * radius_m);
                // Close, so that the table's end fills much of the top edge.
                for distance_m in [1.0, 1.2, 1.4] {
                    let eye = Vec3::new(q.x - distance_m * d.x, 0.6, q.y - distance_m * d.y);
                    if inside(eye) && taken.fits(Vec2::new(eye.x, eye.z), 0.0, 0.3) {
                        let target = aim_edge_through(eye, Vec3::new(q.x, 0.0, q.y), fov, Edge::Top);
                        cameras.push(camera(
                            "table-edge",
                            CameraRole::OffScreenOccluders,
                            eye,
                            target,
                            fov,
                            0.05,
                            &bounds,
                        ));
                        break 'table;
                    }
                }
            }
        }
    }
    // Wall edge: facing the partition beside the doorway, the top edge 0.3 R in front of it.
    let parts = [(-hw, d0), (d1, hw)];
    let parts = if d0 + hw > hw - d1 {
        parts
    } else {
        [parts[1], parts[0]]
    };
    'wall: for (x0, x1) in parts {
        for along in [0.5, 0.3, 0.7, 0.15, 0.85] {
            let x = x0 + along * (x1 - x0);
            for distance_m in [2.0, 1.6, 2.4, 1.3] {
                let q = Vec3::new(x, 0.0, front_z0 + 0.3 * radius_m);
                let eye = Vec3::new(x, 1.2, q.z + distance_m);
                if inside(eye) && taken.fits(Vec2::new(eye.x, eye.z), 0.0, 0.3) {
                    let target = aim_edge_through(eye, q, fov, Edge::Top);
                    cameras.push(camera(
                        "wall-edge",
                        CameraRole::OffScreenOccluders,
                        eye,
                        target,
                        fov,
                        0.05,
                        &bounds,
                    ));
                    break 'wall;
                }
            }
        }
    }
    Generated {
        scene,
        meshes,
        cameras,
        feature_size_m: TABLE_HEIGHT_M,
    }
}
