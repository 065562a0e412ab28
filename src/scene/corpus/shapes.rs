//! Primitive builders the built-in scenes do not have (round shapes, extruded profiles), the
//! placement transforms, and the builder that records how each mesh closes.
//!
//! Everything here uses `+ - * /` and `sqrt` only. Round shapes come from [`circle`], which
//! builds the unit circle by bisection instead of `sin`/`cos` (whose last bit differs between
//! math libraries), so a scene's triangles are the same bits on every platform.

use glam::{DMat3, DMat4, DQuat, DVec2, DVec3, Vec2, Vec3};

use super::{Closure, MeshInfo, Part};
use crate::scene::{Mesh, Node, Scene};

/// The one place where the corpus makes a [`Mesh`] from its parts, so that a new per-mesh
/// field needs one line here. The albedo is a placeholder: `paint` colours every mesh by
/// its part once the scene is generated.
pub(crate) fn mesh(positions: Vec<Vec3>, normals: Vec<Vec3>, indices: Vec<u32>) -> Mesh {
    Mesh {
        positions,
        normals,
        indices,
        albedo: Mesh::DEFAULT_ALBEDO,
    }
}

/// `segments` points of the unit circle, counter-clockwise from (1, 0), point k at angle
/// `2 pi k / segments`. Only `4 * 2^j` and `6 * 2^j` segments can be built exactly (from the
/// square or the hexagon, bisecting by normalising the sum of neighbours); any other count is
/// rounded up to the next of those.
pub(crate) fn circle(segments: u32) -> Vec<DVec2> {
    // The smallest buildable count from each base; take the smaller.
    let from = |base: u32| {
        let mut n = base;
        while n < segments {
            n *= 2;
        }
        n
    };
    let mut points = if from(6) < from(4) {
        let s = 0.75f64.sqrt();
        vec![
            DVec2::new(1.0, 0.0),
            DVec2::new(0.5, s),
            DVec2::new(-0.5, s),
            DVec2::new(-1.0, 0.0),
            DVec2::new(-0.5, -s),
            DVec2::new(0.5, -s),
        ]
    } else {
        vec![DVec2::X, DVec2::Y, DVec2::NEG_X, DVec2::NEG_Y]
    };
    while (points.len() as u32) < segments {
        let n = points.len();
        points = (0..n)
            .flat_map(|k| {
                let (a, b) = (points[k], points[(k + 1) % n]);
                [a, (a + b).normalize()]
            })
            .collect();
    }
    points
}

/// A closed UV sphere of `radius` around the origin with smooth (radial) normals: `segments`
/// around +Y (see [`circle`] for the counts that exist) and `segments / 2` bands from pole to
/// pole. Same layout and winding as `builtin::sphere_mesh` (counter-clockwise from outside,
/// single-vertex poles placed exactly), but trigonometry-free.
pub(crate) fn sphere(radius: f32, segments: u32) -> Mesh {
    let ring = circle(segments);
    let segments = ring.len() as u32;
    let rings = segments / 2;
    let r = radius as f64;
    let mut positions = vec![Vec3::new(0.0, radius, 0.0)];
    let mut normals = vec![Vec3::Y];
    for j in 1..rings {
        // Polar angle 2 pi j / segments: (sin, cos) is the circle point j, rotated.
        let (sin_t, cos_t) = (ring[j as usize].y, ring[j as usize].x);
        for p in &ring {
            let d = DVec3::new(sin_t * p.x, cos_t, sin_t * p.y);
            positions.push((d * r).as_vec3());
            normals.push(d.as_vec3());
        }
    }
    let south = positions.len() as u32;
    positions.push(Vec3::new(0.0, -radius, 0.0));
    normals.push(Vec3::NEG_Y);
    let at = |j: u32, i: u32| 1 + (j - 1) * segments + i % segments;
    let mut indices = Vec::new();
    for i in 0..segments {
        indices.extend_from_slice(&[0, at(1, i + 1), at(1, i)]);
        for j in 1..rings - 1 {
            let (a, b) = (at(j, i), at(j, i + 1));
            let (c, d) = (at(j + 1, i), at(j + 1, i + 1));
            indices.extend_from_slice(&[a, b, c, b, d, c]);
        }
        indices.extend_from_slice(&[at(rings - 1, i), at(rings - 1, i + 1), south]);
    }
    mesh(positions, normals, indices)
}

