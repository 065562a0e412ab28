//! CPU ray caster over a [`FlatMesh`]: a binned-SAH BVH with the watertight ray/triangle test.
//!
//! Three queries: [`RayCaster::nearest`] (closest hit), [`RayCaster::hits_along`] (every
//! surface along a ray, coincident surfaces merged by the same rule the GPU depth peeling
//! uses, see [`same_layer`]) and [`RayCaster::occluded`] (any hit, with early exit).
//!
//! All queries are two-sided (no culling), accept hits with `t_min < t <= t_max`, and never
//! report zero-area triangles. A ray with a non-finite origin, or a zero or non-finite
//! direction, hits nothing. The direction need not be unit length; `t` is in units of its
//! length (so in world units for a unit direction).
//!
//! Why our own BVH rather than the `obvhs` crate (which does use glam 0.34): it is edition
//! 2024 (needs Rust 1.85, the crate promises 1.80), brings five more dependencies, and we need
//! exact control of the all-hits merge rule and of the f32 robustness; the tree here is ~300
//! lines and reaches the throughput the reference needs (see tests/reference.rs).

mod bvh;
mod near_field;
mod traverse;
mod triangle;
mod wide;

pub use near_field::NearField;

use crate::scene::{Aabb, FlatMesh};
use glam::{Vec2, Vec3, Vec3A};
use traverse::{traverse, BoxRay};
use triangle::{intersect, ShearedRay, TriangleHit};

/// Relative part of the layer-merge epsilon: a hit within `1e-5 * t` of the previous kept hit
/// is the same surface. Duplicated or coincident triangles differ by a few ulps (~1e-7
/// relative) after independent rounding, so 1e-5 leaves two orders of magnitude of margin,
/// while real surfaces 1e-5 apart at the same depth are far below any G-buffer's precision.
pub const LAYER_EPSILON_RELATIVE: f32 = 1e-5;
/// Absolute part of the layer-merge epsilon, world units. Only there so that the rule stays
/// meaningful where `1e-5 * t` would underflow; far below the smallest scene scale we support
/// (1e-3, where the relative term is ~1e-8).
pub const LAYER_EPSILON_ABSOLUTE: f32 = 1e-30;

/// The layer-merge rule, shared with the GPU depth peeling: a surface at `t` is the same layer
/// as the previously kept surface at `kept_t <= t` when `t - kept_t <= 1e-5 * kept_t + 1e-30`.
///
/// Along one ray, view depth is `t` times a constant (the cosine to the view axis), so the
/// purely relative part gives the same decision whether it is applied to ray distance (here)
/// or to linear view depth (the peeling pass).
pub fn same_layer(kept_t: f32, t: f32) -> bool {
    t - kept_t <= LAYER_EPSILON_RELATIVE * kept_t + LAYER_EPSILON_ABSOLUTE
}

/// How many f32 ulps (relative to the magnitudes involved) a spawned ray origin is pushed off
/// its surface; see [`Hit::offset_distance`]. The self-intersection unit test
/// (`spawned_rays_do_not_self_intersect_at_any_scale`, 1e-3 to 1e7 scale and a 1e5
/// translation) fails at 0.25 and passes at 1; 8 leaves a factor of 8 of margin while staying
/// far below any geometric feature (8 ulps is 1e-6 relative).
const OFFSET_ULPS: f32 = 8.0;

/// One ray/surface intersection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter (world units for a unit direction).
    pub t: f32,
    /// Index of the triangle in the [`FlatMesh`] (as in [`FlatMesh::triangle`]).
    pub triangle: usize,
    /// Barycentric weights of the triangle's second (`x`) and third (`y`) corner; the first
    /// corner's weight is `1 - x - y`.
    pub bary: Vec2,
    /// Unit face normal from the winding: `normalize(cross(p1 - p0, p2 - p0))`.
    pub geometric_normal: Vec3,
    /// Interpolated vertex normal, renormalised; the geometric normal where the mesh has no
    /// normals or the interpolation degenerates. Not flipped towards the ray.
    pub shading_normal: Vec3,
    /// `dot(geometric_normal, dir) < 0`: the ray sees the side the winding faces.
    pub front_facing: bool,
    /// The hit point, rebuilt from the barycentrics on the triangle (more exact than
    /// `origin + t * dir`: its distance from the plane does not grow with `t`).
    pub position: Vec3,
    /// How far along the geometric normal a new ray's origin must be moved from `position` so
    /// that rounding can never make that ray hit this surface again, in world units:
    /// `8 * eps * (dot(|n_g|, max_i |p_i|) + max_extent(triangle))`. The first term bounds the
    /// rounding of `position` and of the origin itself in the direction that matters (per
    /// component, so a floor at z = 0 translated by 1e5 along x keeps a tiny offset); the
    /// second bounds the intersection test's own error, which grows with the size of the
    /// triangle relative to the ray origin.
    pub offset_distance: f32,
    /// A bound on the error of `position` in any direction, world units:
    /// `8 * eps * (max_i |p_i|_inf + max_extent(triangle))`.
    pub position_error: f32,
}

