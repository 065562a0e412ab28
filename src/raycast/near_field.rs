//! Occlusion rays that share an origin and a maximum length: a reference pixel's N hemisphere
//! rays. [`RayCaster::near_field`] collects, once per origin, the few triangles such a ray can
//! hit at all, four to a packet and four packet boxes to a node; each ray then runs the slab
//! test on those boxes and the watertight test on the packets it enters, and never touches the
//! tree.
//!
//! Why: an AO ray is short (the radius R), so from a given point only the triangles within R
//! matter, typically one to three packets of four, while a traversal from the root tests
//! several boxes and packets per ray. The collection costs about as much as a few rays and is
//! paid once for N of them (N = 1024 for the reference).
//!
//! Exactness: the answer is meant to be the tree's whenever the near field applies. A triangle
//! is left out only when a lower bound on its distance from the origin exceeds the reach by a
//! margin that covers everything the f32 watertight test can accept beyond the exact triangle
//! (see [`may_reach`]); all other rays (longer than the reach, or when more than
//! [`MAX_TRIANGLES`] are near) go to the tree.
//!
//! The margin bounds the edge functions' error with the triangle's 3D altitude; for a ray
//! almost in the plane of a triangle the projected triangle is far thinner, so there the bound
//! is a heuristic rather than a proof: the f32 test itself could then report a spurious hit
//! beyond the reach that the field leaves out. `examples/raybench.rs` checks the whole
//! reference ray list against the tree, and the unit tests against brute force.

use super::triangle::{intersect, ShearedRay, TriangleHit};
use super::wide::{Packet, Shear, Slabs, WideNode};
use super::{valid_ray, Hit, RayCaster};
use glam::{DVec3, Vec3, Vec3A};
use std::cell::Cell;

/// The most triangles a near field holds. Beyond it each ray traverses the tree. Without
/// packet boxes 16 was the fastest of 8, 16 and 32 on `cornell`; with them 64 (at most four
/// box tests per ray) roughly doubled the rate on `thin`, whose fields overflowed at 16, and
/// 128 was slower on `spheres` (measured with `examples/raybench.rs`).
pub const MAX_TRIANGLES: usize = 64;
const MAX_PACKETS: usize = MAX_TRIANGLES / 4;
const MAX_NODES: usize = MAX_PACKETS / 4;

/// Rays may be this much (relative) longer than the reach and still use the near field, so
/// that a unit direction that rounds to a length of 1 + 1 ulp with `t_max = reach` does. Ten
/// times below the relative culling margin of [`may_reach`].
const REACH_SLACK: f64 = 1e-4;

/// Whether a triangle (or every triangle under a box) can be hit within `reach` of the origin.
///
/// `distance` is a lower bound on the distance from the origin to the triangles, `far` an
/// upper bound, `altitude` a lower bound on their smallest altitude, all world units. They are
/// kept unless `distance > reach + 1e-3 (reach + far) + 16 eps far^2 / altitude`:
/// - the relative term covers the f32 rounding of `t`, of `t * |dir|` and the reach slack
///   (each below 1e-4 relative);
/// - the last term covers the watertight test's edge functions: an edge function of vertices
///   at distance `far` carries a rounding error of about `2 eps far^2`, which can move the
///   accepted region off the exact triangle by that divided by the edge length times the
///   distance to the opposite corner, at most `4 eps far^2 / altitude`; 16 leaves a factor
///   of four.
///
/// A non-finite or non-positive altitude keeps everything.
pub(crate) fn may_reach(distance: f64, far: f64, altitude: f64, reach: f64) -> bool {
    let eps = f32::EPSILON as f64;
    let margin = 1e-3 * (reach + far) + 16.0 * eps * far * far / altitude;
    !(altitude > 0.0 && distance > reach + margin)
}

/// The smallest altitude of a triangle (twice its area over its longest edge), in f64 from the
/// f32 corners; 0 for a degenerate one.
pub(crate) fn altitude(p: &[Vec3A; 3]) -> f64 {
    let [a, b, c] = p.map(|v| Vec3::from(v).as_dvec3());
    let twice_area = (b - a).cross(c - a).length();
    let longest = (b - a).length().max((c - b).length()).max((a - c).length());
    if longest > 0.0 && twice_area.is_finite() {
        twice_area / longest
    } else {
        0.0
    }
}