/// A cylinder of `radius` around the Y axis from `y0` to `y1 > y0` with smooth side normals,
/// and flat caps where asked for. Without a cap the end is open: for a column that a floor or
/// ceiling closes ([`Closure::ClosedBySupport`]).
pub(crate) fn cylinder(radius: f32, y0: f32, y1: f32, segments: u32, caps: [bool; 2]) -> Mesh {
    let ring: Vec<Vec3> = circle(segments)
        .iter()
        .map(|p| Vec3::new((p.x * radius as f64) as f32, 0.0, (p.y * radius as f64) as f32))
        .collect();
    let n = ring.len() as u32;
    let (mut positions, mut normals, mut indices) = (Vec::new(), Vec::new(), Vec::new());
    for &p in &ring {
        positions.extend_from_slice(&[p + Vec3::Y * y0, p + Vec3::Y * y1]);
        let radial = p.normalize();
        normals.extend_from_slice(&[radial, radial]);
    }
    // Side quad i: bottom b_i = 2i, top t_i = 2i + 1; (b_i, t_i, t_i+1) faces outward.
    for i in 0..n {
        let (b0, t0, b1, t1) = (2 * i, 2 * i + 1, 2 * ((i + 1) % n), 2 * ((i + 1) % n) + 1);
        indices.extend_from_slice(&[b0, t0, t1, b0, t1, b1]);
    }
    for (cap, y, up) in [(caps[0], y0, false), (caps[1], y1, true)] {
        if !cap {
            continue;
        }
        let centre = positions.len() as u32;
        let normal = if up { Vec3::Y } else { Vec3::NEG_Y };
        positions.push(Vec3::Y * y);
        normals.push(normal);
        positions.extend(ring.iter().map(|&p| p + Vec3::Y * y));
        normals.extend(vec![normal; ring.len()]);
        for i in 0..n {
            let (a, b) = (centre + 1 + i, centre + 1 + (i + 1) % n);
            if up {
                indices.extend_from_slice(&[centre, b, a]);
            } else {
                indices.extend_from_slice(&[centre, a, b]);
            }
        }
    }
    mesh(positions, normals, indices)
}

/// Which world axis an extruded profile is swept along.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Sweep {
    /// Profile in the (x, y) plane, swept along +Z (arches, walls with doorways).
    AlongZ,
    /// Plan in the (x, z) plane, swept along +Y (walls with a jagged face).
    AlongY,
}

/// A closed solid with face normals: the 2-D band between the polylines `front` and `back`
/// (same length, point `i` of one facing point `i` of the other, each quad
/// `front[i], front[i+1], back[i+1], back[i]` convex), swept from `c0` to `c1 > c0`.
///
/// The outline is `front` followed by `back` reversed; the caps are the band's quads, so no
/// polygon triangulation is needed and the caps share every outline vertex (no T-junctions).
/// The winding is made outward whichever way the outline turns.
pub(crate) fn extrude_band(front: &[Vec2], back: &[Vec2], c0: f32, c1: f32, sweep: Sweep) -> Mesh {
    let n = front.len().min(back.len());
    let outline: Vec<Vec2> = front[..n].iter().chain(back[..n].iter().rev()).copied().collect();
    let m = outline.len();
    let twice_area: f64 = (0..m)
        .map(|k| {
            let (p, q) = (outline[k].as_dvec2(), outline[(k + 1) % m].as_dvec2());
            p.x * q.y - q.x * p.y
        })
        .sum();
    let place = |p: Vec2, c: f32| match sweep {
        Sweep::AlongZ => Vec3::new(p.x, p.y, c),
        Sweep::AlongY => Vec3::new(p.x, c, p.y),
    };
    let positions: Vec<Vec3> = [c0, c1]
        .iter()
        .flat_map(|&c| outline.iter().map(move |&p| place(p, c)))
        .collect();
    let v = |level: usize, k: usize| (level * m + k % m) as u32;
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    for i in 0..n.saturating_sub(1) {
        let q = [i, i + 1, m - 2 - i, m - 1 - i];
        triangles.push([v(1, q[0]), v(1, q[1]), v(1, q[2])]);
        triangles.push([v(1, q[0]), v(1, q[2]), v(1, q[3])]);
        triangles.push([v(0, q[0]), v(0, q[2]), v(0, q[1])]);
        triangles.push([v(0, q[0]), v(0, q[3]), v(0, q[2])]);
    }
    for k in 0..m {
        triangles.push([v(0, k), v(0, k + 1), v(1, k + 1)]);
        triangles.push([v(0, k), v(1, k + 1), v(1, k)]);
    }
    // Outward for a counter-clockwise outline in a right-handed (a, b, sweep) frame; (x, z, y)
    // is left-handed.
    let flip = (twice_area < 0.0) != (sweep == Sweep::AlongY);
    let indices = triangles
        .into_iter()
        .flat_map(|[a, b, c]| if flip { [a, c, b] } else { [a, b, c] })
        .collect();
    mesh(positions, Vec::new(), indices)
}

/// Removes the triangles for which `drop` holds (given the three corners): the faces of a
/// solid that lie on a floor, wall or ceiling and would be coincident with it.
pub(crate) fn drop_triangles(mut m: Mesh, drop: impl Fn([Vec3; 3]) -> bool) -> Mesh {
    let positions = &m.positions;
    let kept: Vec<u32> = m
        .indices
        .chunks_exact(3)
        .filter(|t| !drop([0, 1, 2].map(|k| positions[t[k] as usize])))
        .flatten()
        .copied()
        .collect();
    m.indices = kept;
    m
}