impl Hit {
    /// A ray origin just off the surface on the side `toward` points to: `position` moved by
    /// [`Hit::offset_distance`] along the geometric normal (flipped to that side) and by
    /// [`Hit::position_error`] along `toward` itself.
    ///
    /// Pass the reversed incoming ray direction as `toward`. The first move keeps rays from
    /// re-hitting this surface. The second handles concave edges: a hit within rounding of
    /// an edge can lie on the *neighbouring* triangle's plane, and rays into that neighbour
    /// would start on it (t <= 0) and leak through. Backing up along the incoming ray moves the
    /// origin into the free space that ray just crossed, off every plane it did not graze.
    pub fn spawn_origin(&self, toward: Vec3) -> Vec3 {
        let n = if self.geometric_normal.dot(toward) < 0.0 {
            -self.geometric_normal
        } else {
            self.geometric_normal
        };
        let back = toward.try_normalize().unwrap_or(n);
        self.position + self.offset_distance * n + self.position_error * back
    }
}

/// A BVH over one mesh's triangles. Owns copies of what it needs; the mesh can be dropped.
#[derive(Clone, Debug)]
pub struct RayCaster {
    /// The binary tree: nearest and all-hits queries.
    nodes: Vec<bvh::Node>,
    /// The same boxes collapsed four-wide: occlusion queries (see `wide.rs` for why both).
    wide: wide::WideBvh,
    /// Triangle corners in leaf order, so a leaf reads one contiguous run; SIMD-aligned for
    /// the intersection test.
    corners: Vec<[Vec3A; 3]>,
    /// Mesh triangle index of each slot of `corners`.
    triangle_of: Vec<u32>,
    /// Vertex normals of each slot; empty when the mesh has none.
    normals: Vec<[Vec3; 3]>,
    skipped: usize,
    bounds: Aabb,
    geometry_hash: u64,
}

impl RayCaster {
    /// Builds the BVH. Triangles with an out-of-range index, a non-finite corner or zero area
    /// are left out (they could never be hit); [`RayCaster::skipped_triangles`] counts them.
    pub fn new(mesh: &FlatMesh) -> RayCaster {
        let has_normals = mesh.normals.len() == mesh.positions.len();
        let mut corners = Vec::with_capacity(mesh.triangle_count());
        let mut normals = Vec::new();
        let mut triangle_of = Vec::with_capacity(mesh.triangle_count());
        let mut bounds = Aabb::EMPTY;
        for (t, idx) in mesh.indices.chunks_exact(3).enumerate() {
            let Some(p) = corners_of(&mesh.positions, idx) else {
                continue;
            };
            if face_normal(&p).is_none() {
                continue;
            }
            p.iter().for_each(|&c| bounds.grow(c));
            corners.push(p);
            triangle_of.push(t as u32);
            if has_normals {
                // A non-finite vertex normal counts as zero, as `GpuMesh::upload` makes it, so
                // the interpolation degenerates (and falls back to the face normal) only where
                // it does on the GPU.
                let n = [idx[0], idx[1], idx[2]].map(|i| {
                    mesh.normals
                        .get(i as usize)
                        .copied()
                        .filter(|n| n.is_finite())
                        .unwrap_or(Vec3::ZERO)
                });
                normals.push(n);
            }
        }
        let prims: Vec<bvh::PrimBounds> = corners.iter().map(bvh::PrimBounds::of).collect();
        let tree = bvh::build(&prims);
        let corners: Vec<[Vec3A; 3]> = tree
            .order
            .iter()
            .map(|&i| corners[i as usize].map(Vec3A::from))
            .collect();
        let reorder =
            |v: &[[Vec3; 3]]| -> Vec<[Vec3; 3]> { tree.order.iter().map(|&i| v[i as usize]).collect() };
        Self {
            skipped: mesh.triangle_count() - corners.len(),
            wide: wide::WideBvh::new(&tree.nodes, &corners),
            corners,
            normals: if has_normals {
                reorder(&normals)
            } else {
                Vec::new()
            },
            triangle_of: tree.order.iter().map(|&i| triangle_of[i as usize]).collect(),
            nodes: tree.nodes,
            bounds,
            geometry_hash: mesh.content_hash(),
        }
    }

    /// Triangles in the BVH.
    pub fn triangle_count(&self) -> usize {
        self.corners.len()
    }

    /// Mesh triangles left out because they can never be hit (see [`RayCaster::new`]).
    pub fn skipped_triangles(&self) -> usize {
        self.skipped
    }

    /// [`FlatMesh::content_hash`] of the mesh this caster was built from.
    pub fn geometry_hash(&self) -> u64 {
        self.geometry_hash
    }

