//! The occlusion (any-hit) path: a 4-wide BVH collapsed from the binary SAH tree, whose
//! traversal tests four child boxes, and then four triangles, at a time on SSE lanes (glam's
//! `Vec4`, so no `unsafe` and a scalar build wherever glam has no SIMD).
//!
//! Why a second tree rather than a wide tree for everything: occlusion rays are N of the N + 1
//! rays per reference pixel, and any-hit has no "first found wins" rule, so visiting order
//! cannot change its answer. The binary tree keeps the nearest and all-hits queries, whose
//! tie-breaking between coincident triangles follows its order.
//!
//! Why the answer is exactly the binary traversal's: each lane computes the same expressions in
//! the same order as the scalar code ([`super::traverse`]'s slab test, the watertight test in
//! [`super::triangle`]; glam adds no fused multiply-adds), so every box and every triangle gets
//! the same decision (up to the sign of a zero, which no comparison sees). Lanes whose edge
//! functions are exactly zero go to the scalar test, which redoes them in f64. The wide tree's
//! boxes are boxes of the binary tree, and a leaf is reached when the boxes on its path pass,
//! a subset of the binary path's boxes; since the slab test is conservative, the set of
//! triangles tested includes every one the binary traversal could report.

use super::bvh::Node;
use super::near_field::altitude;
use super::traverse::{safe_recip, ROBUST_EXIT};
use super::triangle::{intersect, ShearedRay};
use glam::{Vec3, Vec3A, Vec4};

/// A binary subtree holding at most this many triangles becomes one wide leaf (two packets):
/// testing eight triangles as two 4-lane packets costs about as much as two more box tests,
/// and saves the node visits below it. Measured on `cornell`, `halo` and `thin` with
/// `examples/raybench.rs`; see the README's ground-truth paragraph.
const LEAF_TRIANGLES: usize = 8;

/// Entries the traversal stack holds without allocating. Deeper stacks spill into a `Vec`:
/// a wide node is at most as deep as the binary node it came from (up to `MAX_DEPTH`), and
/// each level leaves at most three siblings, so the bound is 3 * MAX_DEPTH, but the built-in
/// scenes never need more than a handful; a fixed array of that bound would be zeroed on
/// every ray (a measured 3% of the ray time).
const INLINE_STACK: usize = 32;

/// Four children: boxes as one `Vec4` per axis and bound (lane i = child i).
#[derive(Clone, Copy, Debug)]
pub(crate) struct WideNode {
    min: [Vec4; 3],
    max: [Vec4; 3],
    /// Inner child: its node index. Leaf child: its first packet.
    child: [u32; 4],
    /// 0 for an inner child, otherwise the leaf's number of packets.
    packets: [u32; 4],
    /// Bit i is set when child i exists.
    valid: u32,
    /// The smallest altitude of a triangle under child i, world units (see
    /// `near_field::altitude`): how far [`WideBvh::gather`] may trust box distances.
    min_altitude: [f32; 4],
}

impl WideNode {
    /// No valid lane: what a node is before its children are filled in.
    const EMPTY: WideNode = WideNode {
        min: [Vec4::ZERO; 3],
        max: [Vec4::ZERO; 3],
        child: [0; 4],
        packets: [0; 4],
        valid: 0,
        min_altitude: [0.0; 4],
    };

    /// A node whose up to four children are the leaves `packets[first + i]`, one packet each,
    /// boxed by the packets' own triangles (so [`Slabs::enters`] never culls a triangle the
    /// watertight test would hit, for the same reason the tree's boxes do not).
    pub fn of_packets(packets: &[Packet], first: usize) -> Self {
        let mut node = WideNode::EMPTY;
        for (lane, p) in packets.iter().skip(first).take(4).enumerate() {
            for axis in 0..3 {
                let c = |k: usize| p.corner[k][axis];
                node.min[axis][lane] = c(0).min(c(1)).min(c(2)).min_element();
                node.max[axis][lane] = c(0).max(c(1)).max(c(2)).max_element();
            }
            node.child[lane] = (first + lane) as u32;
            node.packets[lane] = 1;
            node.valid |= 1 << lane;
        }
        node
    }