/// Distance from `o` to the box `[lo, hi]` (0 inside) and to its farthest corner.
fn box_distances(o: DVec3, lo: DVec3, hi: DVec3) -> (f64, f64) {
    let gap = (lo - o).max(o - hi).max(DVec3::ZERO);
    let far = (o - lo).abs().max((hi - o).abs());
    (gap.length(), far.length())
}

/// Lower bound on the distance from `o` to the triangle `p`: the larger of the distance to its
/// box and to its plane.
fn triangle_distance(o: DVec3, p: &[DVec3; 3]) -> f64 {
    let (lo, hi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
    let (to_box, _) = box_distances(o, lo, hi);
    let plane = (p[1] - p[0])
        .cross(p[2] - p[0])
        .try_normalize()
        .map_or(0.0, |n| n.dot(o - p[0]).abs());
    to_box.max(plane)
}

/// The triangles that rays from one origin can hit within a reach; see the module docs.
pub struct NearField<'a> {
    caster: &'a RayCaster,
    origin: Vec3,
    /// (reach (1 + REACH_SLACK))^2: the longest ray the field answers, squared.
    reach_squared: f32,
    packets: [Packet; MAX_PACKETS],
    /// Boxes of `packets`, four to a node.
    nodes: [WideNode; MAX_NODES],
    packet_count: usize,
    /// Whether `packets` holds every triangle that may be hit within `reach`; when not (too
    /// many, or an invalid origin or reach), every ray goes to the tree.
    complete: bool,
}

impl RayCaster {
    /// The near field of `origin` for rays that reach at most `reach` world units (`t_max`
    /// times the direction's length). Costs one box query of the tree; allocates nothing.
    pub fn near_field(&self, origin: Vec3, reach: f32) -> NearField<'_> {
        let empty = Packet::new(&[[Vec3A::ZERO; 3]], [0; 4]);
        let mut field = NearField {
            caster: self,
            origin,
            reach_squared: (reach as f64 * (1.0 + REACH_SLACK)).powi(2) as f32,
            packets: [empty; MAX_PACKETS],
            nodes: [WideNode::of_packets(&[], 0); MAX_NODES],
            packet_count: 0,
            complete: false,
        };
        if !origin.is_finite() || reach.is_nan() || reach < 0.0 {
            return field;
        }
        let (o, r) = (origin.as_dvec3(), reach as f64);
        let mut slots = [0usize; MAX_TRIANGLES];
        let mut count = 0usize;
        // Set once more than MAX_TRIANGLES are near: the rest of the query is then skipped.
        let overflow = Cell::new(false);
        self.wide.gather(
            |lo, hi, min_altitude| {
                let (near, far) = box_distances(o, lo.as_dvec3(), hi.as_dvec3());
                !overflow.get() && may_reach(near, far, min_altitude as f64, r)
            },
            |slot| {
                let p = self.corners[slot].map(|v| Vec3::from(v).as_dvec3());
                let far = p.iter().map(|v| (*v - o).length()).fold(0.0, f64::max);
                let kept = may_reach(triangle_distance(o, &p), far, altitude(&self.corners[slot]), r);
                if kept && !overflow.get() {
                    if count == MAX_TRIANGLES {
                        overflow.set(true);
                    } else {
                        slots[count] = slot;
                        count += 1;
                    }
                }
            },
        );
        if overflow.get() {
            return field;
        }
        for (i, chunk) in slots[..count].chunks(4).enumerate() {
            // A short last packet repeats its last triangle (harmless for any-hit).
            let lanes = [0, 1, 2, 3].map(|l| chunk[l.min(chunk.len() - 1)]);
            field.packets[i] = Packet::new(&self.corners, lanes);
        }
        field.packet_count = count.div_ceil(4);
        for (i, node) in field.nodes.iter_mut().enumerate() {
            *node = WideNode::of_packets(&field.packets[..field.packet_count], 4 * i);
        }
        field.complete = true;
        field
    }
}

