//! Built-in procedural scenes: small, exactly known geometry with a stated purpose, a default
//! camera and a default AO radius, so that tests, benchmarks and outside checks can run
//! without any file.
//!
//! Conventions: world +Y is up, units are "metres" of a room-sized scene (a few units across).
//! Every closed object is a closed mesh wound counter-clockwise seen from outside (the
//! right-hand rule gives the outward normal). Boxes have unshared vertices per face so their
//! normals are crisp; spheres share vertices and carry smooth normals. No two surfaces of a
//! scene are coincident (they would z-fight and duplicate peeled layers): an object that
//! rests on a floor has no bottom face, the floor closes it.
//!
//! Colours: every mesh has a linear-RGB albedo ([`Mesh::albedo`]). Neutral surfaces keep
//! [`Mesh::DEFAULT_ALBEDO`]; `cornell` has the classic red and green side walls, and the
//! objects of the other scenes have moderate colours (no channel above 0.8), so that bounced
//! light shows a visible tint without any surface reflecting nearly everything.
//!
//! Depth complexity (the number of distinct surfaces a primary ray of the default camera
//! crosses) at the image centre, which `tests/scenes.rs` checks, and its maximum over a
//! 160 x 120 image (from the ray-cast preview in the same file; it grows a little with
//! resolution and aspect as more rays clip edges):
//!
//! | scene | centre | max | why |
//! |---|---|---|---|
//! | `cornell` | 1 | 3 | centre: back wall; through a block: block front, back, floor or wall |
//! | `halo` | 3 | 3 | slab front, slab back, wall |
//! | `nested` | 6 | 6 | entry and exit of each of three nested closed boxes |
//! | `thin` | 3 | 7 | centre: middle pillar front and back, wall; a rail, a picket and a pillar in line give 7 |
//! | `stairs` | 1 | 2 | one tread; a few rays graze a step edge or a side wall |
//! | `spheres` | 3 | 3 | entry and exit of the large sphere, the floor behind it |
//! | `plane` | 1 | 1 | the plane |
//! | `grazing` | 1 | 5 | the ground; a cube (front, back) in front of the ground or another cube |

use std::f32::consts::PI;

use glam::{DMat4, DQuat, DVec3, Vec3};

use super::{Mesh, Node, Scene};
use crate::camera::{Camera, DepthMode, Projection};

/// A built-in scene with everything needed to render it without further input.
#[derive(Clone, Debug)]
pub struct BuiltinScene {
    pub name: &'static str,
    /// What the scene exists to test, and its depth complexity.
    pub purpose: &'static str,
    pub scene: Scene,
    pub camera: Camera,
    /// Default near-field AO radius R, in world units.
    pub radius: f32,
}

/// Names accepted by [`builtin`], in the order the benchmark sweeps them.
pub const BUILTIN_NAMES: &[&str] = &[
    "cornell", "halo", "nested", "thin", "stairs", "spheres", "plane", "grazing",
];

/// The built-in scene called `name`, or `None` for an unknown name.
pub fn builtin(name: &str) -> Option<BuiltinScene> {
    match name {
        "cornell" => Some(cornell()),
        "halo" => Some(halo()),
        "nested" => Some(nested()),
        "thin" => Some(thin()),
        "stairs" => Some(stairs()),
        "spheres" => Some(spheres()),
        "plane" => Some(plane()),
        "grazing" => Some(grazing()),
        _ => None,
    }
}

// ---------------------------------------------------------------------------------------------
// Colours (linear RGB)
// ---------------------------------------------------------------------------------------------

/// The Cornell box's white, red and green (the measured reflectances that the usual
/// renderer test scenes use, linear RGB), so that colour bleeding looks as it does there.
const CORNELL_WHITE: Vec3 = Vec3::new(0.725, 0.71, 0.68);
const CORNELL_RED: Vec3 = Vec3::new(0.63, 0.065, 0.05);
const CORNELL_GREEN: Vec3 = Vec3::new(0.14, 0.45, 0.091);
/// Saturated but not extreme object colours: a strong tint in bounced light, albedo well
/// below 1.
const BLUE: Vec3 = Vec3::new(0.15, 0.25, 0.6);
const OCHRE: Vec3 = Vec3::new(0.6, 0.45, 0.2);
const ORANGE: Vec3 = Vec3::new(0.8, 0.4, 0.1);
const YELLOW: Vec3 = Vec3::new(0.75, 0.7, 0.2);
/// Unpainted wood and concrete: the darker, less saturated surfaces of real rooms.
const WOOD: Vec3 = Vec3::new(0.4, 0.26, 0.13);
const CONCRETE: Vec3 = Vec3::new(0.5, 0.5, 0.48);