    /// Bit i set when child i exists and the ray enters its box.
    #[inline(always)]
    pub fn entered_by(&self, slabs: &Slabs) -> u32 {
        slabs.enters(self) & self.valid
    }

    /// The packet of child `lane` (for nodes built by [`WideNode::of_packets`]).
    pub fn packet_of(&self, lane: usize) -> usize {
        self.child[lane] as usize
    }
}

/// Four triangles, corner c's coordinate on axis a in `corner[c][a]`, lane i = triangle i. A
/// leaf whose size is not a multiple of four repeats its last triangle, which cannot change
/// an any-hit answer.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Packet {
    corner: [[Vec4; 3]; 3],
    /// The caster's slot of each lane, for the scalar re-test.
    slot: [u32; 4],
}

impl Packet {
    /// The triangles `corners[slots[lane]]`.
    pub fn new(corners: &[[Vec3A; 3]], slots: [usize; 4]) -> Self {
        let mut p = Packet {
            corner: [[Vec4::ZERO; 3]; 3],
            slot: slots.map(|s| s as u32),
        };
        for (lane, &slot) in slots.iter().enumerate() {
            for (c, corner) in corners[slot].iter().enumerate() {
                for axis in 0..3 {
                    p.corner[c][axis][lane] = corner[axis];
                }
            }
        }
        p
    }

    /// The caster slot of lane `lane`'s triangle.
    pub fn lane_slot(&self, lane: usize) -> usize {
        self.slot[lane] as usize
    }

    /// Lanes holding different triangles (padding repeats the last one).
    pub fn distinct_lanes(&self) -> usize {
        1 + (1..4).filter(|&l| self.slot[l] != self.slot[l - 1]).count()
    }
}

#[derive(Clone, Debug, Default)]
pub(crate) struct WideBvh {
    nodes: Vec<WideNode>,
    packets: Vec<Packet>,
}

impl WideBvh {
    /// Collapses the binary tree `nodes` over the triangles `corners` (in leaf order).
    pub fn new(nodes: &[Node], corners: &[[Vec3A; 3]]) -> Self {
        let mut wide = WideBvh::default();
        if nodes.is_empty() {
            return wide;
        }
        let ranges = slot_ranges(nodes);
        let builder = Builder {
            nodes,
            ranges: &ranges,
            corners,
        };
        builder.emit(&mut wide, &[0]);
        wide
    }

    /// Whether a triangle is hit with `t_min < t <= t_max`, exactly as
    /// [`super::RayCaster::occluded`] defines it. `corners` are the caster's triangles.
    pub fn occluded(&self, corners: &[[Vec3A; 3]], origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        let slabs = Slabs::new(origin, dir, t_min, t_max);
        // Built at the first leaf: many rays (a short AO ray off a wall) reach none.
        let mut shear: Option<Shear> = None;
        let mut stack = Stack::new();
        while let Some(index) = stack.pop() {
            let node = &self.nodes[index as usize];
            let mut mask = slabs.enters(node) & node.valid;
            while mask != 0 {
                let i = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let (child, packets) = (node.child[i] as usize, node.packets[i] as usize);
                if packets == 0 {
                    stack.push(child as u32);
                    continue;
                }
                let shear = shear.get_or_insert_with(|| Shear::new(origin, dir, t_min, t_max));
                if self.packets[child..child + packets]
                    .iter()
                    .any(|p| shear.hits_any(p, corners))
                {
                    return true;
                }
            }
        }
        false
    }