    /// World-space bounds of the triangles in the BVH.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// The nearest hit with `0 < t <= t_max`.
    pub fn nearest(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<Hit> {
        self.nearest_between(origin, dir, 0.0, t_max)
    }

    /// The nearest hit with `t_min < t <= t_max` (the reference clips primary rays to the
    /// camera's near and far planes with it).
    pub fn nearest_between(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        if !valid_ray(origin, dir) {
            return None;
        }
        let sheared = ShearedRay::new(origin, dir);
        let mut best: Option<(usize, TriangleHit)> = None;
        let mut limit = t_max;
        traverse(
            &self.nodes,
            &BoxRay::new(origin, dir),
            t_min,
            &mut limit,
            |s, e, limit| {
                for slot in s..e {
                    if let Some(h) = intersect(&sheared, &self.corners[slot], t_min, *limit) {
                        // Strictly nearer only, so that among coincident triangles the first found
                        // in this fixed traversal order wins, deterministically.
                        if best.is_none_or(|(_, b)| h.t < b.t) {
                            *limit = h.t;
                            best = Some((slot, h));
                        }
                    }
                }
            },
        );
        best.map(|(slot, h)| self.make_hit(slot, h, dir))
    }

    /// Every surface along the ray with `0 < t <= t_max`, sorted by `t`, at most `max_hits` of
    /// them. Hits that [`same_layer`] puts on the previous kept hit are dropped, so duplicated
    /// or coincident triangles give one hit (the nearer, then the lower triangle index).
    pub fn hits_along(&self, origin: Vec3, dir: Vec3, t_max: f32, max_hits: usize) -> Vec<Hit> {
        if !valid_ray(origin, dir) || max_hits == 0 {
            return Vec::new();
        }
        let sheared = ShearedRay::new(origin, dir);
        let mut raw: Vec<(usize, TriangleHit)> = Vec::new();
        let mut limit = t_max;
        traverse(
            &self.nodes,
            &BoxRay::new(origin, dir),
            0.0,
            &mut limit,
            |s, e, limit| {
                for slot in s..e {
                    if let Some(h) = intersect(&sheared, &self.corners[slot], 0.0, *limit) {
                        raw.push((slot, h));
                    }
                }
            },
        );
        raw.sort_by(|a, b| {
            a.1.t
                .total_cmp(&b.1.t)
                .then(self.triangle_of[a.0].cmp(&self.triangle_of[b.0]))
        });
        let mut kept: Vec<Hit> = Vec::new();
        for (slot, h) in raw {
            if kept.last().is_some_and(|k| same_layer(k.t, h.t)) {
                continue;
            }
            if kept.len() == max_hits {
                break;
            }
            kept.push(self.make_hit(slot, h, dir));
        }
        kept
    }

    /// Whether anything is hit with `t_min < t <= t_max`; stops at the first hit found.
    pub fn occluded(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> bool {
        if !valid_ray(origin, dir) {
            return false;
        }
        self.wide.occluded(&self.corners, origin, dir, t_min, t_max)
    }

    fn make_hit(&self, slot: usize, h: TriangleHit, dir: Vec3) -> Hit {
        let p = &self.corners[slot].map(Vec3::from);
        // Never fails: zero-area triangles were left out at build time.
        let geometric = face_normal(p).unwrap_or(Vec3::Z);
        let w = 1.0 - h.u - h.v;
        let shading = self
            .normals
            .get(slot)
            .and_then(|n| (w * n[0] + h.u * n[1] + h.v * n[2]).try_normalize())
            .unwrap_or(geometric);
        let magnitude = p[0].abs().max(p[1].abs()).max(p[2].abs());
        let extent = (p[0].max(p[1]).max(p[2]) - p[0].min(p[1]).min(p[2])).max_element();
        Hit {
            t: h.t,
            triangle: self.triangle_of[slot] as usize,
            bary: Vec2::new(h.u, h.v),
            geometric_normal: geometric,
            shading_normal: shading,
            front_facing: geometric.dot(dir) < 0.0,
            position: w * p[0] + h.u * p[1] + h.v * p[2],
            offset_distance: OFFSET_ULPS * f32::EPSILON * (geometric.abs().dot(magnitude) + extent),
            position_error: OFFSET_ULPS * f32::EPSILON * (magnitude.max_element() + extent),
        }
    }
}

fn valid_ray(origin: Vec3, dir: Vec3) -> bool {
    origin.is_finite() && dir.is_finite() && dir != Vec3::ZERO
}

/// The three entries of `values` a triangle's indices name, if all are in range and finite.
fn corners_of(values: &[Vec3], idx: &[u32]) -> Option<[Vec3; 3]> {
    let get = |i: u32| values.get(i as usize).copied().filter(|v| v.is_finite());
    Some([get(idx[0])?, get(idx[1])?, get(idx[2])?])
}

/// Unit face normal from the winding, computed in f64 so that tiny (1e-3 scale) and huge
/// (1e7 scale) triangles neither underflow nor overflow; `None` for zero area.
fn face_normal(p: &[Vec3; 3]) -> Option<Vec3> {
    let [a, b, c] = p.map(|v| v.as_dvec3());
    let (e1, e2) = (b - a, c - a);
    e1.cross(e2).try_normalize().map(|n| n.as_vec3())
}

#[cfg(test)]
mod tests;