/// `mesh` with albedo `albedo`.
fn coloured(mut mesh: Mesh, albedo: Vec3) -> Mesh {
    mesh.albedo = albedo;
    mesh
}

// ---------------------------------------------------------------------------------------------
// Geometry helpers
// ---------------------------------------------------------------------------------------------

/// Appends a flat quad with centre `centre` and half-extent vectors `u`, `v` to `mesh`. The
/// corners are `centre -u -v`, `+u -v`, `+u +v`, `-u +v` in that (counter-clockwise) order,
/// so the front side, and the normal, is `u x v`. Four fresh vertices keep the normal crisp.
pub(crate) fn push_quad(mesh: &mut Mesh, centre: Vec3, u: Vec3, v: Vec3) {
    let normal = u.cross(v).normalize();
    let first = mesh.positions.len() as u32;
    mesh.positions
        .extend_from_slice(&[centre - u - v, centre + u - v, centre + u + v, centre - u + v]);
    mesh.normals.extend_from_slice(&[normal; 4]);
    mesh.indices
        .extend_from_slice(&[first, first + 1, first + 2, first, first + 2, first + 3]);
}

/// A single quad: corners `centre -u -v`, `+u -v`, `+u +v`, `-u +v`, facing `u x v`.
pub fn quad_mesh(centre: Vec3, u: Vec3, v: Vec3) -> Mesh {
    let mut mesh = Mesh::default();
    push_quad(&mut mesh, centre, u, v);
    mesh
}

/// The six faces of an axis-aligned box, each as (outward axis, u axis, v axis) with
/// `u x v = outward`, so that [`push_quad`] winds every face counter-clockwise from outside.
const BOX_FACES: [(Vec3, Vec3, Vec3); 6] = [
    (Vec3::X, Vec3::Y, Vec3::Z),
    (Vec3::NEG_X, Vec3::Z, Vec3::Y),
    (Vec3::Y, Vec3::Z, Vec3::X),
    (Vec3::NEG_Y, Vec3::X, Vec3::Z),
    (Vec3::Z, Vec3::X, Vec3::Y),
    (Vec3::NEG_Z, Vec3::Y, Vec3::X),
];

/// Box faces from `min` to `max` whose outward axis passes `keep`, facing outward.
pub(crate) fn box_faces(min: Vec3, max: Vec3, keep: impl Fn(Vec3) -> bool) -> Mesh {
    let centre = 0.5 * (min + max);
    let half = 0.5 * (max - min);
    let mut mesh = Mesh::default();
    for (out, u, v) in BOX_FACES {
        if keep(out) {
            push_quad(&mut mesh, centre + out * half, u * half, v * half);
        }
    }
    mesh
}

/// A closed axis-aligned box: 6 faces, 24 vertices, outward normals.
pub fn box_mesh(min: Vec3, max: Vec3) -> Mesh {
    box_faces(min, max, |_| true)
}

/// A box without its bottom (-Y) face, for objects that stand on a floor: the floor closes
/// it, and a bottom face would be coincident with the floor.
pub fn box_mesh_open_bottom(min: Vec3, max: Vec3) -> Mesh {
    box_faces(min, max, |out| out != Vec3::NEG_Y)
}

