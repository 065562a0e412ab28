//! Tables, chairs and cabinets, shared by the interiors and the thin-structure scenes.
//!
//! Parts that meet are never coincident: a leg has no top or bottom face (the floor and the
//! table top close it), a chair back has no bottom face (the seat closes it). Each part is
//! its own mesh under the piece's placement.

use glam::{DMat4, Vec2, Vec3};

use super::shapes::Builder;
use super::{Closure, Part};
use crate::scene::builtin::{box_faces, box_mesh, box_mesh_open_bottom};

/// Top surface height of a table, metres: an ordinary dining table.
pub(crate) const TABLE_HEIGHT_M: f32 = 0.74;
const TABLE_TOP_THICKNESS_M: f32 = 0.04;
/// Seat height, metres: an ordinary chair.
const SEAT_HEIGHT_M: f32 = 0.45;
/// Seat width and depth, metres.
pub(crate) const SEAT_SIZE_M: f32 = 0.42;

/// A square leg from `y0` to `y1` centred at (x, z) of the piece, without top and bottom.
fn leg(b: &mut Builder, at: DMat4, centre: Vec2, half_width: f32, y0: f32, y1: f32) {
    let min = Vec3::new(centre.x - half_width, y0, centre.y - half_width);
    let max = Vec3::new(centre.x + half_width, y1, centre.y + half_width);
    b.add(
        box_faces(min, max, |out| out.y == 0.0),
        Closure::ClosedBySupport,
        Part::Object,
        at,
    );
}

/// A table standing on y = 0 of `at`, its top `size_m.x` along +X and `size_m.y` along +Z,
/// centred on the origin, with four legs `leg_m` wide.
pub(crate) fn table(b: &mut Builder, at: DMat4, size_m: Vec2, leg_m: f32) {
    let half = 0.5 * size_m;
    let under_top = TABLE_HEIGHT_M - TABLE_TOP_THICKNESS_M;
    b.add(
        box_mesh(
            Vec3::new(-half.x, under_top, -half.y),
            Vec3::new(half.x, TABLE_HEIGHT_M, half.y),
        ),
        Closure::Closed,
        Part::Object,
        at,
    );
    // Legs inset from the corners by their own width, as on most tables.
    let inset = half - Vec2::splat(1.5 * leg_m);
    for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        leg(
            b,
            at,
            Vec2::new(sx * inset.x, sz * inset.y),
            0.5 * leg_m,
            0.0,
            under_top,
        );
    }
}

/// A chair standing on y = 0 of `at`, facing +Z (the back at -Z), with legs `leg_m` wide.
pub(crate) fn chair(b: &mut Builder, at: DMat4, leg_m: f32) {
    let h = 0.5 * SEAT_SIZE_M;
    let seat_bottom = SEAT_HEIGHT_M - 0.04;
    b.add(
        box_mesh(Vec3::new(-h, seat_bottom, -h), Vec3::new(h, SEAT_HEIGHT_M, h)),
        Closure::Closed,
        Part::Object,
        at,
    );
    let inset = h - 0.5 * leg_m;
    for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        leg(
            b,
            at,
            Vec2::new(sx * inset, sz * inset),
            0.5 * leg_m,
            0.0,
            seat_bottom,
        );
    }
    // The back stands on the seat's rear edge; 0.45 tall, 0.03 thick.
    b.add(
        box_mesh_open_bottom(
            Vec3::new(-h, SEAT_HEIGHT_M, -h),
            Vec3::new(h, SEAT_HEIGHT_M + 0.45, -h + 0.03),
        ),
        Closure::ClosedBySupport,
        Part::Object,
        at,
    );
}

/// A cabinet standing on y = 0 of `at`: `size_m` wide (X), deep (Z) and tall (Y), centred on
/// the origin in X and Z.
pub(crate) fn cabinet(b: &mut Builder, at: DMat4, size_m: Vec3) {
    let h = 0.5 * size_m;
    b.add(
        box_mesh_open_bottom(Vec3::new(-h.x, 0.0, -h.z), Vec3::new(h.x, size_m.y, h.z)),
        Closure::ClosedBySupport,
        Part::Object,
        at,
    );
}