    /// Calls `visit(slot)` for every triangle under the children for which `keep(box min, box
    /// max, smallest triangle altitude)` holds on the whole path (each such triangle once).
    pub fn gather(&self, keep: impl Fn(Vec3, Vec3, f32) -> bool, mut visit: impl FnMut(usize)) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = Stack::new();
        while let Some(index) = stack.pop() {
            let node = &self.nodes[index as usize];
            for i in 0..4 {
                let lo = Vec3::new(node.min[0][i], node.min[1][i], node.min[2][i]);
                let hi = Vec3::new(node.max[0][i], node.max[1][i], node.max[2][i]);
                if node.valid & (1 << i) == 0 || !keep(lo, hi, node.min_altitude[i]) {
                    continue;
                }
                let (child, packets) = (node.child[i] as usize, node.packets[i] as usize);
                if packets == 0 {
                    stack.push(child as u32);
                    continue;
                }
                // A leaf is one run of slots; its last packet repeats the last slot.
                let first = self.packets[child].slot[0] as usize;
                let last = self.packets[child + packets - 1].slot[3] as usize;
                (first..=last).for_each(&mut visit);
            }
        }
    }
}

/// A LIFO of node indices, starting with the root; see [`INLINE_STACK`].
struct Stack {
    inline: [u32; INLINE_STACK],
    len: usize,
    spill: Vec<u32>,
}

impl Stack {
    fn new() -> Self {
        Self {
            inline: [0; INLINE_STACK],
            len: 1,
            spill: Vec::new(),
        }
    }
    #[inline]
    fn push(&mut self, v: u32) {
        if self.len < INLINE_STACK {
            self.inline[self.len] = v;
            self.len += 1;
        } else {
            self.spill.push(v);
        }
    }
    #[inline]
    fn pop(&mut self) -> Option<u32> {
        if let Some(v) = self.spill.pop() {
            return Some(v);
        }
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        Some(self.inline[self.len])
    }
}

/// First and end slot of every binary node's subtree (leaf order makes a subtree's triangles
/// one contiguous run).
fn slot_ranges(nodes: &[Node]) -> Vec<(u32, u32)> {
    let mut ranges = vec![(0u32, 0u32); nodes.len()];
    // Children always come after their parent, so a reverse sweep sees them first.
    for i in (0..nodes.len()).rev() {
        let n = &nodes[i];
        ranges[i] = if n.count > 0 {
            (n.first, n.first + n.count)
        } else {
            let (l, r) = (n.first as usize, n.first as usize + 1);
            (ranges[l].0, ranges[r].1)
        };
    }
    ranges
}

struct Builder<'a> {
    nodes: &'a [Node],
    ranges: &'a [(u32, u32)],
    corners: &'a [[Vec3A; 3]],
}

impl Builder<'_> {
    fn size(&self, i: usize) -> usize {
        let (s, e) = self.ranges[i];
        (e - s) as usize
    }

    /// A binary node that becomes a wide leaf.
    fn is_leaf(&self, i: usize) -> bool {
        self.nodes[i].count > 0 || self.size(i) <= LEAF_TRIANGLES
    }

    /// Appends the wide node whose children are the binary nodes `group` (1 to 4 of them) and,
    /// depth first, everything below it; returns its index.
    fn emit(&self, wide: &mut WideBvh, group: &[usize]) -> u32 {
        let index = wide.nodes.len();
        wide.nodes.push(WideNode::EMPTY);
        let mut node = wide.nodes[index];
        for (lane, &b) in group.iter().enumerate() {
            let n = &self.nodes[b];
            for axis in 0..3 {
                node.min[axis][lane] = n.min[axis];
                node.max[axis][lane] = n.max[axis];
            }
            node.valid |= 1 << lane;
            let (s, e) = self.ranges[b];
            let altitude = (s..e)
                .map(|t| altitude(&self.corners[t as usize]))
                .fold(f64::INFINITY, f64::min);
            // Rounded down, so that the stored value never claims a better-shaped triangle.
            node.min_altitude[lane] = (altitude * (1.0 - 1e-6)) as f32;
            if self.is_leaf(b) {
                let (s, e) = self.ranges[b];
                node.child[lane] = wide.packets.len() as u32;
                node.packets[lane] = self.pack(wide, s as usize, e as usize);
            } else {
                node.child[lane] = self.emit(wide, &self.open(b));
            }
        }
        wide.nodes[index] = node;
        index as u32
    }

    /// The up to four binary descendants of inner node `b` that one wide node replaces it by:
    /// starting from its two children, the inner child with the largest box surface (the one
    /// rays enter most often) is repeatedly replaced by its own two children.
    fn open(&self, b: usize) -> Vec<usize> {
        let first = self.nodes[b].first as usize;
        let mut group = vec![first, first + 1];
        while group.len() < 4 {
            let area = |i: usize| {
                let e = self.nodes[i].max - self.nodes[i].min;
                e.x * e.y + e.y * e.z + e.z * e.x
            };
            let Some(k) = (0..group.len())
                .filter(|&k| !self.is_leaf(group[k]))
                .max_by(|&a, &b| area(group[a]).total_cmp(&area(group[b])))
            else {
                break;
            };
            let c = self.nodes[group[k]].first as usize;
            group[k] = c;
            group.insert(k + 1, c + 1);
        }
        group
    }

    /// Appends the packets of slots `s..e`; returns how many.
    fn pack(&self, wide: &mut WideBvh, s: usize, e: usize) -> u32 {
        let mut count = 0;
        for start in (s..e).step_by(4) {
            let p = Packet::new(self.corners, [0, 1, 2, 3].map(|lane| (start + lane).min(e - 1)));
            wide.packets.push(p);
            count += 1;
        }
        count
    }
}