/// A closed UV sphere with smooth (radial) normals: `segments` around the Y axis, `rings`
/// bands from pole to pole. The poles are single vertices and the seam is shared, so the
/// mesh is watertight; every triangle is wound counter-clockwise seen from outside.
/// `segments` is raised to at least 3 and `rings` to at least 2.
pub fn sphere_mesh(centre: Vec3, radius: f32, segments: u32, rings: u32) -> Mesh {
    let segments = segments.max(3);
    let rings = rings.max(2);
    // Direction for polar angle theta (from +Y) and azimuth phi. With this parametrisation,
    // (theta, phi) -> (theta, phi + d) -> (theta + d, phi) is counter-clockwise from outside.
    let dir = |theta: f32, phi: f32| Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
    let mut mesh = Mesh::default();
    // The poles are placed exactly, so a sphere of centre height `radius` touches y = 0 in
    // exactly one point (contact without intersection).
    mesh.positions.push(centre + Vec3::Y * radius);
    mesh.normals.push(Vec3::Y);
    for j in 1..rings {
        let theta = PI * j as f32 / rings as f32;
        for i in 0..segments {
            let d = dir(theta, 2.0 * PI * i as f32 / segments as f32);
            mesh.positions.push(centre + d * radius);
            mesh.normals.push(d);
        }
    }
    let south = mesh.positions.len() as u32;
    mesh.positions.push(centre - Vec3::Y * radius);
    mesh.normals.push(Vec3::NEG_Y);

    // Vertex of ring j (1..rings) and segment i (wrapping), as laid out above.
    let at = |j: u32, i: u32| 1 + (j - 1) * segments + i % segments;
    for i in 0..segments {
        mesh.indices.extend_from_slice(&[0, at(1, i + 1), at(1, i)]);
        for j in 1..rings - 1 {
            let (a, b) = (at(j, i), at(j, i + 1));
            let (c, d) = (at(j + 1, i), at(j + 1, i + 1));
            mesh.indices.extend_from_slice(&[a, b, c, b, d, c]);
        }
        mesh.indices
            .extend_from_slice(&[at(rings - 1, i), at(rings - 1, i + 1), south]);
    }
    mesh
}

/// Collects meshes, each placed by its own node.
#[derive(Default)]
struct SceneBuilder {
    scene: Scene,
}

impl SceneBuilder {
    /// Adds a mesh whose vertices are already in world space.
    fn add(&mut self, mesh: Mesh) -> &mut Self {
        self.add_at(mesh, DMat4::IDENTITY)
    }

    fn add_at(&mut self, mesh: Mesh, world_from_object: DMat4) -> &mut Self {
        self.scene.nodes.push(Node {
            mesh: self.scene.meshes.len(),
            world_from_object,
        });
        self.scene.meshes.push(mesh);
        self
    }

    fn build(self) -> Scene {
        self.scene
    }
}

/// A perspective camera with standard depth (the default mode of the renderer).
fn perspective(eye: Vec3, target: Vec3, fov_y_deg: f32, near: f32, far: f32) -> Camera {
    Camera::look_at(
        eye,
        target,
        Vec3::Y,
        Projection::Perspective {
            fov_y_rad: fov_y_deg.to_radians(),
            near,
            far,
            depth: DepthMode::Standard,
        },
    )
}

/// A horizontal quad at height `y` facing up, spanning `x0..x1` and `z0..z1`.
fn floor_quad(y: f32, x0: f32, x1: f32, z0: f32, z1: f32) -> Mesh {
    let centre = Vec3::new(0.5 * (x0 + x1), y, 0.5 * (z0 + z1));
    // Z x X = +Y: the quad faces up.
    quad_mesh(centre, Vec3::Z * 0.5 * (z1 - z0), Vec3::X * 0.5 * (x1 - x0))
}

/// A vertical quad in the plane z = `z` facing +Z, spanning `x0..x1` and `y0..y1`.
fn wall_facing_pos_z(z: f32, x0: f32, x1: f32, y0: f32, y1: f32) -> Mesh {
    let centre = Vec3::new(0.5 * (x0 + x1), 0.5 * (y0 + y1), z);
    // X x Y = +Z.
    quad_mesh(centre, Vec3::X * 0.5 * (x1 - x0), Vec3::Y * 0.5 * (y1 - y0))
}

// ---------------------------------------------------------------------------------------------
// The scenes
// ---------------------------------------------------------------------------------------------

