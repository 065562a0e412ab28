//! City blocks: a grid of 5 x 5 or 6 x 6 blocks, each a 15 cm kerbed slab carrying 4-9 buildings
//! (taller towards the middle, some with a tower set back on the roof, roof plant boxes),
//! streets 10-14 m wide with bins, benches, bollards and kiosks on the pavements. The city
//! is 230-360 m across; the radius is half a storey (1.5 m), so the scene is more than a
//! hundred radii across, and at the middle of the aerial view the radius spans less than a
//! pixel at 160 x 120 (about three at 640 x 480).
//!
//! Cameras: an aerial overview, a view along a street at eye height, and an
//! off-screen-occluder camera a quarter of a radius above the street beside the kerb,
//! bottom edge level: pavement and kerb just below the frame, the facades' feet in it.

use glam::{Vec2, Vec3};

use super::rng::Rng;
use super::shapes::Builder;
use super::view::{aim_edge_through, camera, Edge};
use super::{CameraRole, Closure, Generated, Part, RADIUS_PER_FEATURE};
use crate::scene::builtin::{box_mesh_open_bottom, quad_mesh};

/// One storey, metres: the city's feature size.
const STOREY_M: f32 = 3.0;
/// Kerb height, metres.
const KERB_M: f32 = 0.15;
/// Pavement width between the kerb and the building line, metres.
const PAVEMENT_M: f32 = 3.0;

/// An open-bottom box standing on `y0`, footprint `lo..hi` in (x, z).
fn block(b: &mut Builder, lo: Vec2, hi: Vec2, y0: f32, height_m: f32, part: Part) {
    b.add_world(
        box_mesh_open_bottom(Vec3::new(lo.x, y0, lo.y), Vec3::new(hi.x, y0 + height_m, hi.y)),
        Closure::ClosedBySupport,
        part,
    );
}

/// A building on the lot `lo..hi` standing on the kerb slab, perhaps with a set-back tower and
/// plant boxes on the roof.
fn building(b: &mut Builder, rng: &mut Rng, lo: Vec2, hi: Vec2, height_m: f32) {
    block(b, lo, hi, KERB_M, height_m, Part::Structure);
    let mut roof = (lo, hi, KERB_M + height_m);
    if rng.chance(0.3) {
        let inset = (hi - lo) * rng.range(0.15, 0.3);
        let tower_m = height_m * rng.range(0.3, 0.8);
        block(b, lo + inset, hi - inset, roof.2, tower_m, Part::Structure);
        roof = (lo + inset, hi - inset, roof.2 + tower_m);
    }
    // Plant boxes in separate quarters of the roof, so they never touch.
    let (rlo, rhi, ry) = roof;
    let quarter = 0.5 * (rhi - rlo);
    for q in 0..4 {
        if !rng.chance(0.35) || quarter.min_element() < 3.0 {
            continue;
        }
        let cell_lo = rlo + Vec2::new((q % 2) as f32, (q / 2) as f32) * quarter;
        let size = Vec2::new(rng.range(1.0, 2.5), rng.range(1.0, 2.5)).min(quarter - Vec2::splat(1.0));
        let at = cell_lo + Vec2::splat(0.5) + (quarter - Vec2::splat(1.0) - size) * rng.unit();
        block(b, at, at + size, ry, rng.range(1.0, 2.5), Part::Object);
    }
}

/// Street furniture along one side of a block: (length along the street, height, depth).
const FURNITURE: [(f32, f32, f32); 4] = [
    (0.6, 1.0, 0.6),
    (1.8, 0.45, 0.5),
    (0.25, 0.9, 0.25),
    (2.0, 2.5, 2.0),
];