impl NearField<'_> {
    /// Whether the ray from the field's origin along `dir` hits anything with
    /// `t_min < t <= t_max`: exactly [`RayCaster::occluded`].
    pub fn occluded(&self, dir: Vec3, t_min: f32, t_max: f32) -> bool {
        // Squared, in f32: a few ulps of rounding, far below the slack, and no square root.
        let t = t_min.abs().max(t_max);
        let reach_squared = t * t * dir.length_squared();
        if !(self.complete && reach_squared <= self.reach_squared) {
            return self.caster.occluded(self.origin, dir, t_min, t_max);
        }
        if !valid_ray(self.origin, dir) || self.packet_count == 0 {
            return false;
        }
        let slabs = Slabs::new(self.origin, dir, t_min, t_max);
        // Built at the first packet entered: most rays of an open scene enter none.
        let mut shear: Option<Shear> = None;
        for node in &self.nodes[..self.packet_count.div_ceil(4)] {
            let mut mask = node.entered_by(&slabs);
            while mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let shear = shear.get_or_insert_with(|| Shear::new(self.origin, dir, t_min, t_max));
                if shear.hits_any(&self.packets[node.packet_of(lane)], &self.caster.corners) {
                    return true;
                }
            }
        }
        false
    }

    /// The nearest hit of the ray from the field's origin along `dir` with
    /// `t_min < t <= t_max`: [`RayCaster::nearest_between`] from the field's triangles.
    ///
    /// It enters the same packet boxes as [`NearField::occluded`] and runs the same scalar
    /// watertight test its lanes reproduce, so it finds a hit exactly when that reports one;
    /// among coincident triangles the first in the field's fixed order wins.
    pub fn nearest(&self, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        let t = t_min.abs().max(t_max);
        let reach_squared = t * t * dir.length_squared();
        if !(self.complete && reach_squared <= self.reach_squared) {
            return self.caster.nearest_between(self.origin, dir, t_min, t_max);
        }
        if !valid_ray(self.origin, dir) || self.packet_count == 0 {
            return None;
        }
        let slabs = Slabs::new(self.origin, dir, t_min, t_max);
        // Built at the first packet entered, as for `occluded`.
        let mut rays: Option<(Shear, ShearedRay)> = None;
        let mut best: Option<(usize, TriangleHit)> = None;
        let mut limit = t_max;
        for node in &self.nodes[..self.packet_count.div_ceil(4)] {
            let mut mask = node.entered_by(&slabs);
            while mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let (shear, sheared) = rays.get_or_insert_with(|| {
                    (
                        Shear::new(self.origin, dir, t_min, t_max),
                        ShearedRay::new(self.origin, dir),
                    )
                });
                let packet = &self.packets[node.packet_of(lane)];
                // The SIMD lanes find which triangles are hit; only those get the scalar test,
                // which gives t (and decides exactly as the lanes do).
                let mut hit = shear.hit_lanes(packet, &self.caster.corners);
                let mut previous = usize::MAX;
                while hit != 0 {
                    let slot = packet.lane_slot(hit.trailing_zeros() as usize);
                    hit &= hit - 1;
                    if slot == previous {
                        continue; // padding repeats the packet's last triangle
                    }
                    previous = slot;
                    if let Some(h) = intersect(sheared, &self.caster.corners[slot], t_min, limit) {
                        // Strictly nearer only: ties keep the first found, deterministically.
                        if best.is_none_or(|(_, b)| h.t < b.t) {
                            limit = h.t;
                            best = Some((slot, h));
                        }
                    }
                }
            }
        }
        best.map(|(slot, h)| self.caster.make_hit(slot, h, dir))
    }

    /// Triangles the field holds, or `None` when its rays go to the tree.
    pub fn triangle_count(&self) -> Option<usize> {
        // Duplicated padding lanes are not counted: they repeat the packet's last slot.
        self.complete.then(|| {
            self.packets[..self.packet_count]
                .iter()
                .map(|p| p.distinct_lanes())
                .sum()
        })
    }
}