/// A 4 x 4 x 4 room open towards the camera, with a tall and a short block standing on the
/// floor, each turned about Y: wall-wall, wall-floor and block-floor creases and contact.
fn cornell() -> BuiltinScene {
    // Room: x, z in -2..2, y in 0..4; 4 units is the classic Cornell box proportion at a size
    // where a 0.75 radius is "near field" (under a fifth of the room).
    let h = 2.0;
    let mut b = SceneBuilder::default();
    // Inward-facing walls (u x v points into the room). No front wall: the camera looks in.
    // White floor, ceiling and back wall; red left and green right wall, as in the original.
    let wall = |centre: Vec3, u: Vec3, v: Vec3, albedo: Vec3| coloured(quad_mesh(centre, u, v), albedo);
    b.add(wall(
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::Z * h,
        Vec3::X * h,
        CORNELL_WHITE,
    )) // floor, +Y
    .add(wall(
        Vec3::new(0.0, 2.0 * h, 0.0),
        Vec3::X * h,
        Vec3::Z * h,
        CORNELL_WHITE,
    )) // ceiling, -Y
    .add(wall(
        Vec3::new(0.0, h, -h),
        Vec3::X * h,
        Vec3::Y * h,
        CORNELL_WHITE,
    )) // back wall, +Z
    .add(wall(Vec3::new(-h, h, 0.0), Vec3::Y * h, Vec3::Z * h, CORNELL_RED)) // left wall, +X
    .add(wall(
        Vec3::new(h, h, 0.0),
        Vec3::Z * h,
        Vec3::Y * h,
        CORNELL_GREEN,
    )); // right wall, -X

    // Blocks of footprint 1.1 x 1.1 (half-diagonal 0.78): placed so their turned footprints
    // stay 0.35+ from the walls and from each other, and clear of x = 0, where the centre ray
    // runs. They stand on the floor (no bottom face) and are placed by node transforms.
    let half = 0.55;
    let block = |height: f32| {
        let mesh = box_mesh_open_bottom(Vec3::new(-half, 0.0, -half), Vec3::new(half, height, half));
        coloured(mesh, CORNELL_WHITE)
    };
    let place = |x: f64, z: f64, yaw_deg: f64| {
        DMat4::from_rotation_translation(
            DQuat::from_rotation_y(yaw_deg.to_radians()),
            DVec3::new(x, 0.0, z),
        )
    };
    // 17 degrees: the classic Cornell box turn, so no block face is parallel to a wall.
    b.add_at(block(2.2), place(-0.85, -0.7, 17.0))
        .add_at(block(1.1), place(0.85, 0.8, -17.0));

    BuiltinScene {
        name: "cornell",
        purpose: "room with two blocks: wall/floor creases and block-floor contact; \
                  1 layer at the centre (back wall), 3 through a block",
        scene: b.build(),
        // From 6.2 in front of the room's centre the 50 degree frustum just fits inside the
        // 4-unit opening at a square aspect (half height at z = 2 is 1.96). Nearest geometry
        // is 4.2 away, farthest 8.2: near 2 and far 10 bracket it with room to spare.
        camera: perspective(
            Vec3::new(0.0, 2.0, 6.2),
            Vec3::new(0.0, 2.0, 0.0),
            50.0,
            2.0,
            10.0,
        ),
        // A fifth of the room: dark creases and contact shadows, open walls stay bright.
        radius: 0.75,
    }
}

/// A closed slab floating 0.6 in front of a wall: a single-layer method sees a depth
/// discontinuity and treats the slab as infinitely thick, darkening the wall around its
/// silhouette (a halo) where the real geometry leaves the space behind the slab free.
fn halo() -> BuiltinScene {
    let mut b = SceneBuilder::default();
    // Wall 12 x 8: larger than the frustum at the wall (16:9 included), so every pixel
    // around the slab sees wall and the halo is never cut off by sky.
    b.add(wall_facing_pos_z(0.0, -6.0, 6.0, -2.0, 6.0));
    // Slab 2 x 1.5 x 0.25, its back face 0.6 from the wall: thinner than R and closer than R,
    // so both the slab's thickness and the free gap matter within the radius.
    // Blue, so that its bounce onto the grey wall is told apart from the wall's own light.
    b.add(coloured(
        box_mesh(Vec3::new(-1.0, 1.25, 0.6), Vec3::new(1.0, 2.75, 0.85)),
        BLUE,
    ));
    BuiltinScene {
        name: "halo",
        purpose: "slab floating in front of a wall: single-layer halos; 3 layers at the centre \
                  (slab front, slab back, wall), 1 elsewhere",
        scene: b.build(),
        // Off-axis (right and above) so the slab's side faces and the gap are visible.
        // Nearest geometry ~4.0 away, farthest wall corner ~9.9: near 2, far 12.
        camera: perspective(
            Vec3::new(1.2, 2.6, 5.0),
            Vec3::new(0.0, 2.0, 0.0),
            50.0,
            2.0,
            12.0,
        ),
        // Larger than the 0.6 gap so a correct method darkens the wall behind the slab a
        // little, and a single-layer one far too much around it.
        radius: 0.8,
    }
}