pub(crate) fn generate(seed: u64) -> Generated {
    let mut rng = Rng::new("city", seed);
    let blocks = 5 + rng.below(2) as usize;
    let block_m = rng.range(34.0, 44.0);
    let street_m = rng.range(10.0, 14.0);
    let extent_m = blocks as f32 * block_m + (blocks + 1) as f32 * street_m;
    let half = 0.5 * extent_m;
    let mut b = Builder::default();
    b.add_world(
        quad_mesh(Vec3::ZERO, Vec3::Z * (half + 20.0), Vec3::X * (half + 20.0)),
        Closure::Open,
        Part::Ground,
    );
    let origin = |k: usize| -half + street_m + k as f32 * (block_m + street_m);
    for bj in 0..blocks {
        for bi in 0..blocks {
            let lo = Vec2::new(origin(bi), origin(bj));
            let hi = lo + Vec2::splat(block_m);
            block(&mut b, lo, hi, 0.0, KERB_M, Part::Ground);
            // Taller towards the middle of the city.
            let centrality = 1.0 - 0.6 * (0.5 * (lo + hi)).length() / half;
            let (nx, nz) = (2 + rng.below(2), 2 + rng.below(2));
            let inner_lo = lo + Vec2::splat(PAVEMENT_M);
            let lot = (hi - lo - Vec2::splat(2.0 * PAVEMENT_M)) / Vec2::new(nx as f32, nz as f32);
            for j in 0..nz {
                for i in 0..nx {
                    let lot_lo = inner_lo + lot * Vec2::new(i as f32, j as f32);
                    // Gaps between buildings of 0.5-2 m (half on each side), or none.
                    let gap = if rng.chance(0.3) {
                        0.0
                    } else {
                        rng.range(0.25, 1.0)
                    };
                    let (l, h) = (lot_lo + Vec2::splat(gap), lot_lo + lot - Vec2::splat(gap));
                    let u = rng.unit();
                    let height_m = 6.0 + 54.0 * u * u * centrality;
                    // Neighbours without a gap would share a wall: keep 5 cm between them.
                    building(
                        &mut b,
                        &mut rng,
                        l + Vec2::splat(0.025),
                        h - Vec2::splat(0.025),
                        height_m,
                    );
                }
            }
            // Furniture 0.8 m in from the kerb along each of the four sides.
            for side in 0..4 {
                let mut s = rng.range(2.0, 8.0);
                while s < block_m - 4.0 {
                    let (len, height, depth) =
                        FURNITURE[if rng.chance(0.1) { 3 } else { rng.below(3) as usize }];
                    let along = side % 2 == 0;
                    let inset = 0.8 + 0.5 * depth;
                    let c = match side {
                        0 => Vec2::new(lo.x + s, lo.y + inset),
                        1 => Vec2::new(lo.x + inset, lo.y + s),
                        2 => Vec2::new(lo.x + s, hi.y - inset),
                        _ => Vec2::new(hi.x - inset, lo.y + s),
                    };
                    let half_size = if along {
                        Vec2::new(0.5 * len, 0.5 * depth)
                    } else {
                        Vec2::new(0.5 * depth, 0.5 * len)
                    };
                    block(&mut b, c - half_size, c + half_size, KERB_M, height, Part::Object);
                    s += len + rng.range(5.0, 14.0);
                }
            }
        }
    }
    let (scene, meshes) = b.finish();
    let bounds = scene.bounds();
    let radius_m = RADIUS_PER_FEATURE * STOREY_M;
    // The street along Z left of the middle block column.
    let street_x = origin(blocks / 2) - 0.5 * street_m;
    let kerb_x = street_x + 0.5 * street_m;
    let low = Vec3::new(kerb_x - 0.6, 0.25 * radius_m, half - 10.0);
    let ahead = Vec3::new(kerb_x + 1.0, low.y, low.z - 60.0);
    let fov = 55.0;
    let cameras = vec![
        camera(
            "aerial",
            CameraRole::Overview,
            Vec3::new(0.55 * extent_m, 0.45 * extent_m, 0.75 * extent_m),
            Vec3::ZERO,
            45.0,
            // The nearest geometry is at least a quarter of the city minus 20 m away: a near
            // plane far out keeps the depth buffer's precision at the city's far side.
            0.1 * extent_m,
            &bounds,
        ),
        camera(
            "street",
            CameraRole::Detail,
            Vec3::new(street_x + 1.5, 1.7, half + 5.0),
            Vec3::new(street_x, 8.0, 0.0),
            fov,
            0.5,
            &bounds,
        ),
        camera(
            "kerb-edge",
            CameraRole::OffScreenOccluders,
            low,
            aim_edge_through(low, ahead, fov, Edge::Bottom),
            fov,
            0.3,
            &bounds,
        ),
    ];
    Generated {
        scene,
        meshes,
        cameras,
        feature_size_m: STOREY_M,
    }
}
