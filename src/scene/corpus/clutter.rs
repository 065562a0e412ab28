//! Clutter: random boxes and spheres over an 8 m square floor, at two densities. About half
//! rest on the floor (boxes turned about the vertical, spheres touching it in one point), the
//! rest float at up to 2.6 m, boxes turned at random. Bounding spheres keep every two objects
//! apart (5 cm at least), so no surfaces meet or cross.
//!
//! Cameras: an overview from above one side, a low view from another (objects in front of
//! objects), and an off-screen-occluder camera looking down at the floor with its top edge
//! 0.3 R in front of a resting object.

use glam::{DQuat, Vec2, Vec3};

use super::rng::Rng;
use super::shapes::{place, sphere, yaw, Builder};
use super::view::{aim_edge_through, camera, Edge};
use super::{CameraRole, Closure, Generated, Part, RADIUS_PER_FEATURE};
use crate::scene::builtin::{box_mesh, box_mesh_open_bottom, quad_mesh};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Density {
    /// 16 objects.
    Sparse,
    /// 52 objects (as many as the outside scene that showed the failures).
    Dense,
}

/// Half the side of the square the objects stand in, metres.
const HALF_M: f32 = 4.0;
/// Highest centre of a floating object, metres.
const TOP_M: f32 = 2.6;
/// Sphere tessellation: 24 x 12 keeps a 0.5 m sphere's silhouette within ~1 cm.
const SPHERE_SEGMENTS: u32 = 24;

/// A placed object, for spacing and for aiming the edge camera.
struct Placed {
    /// Centre of the bounding sphere.
    centre: Vec3,
    bound_m: f32,
    /// For resting objects: the distance from the centre to the footprint's edge along each
    /// horizontal unit direction (a box's support function; a sphere's radius).
    support: Option<Support>,
}

#[derive(Clone, Copy)]
enum Support {
    Box { axis: Vec2, half: Vec2 },
    Round(f32),
}

impl Support {
    fn along(self, d: Vec2) -> f32 {
        match self {
            Support::Box { axis, half } => d.dot(axis).abs() * half.x + d.dot(axis.perp()).abs() * half.y,
            Support::Round(r) => r,
        }
    }
}

