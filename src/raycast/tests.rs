use super::triangle::{intersect, ShearedRay};
use super::*;
use glam::Mat3;

/// Deterministic test randomness (SplitMix64 mixing of a counter).
struct Rng(u64);
impl Rng {
    fn next_f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn vec3(&mut self) -> Vec3 {
        Vec3::new(self.next_f32(), self.next_f32(), self.next_f32()) * 2.0 - 1.0
    }
}

fn mesh_of(tris: &[[Vec3; 3]]) -> FlatMesh {
    FlatMesh {
        positions: tris.iter().flatten().copied().collect(),
        normals: Vec::new(),
        indices: (0..3 * tris.len() as u32).collect(),
        albedo: Vec::new(),
    }
}

fn random_soup(n: usize, rng: &mut Rng) -> Vec<[Vec3; 3]> {
    (0..n)
        .map(|_| {
            let c = rng.vec3() * 10.0;
            [c + rng.vec3(), c + rng.vec3(), c + rng.vec3()]
        })
        .collect()
}

#[test]
fn bvh_queries_agree_with_brute_force() {
    let mut rng = Rng(7);
    let tris = random_soup(2000, &mut rng);
    let caster = RayCaster::new(&mesh_of(&tris));
    assert_eq!(caster.triangle_count(), 2000);
    for _ in 0..500 {
        let o = rng.vec3() * 15.0;
        let d = rng.vec3();
        let ray = ShearedRay::new(o, d);
        let mut all: Vec<f32> = tris
            .iter()
            .filter_map(|p| intersect(&ray, &p.map(Vec3A::from), 0.0, f32::INFINITY).map(|h| h.t))
            .collect();
        all.sort_by(f32::total_cmp);
        let nearest = caster.nearest(o, d, f32::INFINITY).map(|h| h.t);
        assert_eq!(nearest, all.first().copied());
        // Random triangles are never within the merge epsilon of each other here.
        let along: Vec<f32> = caster
            .hits_along(o, d, f32::INFINITY, usize::MAX)
            .iter()
            .map(|h| h.t)
            .collect();
        assert_eq!(along, all);
        if let Some(&t) = all.first() {
            assert!(caster.occluded(o, d, 0.0, t));
            assert!(!caster.occluded(o, d, 0.0, t * 0.999));
        } else {
            assert!(!caster.occluded(o, d, 0.0, f32::INFINITY));
        }
    }
}

#[test]
fn hit_fields_follow_the_documented_conventions() {
    let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let mut mesh = mesh_of(&[tri]);
    mesh.normals = vec![Vec3::Z, Vec3::Z, Vec3::X];
    let caster = RayCaster::new(&mesh);
    let h = caster
        .nearest(Vec3::new(0.25, 0.25, 1.0), Vec3::NEG_Z, 10.0)
        .unwrap();
    assert_eq!(h.triangle, 0);
    assert!((h.t - 1.0).abs() < 1e-6);
    assert!((h.bary - Vec2::new(0.25, 0.25)).abs().max_element() < 1e-6);
    assert_eq!(h.geometric_normal, Vec3::Z);
    assert!(h.front_facing);
    // 0.75 * Z + 0.25 * X, renormalised; not flipped.
    let expected = Vec3::new(0.25, 0.0, 0.75).normalize();
    assert!((h.shading_normal - expected).length() < 1e-6);
    assert!((h.position - Vec3::new(0.25, 0.25, 0.0)).length() < 1e-6);
    let back = caster
        .nearest(Vec3::new(0.25, 0.25, -1.0), Vec3::Z, 10.0)
        .unwrap();
    assert!(!back.front_facing);
    // Degenerate interpolated normals fall back to the geometric normal.
    mesh.normals = vec![Vec3::Z, -Vec3::Z, Vec3::ZERO];
    let caster = RayCaster::new(&mesh);
    let h = caster
        .nearest(Vec3::new(0.5, 0.0, 1.0), Vec3::NEG_Z, 10.0)
        .unwrap();
    assert_eq!(h.shading_normal, Vec3::Z);
}