/// Rotation about +Y that turns +X towards the unit vector `dir` of the (x, z) plane, by
/// half-angle formulas (no trigonometry).
pub(crate) fn yaw(dir: Vec2) -> DQuat {
    let d = dir.as_dvec2().normalize();
    // Rotating +X by angle a about +Y gives (cos a, 0, -sin a): a's cosine is d.x, sine -d.y.
    let half_cos = ((1.0 + d.x) * 0.5).max(0.0).sqrt();
    let half_sin = ((1.0 - d.x) * 0.5).max(0.0).sqrt() * if d.y > 0.0 { -1.0 } else { 1.0 };
    DQuat::from_xyzw(0.0, half_sin, 0.0, half_cos).normalize()
}

/// The rotation whose +X is `x_axis` and whose +Y is as close to `up_hint` as that allows.
pub(crate) fn orient(x_axis: DVec3, up_hint: DVec3) -> DQuat {
    let x = x_axis.normalize();
    let y = (up_hint - x * up_hint.dot(x)).normalize();
    DQuat::from_mat3(&DMat3::from_cols(x, y, x.cross(y)))
}

/// Rotation then translation, in f64 (as [`Node::world_from_object`] keeps it).
pub(crate) fn place(rotation: DQuat, translation: Vec3) -> DMat4 {
    DMat4::from_rotation_translation(rotation, translation.as_dvec3())
}

/// Collects meshes, one node each, with what the corpus records about each mesh.
#[derive(Default)]
pub(crate) struct Builder {
    scene: Scene,
    info: Vec<MeshInfo>,
}

impl Builder {
    /// Adds `mesh` placed by `world_from_object`; a mesh without triangles is left out.
    pub fn add(&mut self, mesh: Mesh, closure: Closure, part: Part, world_from_object: DMat4) -> &mut Self {
        if mesh.indices.is_empty() {
            return self;
        }
        self.scene.nodes.push(Node {
            mesh: self.scene.meshes.len(),
            world_from_object,
        });
        self.scene.meshes.push(mesh);
        self.info.push(MeshInfo { closure, part });
        self
    }

    /// [`Builder::add`] of a mesh already in world space.
    pub fn add_world(&mut self, mesh: Mesh, closure: Closure, part: Part) -> &mut Self {
        self.add(mesh, closure, part, DMat4::IDENTITY)
    }

    pub fn finish(self) -> (Scene, Vec<MeshInfo>) {
        (self.scene, self.info)
    }
}

/// Discs already taken on the ground plane, for placing things without overlap.
#[derive(Default)]
pub(crate) struct Footprints {
    discs: Vec<(Vec2, f32)>,
}

impl Footprints {
    /// Whether a disc of `radius` at `centre` stays `gap` clear of every disc taken.
    pub fn fits(&self, centre: Vec2, radius: f32, gap: f32) -> bool {
        self.discs
            .iter()
            .all(|&(c, r)| (c - centre).length() >= r + radius + gap)
    }

    pub fn take(&mut self, centre: Vec2, radius: f32) {
        self.discs.push((centre, radius));
    }

    /// Every disc taken, as (centre, radius).
    pub fn discs(&self) -> impl Iterator<Item = (Vec2, f32)> + '_ {
        self.discs.iter().copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_points_are_unit_and_evenly_spaced() {
        for (asked, built) in [(4, 4), (16, 16), (24, 24), (20, 24), (5, 6), (7, 8)] {
            let c = circle(asked);
            assert_eq!(c.len(), built, "{asked}");
            let chord = (c[1] - c[0]).length();
            for k in 0..c.len() {
                assert!((c[k].length() - 1.0).abs() < 1e-15);
                let step = (c[(k + 1) % c.len()] - c[k]).length();
                assert!((step - chord).abs() < 1e-12, "{asked}: chord {k}");
            }
            // Counter-clockwise: the second point is above the x axis.
            assert!(c[1].y > 0.0);
        }
    }

    #[test]
    fn extrusion_is_outward_for_either_outline_direction_and_sweep() {
        let front = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)];
        let back = [Vec2::new(0.0, 1.0), Vec2::new(1.0, 1.0)];
        for sweep in [Sweep::AlongZ, Sweep::AlongY] {
            for (f, b) in [(&front, &back), (&back, &front)] {
                let m = extrude_band(f, b, 0.0, 2.0, sweep);
                // Signed volume by the divergence theorem: +2 for an outward unit-square prism.
                let volume: f64 = m
                    .indices
                    .chunks_exact(3)
                    .map(|t| {
                        let [a, b, c] = [0, 1, 2].map(|k| m.positions[t[k] as usize].as_dvec3());
                        a.dot(b.cross(c)) / 6.0
                    })
                    .sum();
                assert!((volume - 2.0).abs() < 1e-9, "{sweep:?}: {volume}");
            }
        }
    }

    #[test]
    fn yaw_turns_x_towards_the_direction() {
        for d in [Vec2::X, Vec2::Y, Vec2::NEG_X, Vec2::NEG_Y, Vec2::new(0.6, -0.8)] {
            let x = yaw(d) * DVec3::X;
            let want = DVec3::new(d.x as f64, 0.0, d.y as f64).normalize();
            assert!((x - want).length() < 1e-12, "{d}");
        }
    }
}
