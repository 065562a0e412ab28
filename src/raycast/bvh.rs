//! A binary BVH built with the binned surface-area heuristic (Wald 2007).
//!
//! Built serially and deterministically: the same triangles always give the same tree, so the
//! reference image cannot depend on build scheduling. Children of an inner node are stored next
//! to each other, so a node needs one index.

use glam::{Vec3, Vec3A};

/// Number of centroid bins per axis. 16 is the usual sweet spot: more bins barely lower the
/// SAH cost of the tree and make each build step slower.
const BINS: usize = 16;
/// Leaves are not split below this size when the SAH says splitting does not pay.
const MAX_LEAF_SIZE: usize = 8;
/// Relative cost of one node visit against one triangle test in the SAH. Node tests are about
/// as expensive as the watertight triangle test here, so 1.
const TRAVERSAL_COST: f32 = 1.0;
/// Depth limit, so that the fixed traversal stack (`STACK_SIZE`) can never overflow: a node at
/// depth d leaves at most d entries on the stack. Beyond it a range becomes a leaf, whatever
/// its size (only reachable for pathological inputs).
pub(crate) const MAX_DEPTH: usize = 60;
pub(crate) const STACK_SIZE: usize = MAX_DEPTH + 4;

/// One node. Boxes are `Vec3A` so the slab test runs on SIMD lanes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Node {
    pub min: Vec3A,
    pub max: Vec3A,
    /// Inner node: index of the left child (the right child is `first + 1`).
    /// Leaf: index of its first entry in [`Bvh::order`].
    pub first: u32,
    /// 0 for an inner node, otherwise the number of triangles in the leaf.
    pub count: u32,
}

/// Bounds and centroid of one triangle, the only thing the builder looks at.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PrimBounds {
    pub min: Vec3,
    pub max: Vec3,
}

impl PrimBounds {
    pub fn of(p: &[Vec3; 3]) -> Self {
        Self {
            min: p[0].min(p[1]).min(p[2]),
            max: p[0].max(p[1]).max(p[2]),
        }
    }
    fn centroid(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }
}

#[derive(Clone, Copy, Debug)]
struct Bounds {
    min: Vec3,
    max: Vec3,
}

impl Bounds {
    const EMPTY: Bounds = Bounds {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };
    fn grow(&mut self, min: Vec3, max: Vec3) {
        self.min = self.min.min(min);
        self.max = self.max.max(max);
    }
    /// Half the surface area; 0 for an empty box.
    fn half_area(&self) -> f32 {
        let e = (self.max - self.min).max(Vec3::ZERO);
        e.x * e.y + e.y * e.z + e.z * e.x
    }
}

/// The tree: `nodes[0]` is the root; `order` lists primitive indices in leaf order.
#[derive(Clone, Debug, Default)]
pub(crate) struct Bvh {
    pub nodes: Vec<Node>,
    pub order: Vec<u32>,
}

/// The best split of a range found by binning.
struct Split {
    axis: usize,
    /// Primitives whose bin is `< bin` go left.
    bin: usize,
    cost: f32,
}

/// Maps centroids of one axis to bins.
struct Binner {
    axis: usize,
    origin: f32,
    scale: f32,
}

impl Binner {
    fn bin(&self, c: Vec3) -> usize {
        // `as usize` saturates (NaN -> 0), so this is always a valid bin.
        (((c[self.axis] - self.origin) * self.scale) as usize).min(BINS - 1)
    }
}

/// Builds the tree; no nodes at all for no primitives (a leaf can never be empty, because
/// `count == 0` marks inner nodes).
pub(crate) fn build(prims: &[PrimBounds]) -> Bvh {
    if prims.is_empty() {
        return Bvh::default();
    }
    let mut bvh = Bvh {
        nodes: Vec::with_capacity(2 * prims.len().max(1)),
        order: (0..prims.len() as u32).collect(),
    };
    bvh.nodes.push(leaf_node(prims, &bvh.order, 0, prims.len()));
    // (node, start, end, depth) ranges still to be split.
    let mut work = vec![(0usize, 0usize, prims.len(), 0usize)];
    while let Some((node, start, end, depth)) = work.pop() {
        let Some(mid) = split_range(prims, &mut bvh.order[start..end], depth) else {
            continue;
        };
        let mid = start + mid;
        let left = bvh.nodes.len();
        bvh.nodes.push(leaf_node(prims, &bvh.order, start, mid));
        bvh.nodes.push(leaf_node(prims, &bvh.order, mid, end));
        bvh.nodes[node].first = left as u32;
        bvh.nodes[node].count = 0;
        work.push((left, start, mid, depth + 1));
        work.push((left + 1, mid, end, depth + 1));
    }
    bvh
}

/// A leaf covering `order[start..end]`, with its bounds.
fn leaf_node(prims: &[PrimBounds], order: &[u32], start: usize, end: usize) -> Node {
    let mut b = Bounds::EMPTY;
    for &i in &order[start..end] {
        let p = &prims[i as usize];
        b.grow(p.min, p.max);
    }
    Node {
        min: b.min.into(),
        max: b.max.into(),
        first: start as u32,
        count: (end - start) as u32,
    }
}