#[test]
fn invalid_triangles_and_rays_never_hit() {
    let mut mesh = mesh_of(&[
        [Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.0, 0.0)],
        [Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Y],
        [Vec3::ZERO, Vec3::X, Vec3::Y],
    ]);
    mesh.indices.extend_from_slice(&[0, 1, 99]);
    let caster = RayCaster::new(&mesh);
    assert_eq!((caster.triangle_count(), caster.skipped_triangles()), (1, 3));
    let o = Vec3::new(0.1, 0.0, 1.0);
    assert_eq!(caster.nearest(o, Vec3::NEG_Z, 9.0).map(|h| h.triangle), Some(2));
    assert!(caster.nearest(o, Vec3::ZERO, 9.0).is_none());
    assert!(caster.nearest(o, Vec3::new(f32::NAN, 0.0, -1.0), 9.0).is_none());
    assert!(!caster.occluded(Vec3::splat(f32::INFINITY), Vec3::NEG_Z, 0.0, 9.0));
    assert!(caster.hits_along(o, Vec3::NEG_Z, f32::NAN, 4).is_empty());
    let empty = RayCaster::new(&FlatMesh::default());
    assert!(empty.nearest(o, Vec3::NEG_Z, 9.0).is_none());
}

#[test]
fn coincident_triangles_merge_into_one_layer() {
    // A quad split along one diagonal, the same quad split along the other, and an exact
    // duplicate: three coincident surfaces, then a real second surface 1e-3 behind.
    let q = |z: f32| {
        let c = [
            Vec3::new(0.0, 0.0, z),
            Vec3::new(1.0, 0.0, z),
            Vec3::new(1.0, 1.0, z),
            Vec3::new(0.0, 1.0, z),
        ];
        (
            c,
            [[c[0], c[1], c[2]], [c[0], c[2], c[3]]],
            [[c[0], c[1], c[3]], [c[1], c[2], c[3]]],
        )
    };
    let (_, a, b) = q(0.0);
    let (_, c, _) = q(-1e-3);
    let tris: Vec<[Vec3; 3]> = [a, b, a, c].concat();
    let caster = RayCaster::new(&mesh_of(&tris));
    let hits = caster.hits_along(
        Vec3::new(0.3, 0.6, 5.0),
        Vec3::new(0.01, -0.02, -1.0).normalize(),
        100.0,
        8,
    );
    assert_eq!(hits.len(), 2, "{hits:?}");
    assert!(hits[1].t - hits[0].t > 9e-4);
    assert_eq!(
        caster
            .hits_along(Vec3::new(0.3, 0.6, 5.0), Vec3::NEG_Z, 100.0, 1)
            .len(),
        1
    );
    assert!(same_layer(1.0, 1.0 + 0.9e-5) && !same_layer(1.0, 1.0 + 1.1e-5));
}

/// Rays spawned off a large tilted plane with `Hit::spawn_origin` must never hit the plane
/// again, at any scale and under a large translation, while rays into the plane still hit it.
#[test]
fn spawned_rays_do_not_self_intersect_at_any_scale() {
    let tilt = Mat3::from_rotation_x(0.3) * Mat3::from_rotation_y(-0.7);
    for (scale, shift) in [
        (1e-3, 0.0),
        (1.0, 0.0),
        (1e3, 0.0),
        (1e7, 0.0),
        (1.0, 1e5),
        (10.0, 1e5),
    ] {
        // A 20 x 20 grid of quads, 2 scale units wide, tilted and translated.
        let mut tris = Vec::new();
        let corner = |i: usize, j: usize| {
            let p = Vec3::new(i as f32 * 0.1 - 1.0, j as f32 * 0.1 - 1.0, 0.0);
            tilt * p * scale + Vec3::new(shift, -0.5 * shift, 0.25 * shift)
        };
        for i in 0..20 {
            for j in 0..20 {
                let (a, b, c, d) = (
                    corner(i, j),
                    corner(i + 1, j),
                    corner(i + 1, j + 1),
                    corner(i, j + 1),
                );
                tris.push([a, b, c]);
                tris.push([a, c, d]);
            }
        }
        let caster = RayCaster::new(&mesh_of(&tris));
        let n = tilt * Vec3::Z;
        let eye = tilt * Vec3::new(0.1, 0.2, 3.0) * scale + Vec3::new(shift, -0.5 * shift, 0.25 * shift);
        let mut rng = Rng(11);
        let mut self_hits = 0;
        for _ in 0..300 {
            let target = corner(0, 0) + (corner(20, 20) - corner(0, 0)) * (0.05 + 0.9 * rng.next_f32());
            let dir = (target - eye).normalize();
            let Some(hit) = caster.nearest(eye, dir, f32::INFINITY) else {
                continue;
            };
            let o = hit.spawn_origin(-dir);
            for _ in 0..64 {
                let mut w = rng.vec3().normalize();
                if w.dot(n) < 0.0 {
                    w = -w;
                }
                self_hits += caster.occluded(o, w, 0.0, f32::INFINITY) as u32;
            }
            assert!(
                caster.occluded(o, -n, 0.0, f32::INFINITY),
                "offset went through the plane"
            );
        }
        assert_eq!(self_hits, 0, "scale {scale}, shift {shift}");
    }
}

