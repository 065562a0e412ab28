//! Stack-based, near-child-first traversal of the binary BVH, shared by the nearest and
//! all-hits queries (any-hit runs on the wide tree of `wide.rs`, with the same slab test).

use super::bvh::{Node, STACK_SIZE};
use glam::{Vec3, Vec3A};

/// 1 + 2 * gamma(3) with gamma(n) = n u / (1 - n u), u = 2^-24 (PBRT's robust slab test,
/// Ize 2013): scaling the exit distance by it makes the f32 slab test conservative, so a ray
/// that hits a triangle never misses the triangle's box through rounding.
pub(crate) const ROBUST_EXIT: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// `1 / d`, or the largest finite value with the sign of `d` where that is infinite.
///
/// A zero direction component gives an infinite reciprocal, and 0 * inf = NaN where the origin
/// lies on a slab plane. The largest finite value keeps the slab test exact in its outcome (the
/// component is then effectively a tiny non-zero number) and NaN-free.
#[inline]
pub(crate) fn safe_recip(d: f32) -> f32 {
    let r = 1.0 / d;
    if r.is_finite() {
        r
    } else {
        f32::MAX.copysign(d)
    }
}

/// The ray as the slab test wants it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BoxRay {
    origin: Vec3A,
    inv_dir: Vec3A,
}

impl BoxRay {
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Self {
            origin: origin.into(),
            inv_dir: Vec3A::new(safe_recip(dir.x), safe_recip(dir.y), safe_recip(dir.z)),
        }
    }

    /// Entry distance of the ray into `node`'s box within `[t_min, t_max]`, if it enters.
    #[inline]
    fn enter(&self, node: &Node, t_min: f32, t_max: f32) -> Option<f32> {
        let lo = (node.min - self.origin) * self.inv_dir;
        let hi = (node.max - self.origin) * self.inv_dir;
        let near = lo.min(hi).max_element().max(t_min);
        let far = lo.max(hi).min_element().min(t_max) * ROBUST_EXIT;
        (near <= far).then_some(near)
    }
}

/// Visits the leaves whose boxes the ray enters within `(t_min, *t_max]`, nearer child first.
/// `visit(first, end, t_max)` gets the leaf's range of triangle slots and may lower `t_max`
/// (nearest-hit).
#[inline]
pub(crate) fn traverse(
    nodes: &[Node],
    ray: &BoxRay,
    t_min: f32,
    t_max: &mut f32,
    mut visit: impl FnMut(usize, usize, &mut f32),
) {
    let Some(root) = nodes.first() else {
        return;
    };
    if ray.enter(root, t_min, *t_max).is_none() {
        return;
    }
    // (node, entry distance). The builder caps the depth below STACK_SIZE and each level
    // pushes at most one entry, so this never overflows.
    let mut stack = [(0u32, 0f32); STACK_SIZE];
    let mut len = 0usize;
    let mut current = 0usize;
    loop {
        let node = &nodes[current];
        if node.count > 0 {
            let first = node.first as usize;
            visit(first, first + node.count as usize, t_max);
        } else {
            let left = node.first as usize;
            let right = left + 1;
            let enter_left = ray.enter(&nodes[left], t_min, *t_max);
            let enter_right = ray.enter(&nodes[right], t_min, *t_max);
            match (enter_left, enter_right) {
                (Some(l), Some(r)) => {
                    let (near, far, far_t) = if l <= r {
                        (left, right, r)
                    } else {
                        (right, left, l)
                    };
                    stack[len] = (far as u32, far_t);
                    len += 1;
                    current = near;
                    continue;
                }
                (Some(_), None) => {
                    current = left;
                    continue;
                }
                (None, Some(_)) => {
                    current = right;
                    continue;
                }
                (None, None) => {}
            }
        }
        // Pop the next subtree that can still hold something nearer than `t_max`.
        loop {
            if len == 0 {
                return;
            }
            len -= 1;
            let (node, entry) = stack[len];
            if entry <= *t_max * ROBUST_EXIT {
                current = node as usize;
                break;
            }
        }
    }
}