/// Three nested closed boxes around the origin (half sizes 1.5, 1.0, 0.5; gaps 0.5). Every
/// pixel's depth complexity is twice the number of boxes its ray passes through: 6 in the
/// inner box's footprint (the image centre), 4 in the middle one's, 2 in the outer one's.
fn nested() -> BuiltinScene {
    let mut b = SceneBuilder::default();
    // A different colour per shell, so each deeper layer's surface can be told by its colour.
    for (half, albedo) in [(1.5, Mesh::DEFAULT_ALBEDO), (1.0, OCHRE), (0.5, BLUE)] {
        b.add(coloured(box_mesh(Vec3::splat(-half), Vec3::splat(half)), albedo));
    }
    BuiltinScene {
        name: "nested",
        purpose: "three nested closed boxes: known depth complexity, 6 layers through the \
                  centre, 4 through the middle box, 2 through the outer box only",
        scene: b.build(),
        // Right of and above the axis so three faces of each box are seen at useful angles.
        // The centre ray meets every face away from its diagonal (x:y:z = 2.5:2:4.5), so its
        // crossings are unambiguous. Nearest corner ~3.2 away, farthest ~8.0: near 2, far 10.
        camera: perspective(Vec3::new(2.5, 2.0, 4.5), Vec3::ZERO, 50.0, 2.0, 10.0),
        // Under the 0.5 gap between shells, so a shell face's centre is not occluded by the
        // next shell; layer 0 (the convex outer box) has AO 1 everywhere.
        radius: 0.4,
    }
}

/// Thin pillars in front of a wall and a fence of thin pickets and rails: thin occluders
/// that single-layer methods over-darken (they cannot tell thin from thick).
fn thin() -> BuiltinScene {
    let mut b = SceneBuilder::default();
    // Floor 6 x 5 and a back wall, meeting in a crease at z = -2; the wall is 4.5 high so it
    // fills the frame behind the pillars.
    b.add(floor_quad(0.0, -3.0, 3.0, -2.0, 3.0))
        .add(wall_facing_pos_z(-2.0, -3.0, 3.0, 0.0, 4.5));
    // Five pillars 0.1 x 2.5 x 0.1, 1 apart, 1 in front of the wall: 0.1 is a fraction of R.
    // Painted pillars, a wooden fence.
    for k in -2..=2 {
        let x = k as f32;
        b.add(coloured(
            box_mesh_open_bottom(Vec3::new(x - 0.05, 0.0, -1.05), Vec3::new(x + 0.05, 2.5, -0.95)),
            CORNELL_WHITE,
        ));
    }
    // Fence: 17 pickets 0.04 x 1.0 x 0.04 every 0.25 (a few pixels wide at the default view).
    for k in 0..17 {
        let x = -2.0 + 0.25 * k as f32;
        b.add(coloured(
            box_mesh_open_bottom(Vec3::new(x - 0.02, 0.0, 0.78), Vec3::new(x + 0.02, 1.0, 0.82)),
            WOOD,
        ));
    }
    // Two rails 4.2 x 0.04 x 0.04, 0.02 in front of the pickets: close but never touching,
    // so no faces are coincident or intersecting.
    for y in [0.35, 0.8] {
        b.add(coloured(
            box_mesh(Vec3::new(-2.1, y - 0.02, 0.84), Vec3::new(2.1, y + 0.02, 0.88)),
            WOOD,
        ));
    }
    BuiltinScene {
        name: "thin",
        purpose: "thin pillars and a fence of thin pickets and rails: thin occluders; 3 layers \
                  at the centre (middle pillar front and back, wall)",
        scene: b.build(),
        // Looks over the fence (top at 1.0) onto the middle pillar. The floor at the bottom
        // of the frame is ~2 away, the far wall corners ~8: near 1, far 10.
        camera: perspective(
            Vec3::new(0.35, 1.4, 4.5),
            Vec3::new(0.0, 0.9, -1.0),
            55.0,
            1.0,
            10.0,
        ),
        // 0.5: five pillar widths, so the thin-versus-thick difference dominates.
        radius: 0.5,
    }
}