/// Partitions `order` in place and returns the size of the left part, or `None` when the
/// range should stay a leaf.
fn split_range(prims: &[PrimBounds], order: &mut [u32], depth: usize) -> Option<usize> {
    let n = order.len();
    if n <= 1 || depth >= MAX_DEPTH {
        return None;
    }
    let mut node = Bounds::EMPTY;
    let mut centroids = Bounds::EMPTY;
    for &i in order.iter() {
        let p = &prims[i as usize];
        node.grow(p.min, p.max);
        let c = p.centroid();
        centroids.grow(c, c);
    }
    let leaf_cost = n as f32;
    match best_split(prims, order, &centroids) {
        Some(split) => {
            let split_cost = TRAVERSAL_COST + split.cost / node.half_area().max(f32::MIN_POSITIVE);
            if n <= MAX_LEAF_SIZE && split_cost >= leaf_cost {
                return None;
            }
            let binner = binner(&centroids, split.axis);
            Some(partition(order, |i| {
                binner.bin(prims[i as usize].centroid()) < split.bin
            }))
        }
        // All centroids coincide: no spatial split separates them. Halve by position in the
        // list so that big clumps still get a shallow tree.
        None if n > MAX_LEAF_SIZE => Some(n / 2),
        None => None,
    }
}

fn binner(centroids: &Bounds, axis: usize) -> Binner {
    let extent = centroids.max[axis] - centroids.min[axis];
    Binner {
        axis,
        origin: centroids.min[axis],
        scale: BINS as f32 / extent,
    }
}

/// The cheapest bin boundary over all three axes, as `sum(area * count)` of the two sides.
fn best_split(prims: &[PrimBounds], order: &[u32], centroids: &Bounds) -> Option<Split> {
    let mut best: Option<Split> = None;
    for axis in 0..3 {
        let extent = centroids.max[axis] - centroids.min[axis];
        if !extent.is_finite() || extent <= 0.0 {
            continue;
        }
        let binner = binner(centroids, axis);
        let mut bounds = [Bounds::EMPTY; BINS];
        let mut counts = [0usize; BINS];
        for &i in order {
            let p = &prims[i as usize];
            let b = binner.bin(p.centroid());
            bounds[b].grow(p.min, p.max);
            counts[b] += 1;
        }
        // right_cost[k] = area * count of bins k.. (the right side of boundary k).
        let mut right_cost = [0.0f32; BINS];
        let mut acc = Bounds::EMPTY;
        let mut count = 0;
        for k in (1..BINS).rev() {
            acc.grow(bounds[k].min, bounds[k].max);
            count += counts[k];
            right_cost[k] = acc.half_area() * count as f32;
        }
        let mut left = Bounds::EMPTY;
        let mut left_count = 0;
        for k in 1..BINS {
            left.grow(bounds[k - 1].min, bounds[k - 1].max);
            left_count += counts[k - 1];
            if left_count == 0 || left_count == order.len() {
                continue;
            }
            let cost = left.half_area() * left_count as f32 + right_cost[k];
            if best.as_ref().is_none_or(|b| cost < b.cost) {
                best = Some(Split { axis, bin: k, cost });
            }
        }
    }
    best
}

/// Moves the entries for which `goes_left` holds to the front; returns how many there are.
fn partition(order: &mut [u32], goes_left: impl Fn(u32) -> bool) -> usize {
    let mut left = 0;
    for i in 0..order.len() {
        if goes_left(order[i]) {
            order.swap(i, left);
            left += 1;
        }
    }
    left
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> Vec<PrimBounds> {
        (0..n)
            .map(|i| {
                let o = Vec3::new((i % 17) as f32, (i / 17) as f32, (i % 5) as f32);
                PrimBounds::of(&[o, o + Vec3::X * 0.5, o + Vec3::Y * 0.5])
            })
            .collect()
    }

    /// Every primitive is in exactly one leaf, and every node's box contains its children.
    fn check(bvh: &Bvh, prims: &[PrimBounds]) {
        let mut seen = vec![0u32; prims.len()];
        let mut stack = if bvh.nodes.is_empty() {
            vec![]
        } else {
            vec![0usize]
        };
        while let Some(i) = stack.pop() {
            let n = &bvh.nodes[i];
            if n.count > 0 {
                for &p in &bvh.order[n.first as usize..(n.first + n.count) as usize] {
                    seen[p as usize] += 1;
                    let b = &prims[p as usize];
                    assert!(Vec3A::from(b.min).cmpge(n.min).all());
                    assert!(Vec3A::from(b.max).cmple(n.max).all());
                }
            } else {
                for c in [n.first as usize, n.first as usize + 1] {
                    assert!(bvh.nodes[c].min.cmpge(n.min).all() && bvh.nodes[c].max.cmple(n.max).all());
                    stack.push(c);
                }
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
    }

    #[test]
    fn covers_every_primitive_once() {
        for n in [0, 1, 2, 9, 300, 5000] {
            let prims = grid(n);
            check(&build(&prims), &prims);
        }
    }

    #[test]
    fn coincident_primitives_still_split_and_stay_shallow() {
        let p = PrimBounds::of(&[Vec3::ZERO, Vec3::X, Vec3::Y]);
        let prims = vec![p; 1000];
        let bvh = build(&prims);
        check(&bvh, &prims);
        assert!(bvh.nodes.iter().all(|n| n.count as usize <= MAX_LEAF_SIZE));
    }
}