/// Any hit by brute force: the scalar watertight test on every triangle the caster holds.
fn brute_occluded(caster: &RayCaster, o: Vec3, d: Vec3, t_max: f32) -> bool {
    let ray = ShearedRay::new(o, d);
    caster
        .corners
        .iter()
        .any(|p| intersect(&ray, p, 0.0, t_max).is_some())
}

/// The wide tree (`wide.rs`) and the per-origin near field (`near_field.rs`, its any-hit and
/// its nearest query) must give exactly the scalar test's answer on every ray, not just a close one: the reference's determinism and
/// its "same occluded rays as Embree" check rest on it. Exercised on a triangulated grid (shared
/// edges and vertices, rays aimed exactly at vertices so that edge functions are zero) at three
/// scales, and on a random soup where near fields overflow into the tree.
#[test]
fn wide_tree_and_near_fields_match_brute_force_exactly() {
    let mut rng = Rng(23);
    let (mut checked, mut fields_used) = (0usize, 0usize);
    for scale in [1e-3f32, 1.0, 1e3] {
        let mut tris = Vec::new();
        let p = |i: usize, j: usize, k: f32| Vec3::new(i as f32 * 0.25, j as f32 * 0.25, k) * scale;
        for i in 0..8 {
            for j in 0..8 {
                // A floor and, at the grid's far edge, a wall: creases like a room's.
                tris.push([p(i, j, 0.0), p(i + 1, j, 0.0), p(i + 1, j + 1, 0.0)]);
                tris.push([p(i, j, 0.0), p(i + 1, j + 1, 0.0), p(i, j + 1, 0.0)]);
                let w = |a: usize, b: usize| Vec3::new(a as f32 * 0.25, 2.0, b as f32 * 0.25) * scale;
                tris.push([w(i, j), w(i + 1, j), w(i + 1, j + 1)]);
                tris.push([w(i, j), w(i + 1, j + 1), w(i, j + 1)]);
            }
        }
        let soup: Vec<[Vec3; 3]> = random_soup(300, &mut rng)
            .iter()
            .map(|t| t.map(|v| (v * 0.1 + Vec3::new(1.0, 1.0, 0.6)) * scale))
            .collect();
        for mesh in [tris.clone(), [tris, soup].concat()] {
            let caster = RayCaster::new(&mesh_of(&mesh));
            for _ in 0..60 {
                let o = Vec3::new(2.0 * rng.next_f32(), 2.0 * rng.next_f32(), 0.0) * scale;
                let o = o + Vec3::Z * (scale * 1e-6);
                let reach = scale * (0.05 + 1.5 * rng.next_f32());
                let field = caster.near_field(o, reach);
                fields_used += field.triangle_count().is_some() as usize;
                for k in 0..64 {
                    let d = if k < 8 {
                        // Exactly at a grid vertex of the floor or the wall.
                        let target = if k % 2 == 0 {
                            p(k, 7 - k, 0.0)
                        } else {
                            Vec3::new(k as f32 * 0.25, 2.0, 0.5) * scale
                        };
                        target - o
                    } else {
                        rng.vec3()
                    };
                    if d == Vec3::ZERO {
                        continue;
                    }
                    let d = d.normalize();
                    let expected = brute_occluded(&caster, o, d, reach);
                    assert_eq!(caster.occluded(o, d, 0.0, reach), expected, "tree, scale {scale}");
                    assert_eq!(
                        field.occluded(d, 0.0, reach),
                        expected,
                        "near field, scale {scale}"
                    );
                    // The field's nearest hit: found exactly when the ray is occluded, at the
                    // tree's distance (both take the smallest t of the same scalar test).
                    let nearest = field.nearest(d, 0.0, reach);
                    assert_eq!(nearest.is_some(), expected, "near-field nearest, scale {scale}");
                    let tree = caster.nearest(o, d, reach);
                    assert_eq!(nearest.map(|h| h.t), tree.map(|h| h.t), "scale {scale}");
                    checked += 1;
                }
            }
        }
    }
    // Both paths must actually run: fields that answer themselves and fields that overflow.
    assert!(
        checked > 20_000 && fields_used > 30 && fields_used < 360,
        "{fields_used}"
    );
}