/// A flight of six steps between two side walls, with a floor before it and a landing and a
/// wall after it: step creases (tread-riser) and wall-step creases.
fn stairs() -> BuiltinScene {
    // Rise 0.2 and run 0.35: ordinary stair proportions at a "metre" scale.
    let (steps, rise, run) = (6, 0.2_f32, 0.35_f32);
    let half_width = 1.25;
    let landing_end_z = -(steps as f32) * run - 1.2;
    let top_y = steps as f32 * rise;
    let wall_top_y = 3.0;
    let mut b = SceneBuilder::default();
    // One continuous surface of floor, risers and treads: consecutive quads share their
    // edge exactly, so the stair profile has no cracks. Concrete steps between white walls.
    let mut profile = coloured(Mesh::default(), CONCRETE);
    // Floor from z = 3 to the first riser.
    push_quad(
        &mut profile,
        Vec3::new(0.0, 0.0, 1.5),
        Vec3::Z * 1.5,
        Vec3::X * half_width,
    );
    for i in 0..steps {
        let z = -(i as f32) * run;
        let (y0, y1) = (i as f32 * rise, (i + 1) as f32 * rise);
        // Riser: facing +Z (X x Y).
        push_quad(
            &mut profile,
            Vec3::new(0.0, 0.5 * (y0 + y1), z),
            Vec3::X * half_width,
            Vec3::Y * 0.5 * rise,
        );
        // Tread: facing +Y (Z x X); the last one runs on as the landing.
        let z_end = if i + 1 == steps { landing_end_z } else { z - run };
        push_quad(
            &mut profile,
            Vec3::new(0.0, y1, 0.5 * (z + z_end)),
            Vec3::Z * 0.5 * (z - z_end),
            Vec3::X * half_width,
        );
    }
    b.add(profile);
    // Wall at the end of the landing, standing on it.
    b.add(coloured(
        wall_facing_pos_z(landing_end_z, -half_width, half_width, top_y, wall_top_y),
        CORNELL_WHITE,
    ));
    // Side walls from the floor level up, facing into the corridor; the steps end on them.
    let (z0, z1) = (landing_end_z, 3.0);
    let wall_centre = |x: f32| Vec3::new(x, 0.5 * wall_top_y, 0.5 * (z0 + z1));
    let (half_y, half_z) = (0.5 * wall_top_y, 0.5 * (z1 - z0));
    // Left wall faces +X (Y x Z), right wall faces -X (Z x Y).
    let side_wall = |x: f32, u: Vec3, v: Vec3| coloured(quad_mesh(wall_centre(x), u, v), CORNELL_WHITE);
    b.add(side_wall(-half_width, Vec3::Y * half_y, Vec3::Z * half_z))
        .add(side_wall(half_width, Vec3::Z * half_z, Vec3::Y * half_y));
    BuiltinScene {
        name: "stairs",
        purpose: "six steps between two walls: tread-riser and wall-step creases; 1 layer at \
                  the centre (a tread)",
        scene: b.build(),
        // From the foot of the stairs, above eye height of the landing, looking up the
        // flight. The side walls beside the camera are ~1 away, the far corners ~7: near
        // 0.5, far 9.
        camera: perspective(
            Vec3::new(0.5, 1.7, 3.2),
            Vec3::new(0.0, 0.5, -1.2),
            55.0,
            0.5,
            9.0,
        ),
        // 0.3: between the rise (0.2) and the run (0.35), so each crease is resolved on its
        // own step without reaching the next one.
        radius: 0.3,
    }
}

/// Spheres resting on a floor, each touching it in one point: contact AO under curved
/// surfaces, and a sphere-sphere gap.
fn spheres() -> BuiltinScene {
    let mut b = SceneBuilder::default();
    b.add(floor_quad(0.0, -3.0, 3.0, -3.0, 3.0));
    // 48 x 24: silhouettes and normals smooth at the default view; a few thousand triangles.
    let (segments, rings) = (48, 24);
    // Centres at height = radius (touching the floor); pairwise centre distances exceed the
    // sum of radii by at least 0.2, so no two spheres touch.
    // One colour per sphere on a grey floor: each contact shadow picks up its sphere's tint.
    for (x, z, r, albedo) in [
        (0.0, 0.0, 0.8, CORNELL_RED),
        (1.4, 0.6, 0.5, BLUE),
        (-1.2, 0.9, 0.3, YELLOW),
        (-0.5, 1.3, 0.2, CORNELL_GREEN),
    ] {
        b.add(coloured(
            sphere_mesh(Vec3::new(x, r, z), r, segments, rings),
            albedo,
        ));
    }
    BuiltinScene {
        name: "spheres",
        purpose: "spheres resting on a plane: contact AO; 3 layers at the centre (large sphere \
                  entry and exit, floor)",
        scene: b.build(),
        // Looking down at ~17 degrees onto the large sphere. The floor at the bottom edge is
        // ~2 away, the far floor corners ~8.4: near 1, far 11.
        camera: perspective(
            Vec3::new(0.3, 1.9, 4.5),
            Vec3::new(0.0, 0.5, 0.0),
            55.0,
            1.0,
            11.0,
        ),
        // 0.5: about the middle sphere's radius; contact darkening spans a visible ring.
        radius: 0.5,
    }
}