pub(crate) fn generate(seed: u64, density: Density) -> Generated {
    let (stream, count) = match density {
        Density::Sparse => ("clutter-sparse", 16),
        Density::Dense => ("clutter-dense", 52),
    };
    let mut rng = Rng::new(stream, seed);
    let mut b = Builder::default();
    let floor_half_m = HALF_M + 4.0;
    b.add_world(
        quad_mesh(Vec3::ZERO, Vec3::Z * floor_half_m, Vec3::X * floor_half_m),
        Closure::Open,
        Part::Ground,
    );
    let mut placed: Vec<Placed> = Vec::new();
    let mut sizes_m: Vec<f32> = Vec::new();
    for _ in 0..count {
        let is_box = rng.chance(0.6);
        let resting = rng.chance(0.55);
        let mut size = Vec3::new(rng.range(0.3, 1.1), rng.range(0.3, 1.1), rng.range(0.3, 1.1));
        let mut radius = rng.range(0.2, 0.55);
        for attempt in 0..1000 {
            // Where the floor is crowded, shrink the object a little every 100 tries, so that
            // every scene has its full count.
            if attempt % 100 == 99 {
                size *= 0.85;
                radius *= 0.85;
            }
            let bound_m = if is_box { 0.5 * size.length() } else { radius };
            let x = rng.range(-HALF_M + bound_m, HALF_M - bound_m);
            let z = rng.range(-HALF_M + bound_m, HALF_M - bound_m);
            let y = match (resting, is_box) {
                (true, true) => 0.5 * size.y,
                (true, false) => radius,
                (false, _) => rng.range(bound_m + 0.15, TOP_M.max(bound_m + 0.3)),
            };
            let centre = Vec3::new(x, y, z);
            if placed
                .iter()
                .any(|p| (p.centre - centre).length() < p.bound_m + bound_m + 0.05)
            {
                continue;
            }
            let support = match (resting, is_box) {
                (true, true) => {
                    let axis = rng.unit_circle();
                    let h = 0.5 * size;
                    b.add(
                        box_mesh_open_bottom(Vec3::new(-h.x, 0.0, -h.z), Vec3::new(h.x, size.y, h.z)),
                        Closure::ClosedBySupport,
                        Part::Object,
                        place(yaw(axis), Vec3::new(x, 0.0, z)),
                    );
                    Some(Support::Box {
                        axis,
                        half: Vec2::new(h.x, h.z),
                    })
                }
                (true, false) => {
                    b.add(
                        sphere(radius, SPHERE_SEGMENTS),
                        Closure::Closed,
                        Part::Object,
                        place(DQuat::IDENTITY, centre),
                    );
                    Some(Support::Round(radius))
                }
                (false, true) => {
                    b.add(
                        box_mesh(-0.5 * size, 0.5 * size),
                        Closure::Closed,
                        Part::Object,
                        place(rng.rotation(), centre),
                    );
                    None
                }
                (false, false) => {
                    b.add(
                        sphere(radius, SPHERE_SEGMENTS),
                        Closure::Closed,
                        Part::Object,
                        place(rng.rotation(), centre),
                    );
                    None
                }
            };
            placed.push(Placed {
                centre,
                bound_m,
                support,
            });
            sizes_m.push(if is_box {
                (size.x + size.y + size.z) / 3.0
            } else {
                2.0 * radius
            });
            break;
        }
    }
    sizes_m.sort_by(f32::total_cmp);
    let feature_size_m = sizes_m.get(sizes_m.len() / 2).copied().unwrap_or(0.6);
    let radius_m = RADIUS_PER_FEATURE * feature_size_m;

    let (scene, meshes) = b.finish();
    let bounds = scene.bounds();
    let fov = 55.0;
    let mut cameras = vec![
        camera(
            "overview",
            CameraRole::Overview,
            Vec3::new(0.55 * HALF_M, 1.05 * HALF_M, 1.9 * HALF_M),
            Vec3::new(0.0, 0.6, 0.0),
            fov,
            0.1,
            &bounds,
        ),
        // Low and long (35 degrees): the objects line up in depth.
        camera(
            "low",
            CameraRole::Detail,
            Vec3::new(-2.6 * HALF_M, 1.6, -0.9 * HALF_M),
            Vec3::new(0.0, 0.3, 0.2 * HALF_M),
            35.0,
            0.1,
            &bounds,
        ),
    ];
    // The edge camera looks squarely at the widest face of a resting box (the widest box
    // first), 1.4 m back and 0.8 m up, so that the face runs along the top edge; spheres are
    // tried last, from eight directions.
    let mut candidates: Vec<(f32, Vec2, Vec2)> = Vec::new();
    for p in &placed {
        let centre = Vec2::new(p.centre.x, p.centre.z);
        match p.support {
            Some(Support::Box { axis, half }) => {
                for (normal, width) in [
                    (axis, half.y),
                    (-axis, half.y),
                    (axis.perp(), half.x),
                    (-axis.perp(), half.x),
                ] {
                    candidates.push((width, centre, -normal));
                }
            }
            Some(Support::Round(_)) => {
                let s = std::f32::consts::FRAC_1_SQRT_2;
                for (dx, dz) in [
                    (1.0, 0.0),
                    (s, s),
                    (0.0, 1.0),
                    (-s, s),
                    (-1.0, 0.0),
                    (-s, -s),
                    (0.0, -1.0),
                    (s, -s),
                ] {
                    candidates.push((0.0, centre, Vec2::new(dx, dz)));
                }
            }
            None => {}
        }
    }
    // Stable: equal widths keep their placement order.
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
    let support_of = |c: Vec2| {
        placed
            .iter()
            .find(|p| Vec2::new(p.centre.x, p.centre.z) == c)
            .and_then(|p| p.support)
    };
    for (_, centre, d) in candidates {
        let Some(support) = support_of(centre) else {
            continue;
        };
        let q = centre - d * (support.along(d) + 0.3 * radius_m);
        let eye = Vec3::new(q.x - 1.4 * d.x, 0.8, q.y - 1.4 * d.y);
        let clear = placed.iter().all(|o| (o.centre - eye).length() > o.bound_m + 0.3);
        if clear && eye.x.abs() < floor_half_m - 0.2 && eye.z.abs() < floor_half_m - 0.2 {
            let target = aim_edge_through(eye, Vec3::new(q.x, 0.0, q.y), fov, Edge::Top);
            cameras.push(camera(
                "object-edge",
                CameraRole::OffScreenOccluders,
                eye,
                target,
                fov,
                0.1,
                &bounds,
            ));
            break;
        }
    }
    Generated {
        scene,
        meshes,
        cameras,
        feature_size_m,
    }
}