/// A ray splatted across the lanes for the slab test.
pub(crate) struct Slabs {
    origin: [Vec4; 3],
    /// Reciprocal direction, as [`super::traverse::BoxRay`] computes it.
    inv_dir: [Vec4; 3],
    t_min: Vec4,
    t_max: Vec4,
}

impl Slabs {
    pub fn new(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Self {
        Self {
            origin: [origin.x, origin.y, origin.z].map(Vec4::splat),
            inv_dir: [dir.x, dir.y, dir.z].map(|d| Vec4::splat(safe_recip(d))),
            t_min: Vec4::splat(t_min),
            t_max: Vec4::splat(t_max),
        }
    }

    /// Bit i set when the ray enters child i's box within `[t_min, t_max]`: the slab test of
    /// `BoxRay::enter`, four boxes at once.
    #[inline]
    fn enters(&self, node: &WideNode) -> u32 {
        let slab = |a: usize| {
            let lo = (node.min[a] - self.origin[a]) * self.inv_dir[a];
            let hi = (node.max[a] - self.origin[a]) * self.inv_dir[a];
            (lo.min(hi), lo.max(hi))
        };
        let (nx, fx) = slab(0);
        let (ny, fy) = slab(1);
        let (nz, fz) = slab(2);
        let near = nx.max(ny).max(nz).max(self.t_min);
        let far = fx.min(fy).min(fz).min(self.t_max) * ROBUST_EXIT;
        near.cmple(far).bitmask()
    }
}

/// A ray splatted across the lanes for the watertight triangle test: the shear of
/// [`ShearedRay`] (the dominant axis `kz`, the other two in winding order, and `Sx`, `Sy`,
/// `Sz` with the same signs and roundings).
pub(crate) struct Shear {
    origin: [Vec4; 3],
    axes: [usize; 3],
    shear: [Vec4; 3],
    t_min: Vec4,
    t_max: Vec4,
    /// The ray itself, for the scalar re-test.
    ray: (Vec3, Vec3),
}

impl Shear {
    /// Callers have checked that `origin` and `dir` are finite and `dir` non-zero.
    #[inline(always)]
    pub fn new(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Self {
        let kz = dir.abs().max_position();
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if dir[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        Self {
            origin: [origin.x, origin.y, origin.z].map(Vec4::splat),
            axes: [kx, ky, kz],
            shear: [
                Vec4::splat(-(dir[kx] / dir[kz])),
                Vec4::splat(-(dir[ky] / dir[kz])),
                Vec4::splat(1.0 / dir[kz]),
            ],
            t_min: Vec4::splat(t_min),
            t_max: Vec4::splat(t_max),
            ray: (origin, dir),
        }
    }

    /// Whether any of the packet's four triangles is hit: the watertight test of
    /// [`super::triangle::intersect`], lane by lane.
    #[inline(always)]
    pub fn hits_any(&self, p: &Packet, corners: &[[Vec3A; 3]]) -> bool {
        let (hit, zero) = self.lanes(p);
        if hit != 0 {
            return true;
        }
        if zero == 0 {
            return false;
        }
        // A ray exactly through an edge or vertex in f32: the scalar test decides in f64.
        let sheared = ShearedRay::new(self.ray.0, self.ray.1);
        let (t_min, t_max) = (self.t_min.x, self.t_max.x);
        (0..4).filter(|&lane| zero & (1 << lane) != 0).any(|lane| {
            let slot = p.slot[lane] as usize;
            intersect(&sheared, &corners[slot], t_min, t_max).is_some()
        })
    }

    /// Bit i set when lane i's triangle is hit: [`Shear::hits_any`] for each lane, so that a
    /// nearest-hit query runs the scalar test (for `t`) only on the lanes that are hit.
    #[inline(always)]
    pub fn hit_lanes(&self, p: &Packet, corners: &[[Vec3A; 3]]) -> u32 {
        let (mut hit, zero) = self.lanes(p);
        if zero != 0 {
            let sheared = ShearedRay::new(self.ray.0, self.ray.1);
            let (t_min, t_max) = (self.t_min.x, self.t_max.x);
            for lane in (0..4).filter(|&lane| zero & (1 << lane) != 0) {
                let slot = p.slot[lane] as usize;
                if intersect(&sheared, &corners[slot], t_min, t_max).is_some() {
                    hit |= 1 << lane;
                }
            }
        }
        hit
    }

    /// The lanes the SIMD test decides are hit, and those whose edge functions are exactly
    /// zero (which only the scalar f64 re-test can decide).
    #[inline(always)]
    fn lanes(&self, p: &Packet) -> (u32, u32) {
        let [kx, ky, kz] = self.axes;
        // The vertex relative to the origin, sheared: (d[kx] + Sx d[kz], d[ky] + Sy d[kz],
        // Sz d[kz]), which is what the scalar test's matrix product rounds to.
        let vertex = |c: &[Vec4; 3]| {
            let dz = c[kz] - self.origin[kz];
            (
                (c[kx] - self.origin[kx]) + self.shear[0] * dz,
                (c[ky] - self.origin[ky]) + self.shear[1] * dz,
                self.shear[2] * dz,
            )
        };
        let (ax, ay, az) = vertex(&p.corner[0]);
        let (bx, by, bz) = vertex(&p.corner[1]);
        let (cx, cy, cz) = vertex(&p.corner[2]);
        let e0 = cx * by - cy * bx;
        let e1 = ax * cy - ay * cx;
        let e2 = bx * ay - by * ax;
        let zero = (e0.cmpeq(Vec4::ZERO) | e1.cmpeq(Vec4::ZERO) | e2.cmpeq(Vec4::ZERO)).bitmask();
        let negative = e0.cmplt(Vec4::ZERO) | e1.cmplt(Vec4::ZERO) | e2.cmplt(Vec4::ZERO);
        let positive = e0.cmpgt(Vec4::ZERO) | e1.cmpgt(Vec4::ZERO) | e2.cmpgt(Vec4::ZERO);
        let det = e0 + e1 + e2;
        // det != 0 and finite (NaN fails the `<`).
        let det_ok = det.cmpne(Vec4::ZERO) & det.abs().cmplt(Vec4::INFINITY);
        let t = (e0 * az + e1 * bz + e2 * cz) * (Vec4::ONE / det);
        let in_range = t.cmpgt(self.t_min) & t.cmple(self.t_max);
        let hit = (in_range & det_ok & !(negative & positive)).bitmask() & !zero;
        (hit, zero)
    }
}