/// One plane and nothing else, seen obliquely: the true AO is exactly 1 everywhere, so any
/// darkening is self-occlusion error of the method (typical at oblique angles).
fn plane() -> BuiltinScene {
    let mut b = SceneBuilder::default();
    // 16 x 16: the plane fills the lower part of the frame; above it is sky.
    b.add(floor_quad(0.0, -8.0, 8.0, -8.0, 8.0));
    BuiltinScene {
        name: "plane",
        purpose: "one plane seen obliquely: AO must be 1 everywhere; 1 layer",
        scene: b.build(),
        // Looking down at ~27 degrees. The plane at the bottom edge is ~2.9 away (view
        // depth), the far corners ~14.6: near 1, far 20.
        camera: perspective(
            Vec3::new(0.0, 2.5, 4.0),
            Vec3::new(0.0, 0.0, -1.0),
            50.0,
            1.0,
            20.0,
        ),
        // Any radius must give 1; 1.0 is large enough to expose self-occlusion errors.
        radius: 1.0,
    }
}

/// `plane` with one 0.4-unit closed box floating 0.6 above its middle: a second (and third)
/// layer only where the box is, a few percent of the screen. Not in [`BUILTIN_NAMES`]: it is
/// the scene on which tile lists (deeper-layer work only near the box) are tested and timed
/// (`tests/plan.rs`, `bench --tiles`). Radius 0.5: about 15 px at 160x120, so the tiles within
/// reach of the box stay a minority.
pub fn plane_with_floating_box() -> BuiltinScene {
    let mut scene = plane();
    scene.radius = 0.5;
    scene
        .scene
        .meshes
        .push(box_mesh(Vec3::new(-0.2, 0.6, -1.2), Vec3::new(0.2, 1.0, -0.8)));
    scene.scene.nodes.push(Node {
        mesh: scene.scene.meshes.len() - 1,
        world_from_object: DMat4::IDENTITY,
    });
    scene
}

/// A 400 x 400 ground plane seen from 0.25 above it, so it runs to the horizon; a row of
/// small cubes off to the side at doubling distances shows how contact AO survives the
/// steep depth gradients and the loss of depth precision with distance.
fn grazing() -> BuiltinScene {
    let mut b = SceneBuilder::default();
    // 400 x 400: at 0.25 above it, the far edge is within ~0.04 degrees of the horizon.
    b.add(floor_quad(0.0, -200.0, 200.0, -200.0, 200.0));
    // Cubes of 0.5 standing on the plane at x = 1 (clear of the centre ray), 3 to 48 away.
    // Orange cubes on the grey ground: easy to find at a distance.
    for z in [-3.0, -6.0, -12.0, -24.0, -48.0] {
        b.add(coloured(
            box_mesh_open_bottom(Vec3::new(0.75, 0.0, z - 0.25), Vec3::new(1.25, 0.5, z + 0.25)),
            ORANGE,
        ));
    }
    BuiltinScene {
        name: "grazing",
        purpose: "ground plane running to the horizon, camera low: grazing angles and a large \
                  depth range; 1 layer at the centre (the plane)",
        scene: b.build(),
        // Pitched ~2 degrees down: the horizon is just above the centre. The plane at the
        // bottom edge is ~0.45 away, its far corners ~284: near 0.1, far 300.
        camera: perspective(
            Vec3::new(0.0, 0.25, 2.0),
            Vec3::new(0.0, -0.5, -20.0),
            55.0,
            0.1,
            300.0,
        ),
        // 0.5: the cubes' size, twice the camera height: nearby ground pixels span many
        // pixels of radius, distant ones less than one.
        radius: 0.5,
    }
}
