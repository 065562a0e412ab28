//! CPU-only checks of the built-in scenes, glTF import/export and image files (no Vulkan).

use std::collections::HashMap;

use glam::Vec3;
use layered_ao::camera::{Camera, Projection, Ray};
use layered_ao::scene::builtin::{builtin, sphere_mesh, BuiltinScene, BUILTIN_NAMES};
use layered_ao::scene::{Aabb, FlatMesh, Mesh};

fn all_builtins() -> Vec<BuiltinScene> {
    BUILTIN_NAMES
        .iter()
        .map(|&name| builtin(name).unwrap_or_else(|| panic!("{name} is listed but not built")))
        .collect()
}

/// A scratch directory, removed when dropped.
#[cfg(any(feature = "gltf", feature = "images"))]
fn temp_dir() -> tempfile::TempDir {
    tempfile::tempdir().expect("create temp dir")
}

/// Odd size so pixel (32, 32) is exactly the image centre.
const CENTRE_SIZE_PX: u32 = 65;

fn centre_ray(camera: &Camera) -> Ray {
    let c = CENTRE_SIZE_PX / 2;
    camera.primary_ray_world(c, c, CENTRE_SIZE_PX, CENTRE_SIZE_PX)
}

/// Möller-Trumbore; returns t > 0 of a hit of either facing. The barycentric test allows
/// 1e-6 of slack so a ray through a shared edge is not lost between two triangles (the
/// duplicate is removed by the caller).
fn ray_triangle(ray: &Ray, [a, b, c]: [Vec3; 3]) -> Option<f32> {
    let (e1, e2) = (b - a, c - a);
    let p = ray.dir.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv = 1.0 / det;
    let s = ray.origin - a;
    let u = s.dot(p) * inv;
    let q = s.cross(e1);
    let v = ray.dir.dot(q) * inv;
    let eps = 1e-6;
    if u < -eps || v < -eps || u + v > 1.0 + eps {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 1e-6).then_some(t)
}

/// Distances of the distinct surfaces along a ray (hits closer than 1e-4 relative merged:
/// those are one surface hit on a shared edge).
fn surface_hits(flat: &FlatMesh, ray: &Ray) -> Vec<f32> {
    let mut ts: Vec<f32> = (0..flat.triangle_count())
        .filter_map(|t| ray_triangle(ray, flat.triangle(t)))
        .collect();
    ts.sort_by(f32::total_cmp);
    ts.dedup_by(|b, a| (*b - *a).abs() <= 1e-4 * a.abs().max(1.0));
    ts
}

fn ray_hits_box(ray: &Ray, b: &Aabb) -> bool {
    let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
    for k in 0..3 {
        let inv = 1.0 / ray.dir[k];
        let (a, c) = ((b.min[k] - ray.origin[k]) * inv, (b.max[k] - ray.origin[k]) * inv);
        t0 = t0.max(a.min(c));
        t1 = t1.min(a.max(c));
    }
    t0 <= t1
}

#[test]
fn names_are_unique_and_unknown_names_are_none() {
    let mut names = BUILTIN_NAMES.to_vec();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), BUILTIN_NAMES.len());
    assert_eq!(BUILTIN_NAMES.len(), 8);
    assert!(builtin("no-such-scene").is_none());
    for s in all_builtins() {
        assert!(!s.purpose.is_empty());
        assert_eq!(builtin(s.name).map(|b| b.name), Some(s.name));
    }
}

#[test]
fn every_builtin_flattens_to_finite_geometry_with_unit_normals() {
    for s in all_builtins() {
        s.scene.validate().unwrap_or_else(|e| panic!("{}: {e}", s.name));
        let flat = s.scene.flatten();
        assert!(flat.triangle_count() > 0, "{}", s.name);
        assert_eq!(flat.normals.len(), flat.positions.len(), "{}", s.name);
        assert!(flat.positions.iter().all(|p| p.is_finite()), "{}", s.name);
        for n in &flat.normals {
            // f32 normalisation of a rotated axis is exact to a few ulps.
            assert!((n.length() - 1.0).abs() < 1e-5, "{}: normal {n}", s.name);
        }
        let bounds = flat.bounds();
        assert!(!bounds.is_empty() && bounds.diagonal() > 1.0, "{}", s.name);
        for t in 0..flat.triangle_count() {
            let [a, b, c] = flat.triangle(t);
            let area = 0.5 * (b - a).cross(c - a).length();
            // The smallest builtin triangles (sphere pole fans, 0.04-wide pickets) have areas
            // around 1e-4; anything near zero would be a construction bug.
            assert!(area > 1e-6, "{}: triangle {t} has area {area}", s.name);
        }
    }
}

#[test]
fn winding_agrees_with_vertex_normals() {
    // Counter-clockwise seen from the side the normal points to: the geometric normal and
    // the stored normals agree. Smooth sphere normals differ from the facet by at most half
    // a facet angle, so a positive dot product is the right test.
    for s in all_builtins() {
        let flat = s.scene.flatten();
        for t in 0..flat.triangle_count() {
            let [a, b, c] = flat.triangle(t);
            let face = (b - a).cross(c - a).normalize();
            for k in 0..3 {
                let n = flat.normals[flat.indices[3 * t + k] as usize];
                assert!(face.dot(n) > 0.5, "{}: triangle {t}", s.name);
            }
        }
    }
}

#[test]
fn default_cameras_look_at_the_geometry() {
    for s in all_builtins() {
        let Projection::Perspective {
            fov_y_rad, near, far, ..
        } = s.camera.projection
        else {
            panic!("{}: default camera is not perspective", s.name);
        };
        assert!((50f32.to_radians()..=60f32.to_radians()).contains(&fov_y_rad));
        assert!(near > 0.0 && far > near, "{}", s.name);
        assert!(
            s.radius > 0.0 && s.radius < s.scene.bounds().diagonal(),
            "{}",
            s.name
        );

        let flat = s.scene.flatten();
        let ray = centre_ray(&s.camera);
        assert!(
            ray_hits_box(&ray, &flat.bounds()),
            "{}: centre ray misses bounds",
            s.name
        );
        // The centre surface lies between the planes, and nothing is beyond the far plane.
        let hits = surface_hits(&flat, &ray);
        let first = *hits
            .first()
            .unwrap_or_else(|| panic!("{}: centre ray hits nothing", s.name));
        let view_depth = |p: Vec3| -s.camera.view_from_world.transform_point3(p).z;
        let centre_depth = view_depth(ray.origin + first * ray.dir);
        assert!(centre_depth > near && centre_depth < far, "{}", s.name);
        let deepest = flat.positions.iter().map(|&p| view_depth(p)).fold(0.0, f32::max);
        assert!(
            deepest < far,
            "{}: geometry at depth {deepest} beyond far {far}",
            s.name
        );
        // Nothing visible is cut by the near plane, at a square or a 16:9 frame.
        for (w, h) in [(24u32, 24u32), (32, 18)] {
            for y in 0..h {
                for x in 0..w {
                    let ray = s.camera.primary_ray_world(x, y, w, h);
                    if let Some(&t) = surface_hits(&flat, &ray).first() {
                        let d = view_depth(ray.origin + t * ray.dir);
                        assert!(d > near, "{}: pixel ({x}, {y}) of {w}x{h} at {d}", s.name);
                    }
                }
            }
        }
    }
}

#[test]
fn centre_depth_complexity_matches_the_documentation() {
    let expected = [
        ("cornell", 1),
        ("halo", 3),
        ("nested", 6),
        ("thin", 3),
        ("stairs", 1),
        ("spheres", 3),
        ("plane", 1),
        ("grazing", 1),
    ];
    for (name, layers) in expected {
        let s = builtin(name).expect("builtin");
        let hits = surface_hits(&s.scene.flatten(), &centre_ray(&s.camera));
        assert_eq!(hits.len(), layers, "{name}: hits at {hits:?}");
    }
}

/// Whether two coplanar triangles' interiors overlap (2D separating axis test in the plane;
/// sharing an edge or a corner does not count). `drop` is the axis projected away.
fn coplanar_interiors_overlap(a: [Vec3; 3], b: [Vec3; 3], drop: usize) -> bool {
    let (i, j) = [(1, 2), (0, 2), (0, 1)][drop];
    let flat = |t: [Vec3; 3]| t.map(|p| [p[i], p[j]]);
    let (a, b) = (flat(a), flat(b));
    let separated_along = |axis: [f32; 2]| {
        let span = |t: &[[f32; 2]; 3]| {
            let d = t.map(|p| p[0] * axis[0] + p[1] * axis[1]);
            (d[0].min(d[1]).min(d[2]), d[0].max(d[1]).max(d[2]))
        };
        let ((a0, a1), (b0, b1)) = (span(&a), span(&b));
        // 1e-5 of the axis length: touching along an edge is separation, not overlap.
        let eps = 1e-5 * (axis[0].abs() + axis[1].abs());
        a1 <= b0 + eps || b1 <= a0 + eps
    };
    for t in [&a, &b] {
        for k in 0..3 {
            let (p, q) = (t[k], t[(k + 1) % 3]);
            if separated_along([q[1] - p[1], p[0] - q[0]]) {
                return false;
            }
        }
    }
    true
}

#[test]
fn no_builtin_has_coincident_surfaces() {
    for s in all_builtins() {
        let flat = s.scene.flatten();
        // Bucket triangles by plane (sign-canonical normal and offset, quantised to 1e-4) so
        // only coplanar candidates are compared.
        let mut planes: HashMap<([i64; 3], i64), Vec<usize>> = HashMap::new();
        for t in 0..flat.triangle_count() {
            let [a, b, c] = flat.triangle(t);
            let mut n = (b - a).cross(c - a).normalize();
            let first = n.to_array().into_iter().find(|v| v.abs() > 1e-6);
            if first.unwrap_or(1.0) < 0.0 {
                n = -n;
            }
            let q = |v: f32| (v * 1e4).round() as i64;
            planes
                .entry((n.to_array().map(q), q(n.dot(a))))
                .or_default()
                .push(t);
        }
        for tris in planes.values() {
            let [a0, b0, c0] = flat.triangle(tris[0]);
            let drop = (b0 - a0).cross(c0 - a0).abs().max_position();
            for (k, &t) in tris.iter().enumerate() {
                for &u in &tris[k + 1..] {
                    assert!(
                        !coplanar_interiors_overlap(flat.triangle(t), flat.triangle(u), drop),
                        "{}: triangles {t} and {u} are coincident",
                        s.name
                    );
                }
            }
        }
    }
}

#[test]
fn coincidence_check_can_fail() {
    let big = [Vec3::ZERO, Vec3::X * 2.0, Vec3::Y * 2.0];
    let inside = [
        Vec3::new(0.1, 0.1, 0.0),
        Vec3::new(0.5, 0.1, 0.0),
        Vec3::new(0.1, 0.5, 0.0),
    ];
    assert!(coplanar_interiors_overlap(big, inside, 2));
    // The other half of the square shares the diagonal only.
    let other_half = [Vec3::X * 2.0, Vec3::new(2.0, 2.0, 0.0), Vec3::Y * 2.0];
    assert!(!coplanar_interiors_overlap(big, other_half, 2));
}

/// Every undirected edge used exactly twice, once in each direction (closed and
/// consistently wound), with vertices welded by exact position.
fn assert_watertight(mesh: &Mesh, what: &str) {
    let key = |i: u32| mesh.positions[i as usize].to_array().map(f32::to_bits);
    let mut edges: HashMap<([u32; 3], [u32; 3]), i32> = HashMap::new();
    for tri in mesh.indices.chunks_exact(3) {
        for k in 0..3 {
            let (a, b) = (key(tri[k]), key(tri[(k + 1) % 3]));
            *edges.entry((a, b)).or_default() += 1;
        }
    }
    for (&(a, b), &count) in &edges {
        assert_eq!(count, 1, "{what}: directed edge used {count} times");
        assert_eq!(edges.get(&(b, a)), Some(&1), "{what}: edge without its twin");
    }
}

/// Signed volume by the divergence theorem: positive when the closed surface faces outward.
fn signed_volume(mesh: &Mesh) -> f32 {
    mesh.indices
        .chunks_exact(3)
        .map(|t| {
            let [a, b, c] = [0, 1, 2].map(|k| mesh.positions[t[k] as usize]);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

#[test]
fn nested_boxes_are_closed_outward_and_of_the_right_size() {
    let s = builtin("nested").expect("nested");
    assert_eq!(s.scene.meshes.len(), 3);
    for (mesh, half) in s.scene.meshes.iter().zip([1.5f32, 1.0, 0.5]) {
        assert_watertight(mesh, "nested box");
        let exact = (2.0 * half).powi(3);
        assert!((signed_volume(mesh) - exact).abs() < 1e-5 * exact);
    }
}

#[test]
fn other_closed_objects_are_watertight() {
    let halo = builtin("halo").expect("halo");
    assert_watertight(&halo.scene.meshes[1], "halo slab");
    assert!(signed_volume(&halo.scene.meshes[1]) > 0.0);
    let spheres = builtin("spheres").expect("spheres");
    for mesh in &spheres.scene.meshes[1..] {
        assert_watertight(mesh, "sphere");
        assert!(signed_volume(mesh) > 0.0);
    }
    // A 48 x 24 polyhedron has 98.6% of the sphere's volume; 32 x 16 has 96.8%.
    let unit = sphere_mesh(Vec3::ZERO, 1.0, 48, 24);
    let ratio = signed_volume(&unit) / (4.0 / 3.0 * std::f32::consts::PI);
    assert!((0.98..1.0).contains(&ratio), "volume ratio {ratio}");
}

#[test]
fn builtin_albedos_are_valid_and_cornell_has_red_and_green_walls() {
    for s in all_builtins() {
        for m in &s.scene.meshes {
            assert!(
                m.albedo.to_array().iter().all(|c| (0.0..=1.0).contains(c)),
                "{}",
                s.name
            );
        }
    }
    // Seen from the default camera, the left wall (x = -2) is red and the right one green.
    let cornell = builtin("cornell").expect("cornell");
    let wall_at = |x: f32| {
        cornell
            .scene
            .meshes
            .iter()
            .find(|m| m.positions.iter().all(|p| p.x == x))
            .map(|m| m.albedo)
            .expect("side wall")
    };
    let (left, right) = (wall_at(-2.0), wall_at(2.0));
    assert!(left.x > 3.0 * left.y && left.x > 3.0 * left.z, "left {left}");
    assert!(
        right.y > 2.0 * right.x && right.y > 2.0 * right.z,
        "right {right}"
    );
}

#[test]
fn flatten_repeats_each_mesh_albedo_and_only_the_albedo_hash_sees_it() {
    let s = builtin("spheres").expect("spheres");
    let flat = s.scene.flatten();
    assert_eq!(flat.albedo.len(), flat.positions.len());
    let mut at = 0;
    for m in &s.scene.meshes {
        assert!(flat.albedo[at..at + m.positions.len()]
            .iter()
            .all(|&a| a == m.albedo));
        at += m.positions.len();
    }
    // Meshes without normals get unshared vertices; each still carries its mesh's albedo.
    let mut recoloured = s.scene.clone();
    recoloured.meshes[0].normals.clear();
    recoloured.meshes[0].albedo = Vec3::new(0.1, 0.2, 0.3);
    let faceted = recoloured.flatten();
    assert_eq!(faceted.albedo.len(), faceted.positions.len());
    assert_eq!(faceted.albedo[0], Vec3::new(0.1, 0.2, 0.3));

    // AO does not depend on colour: the AO cache key ignores it, the albedo hash does not.
    let mut repainted = s.scene.clone();
    repainted.meshes[1].albedo = Vec3::splat(0.5);
    let repainted = repainted.flatten();
    assert_eq!(repainted.content_hash(), flat.content_hash());
    assert_ne!(repainted.albedo_hash(), flat.albedo_hash());
    // An empty list means the default everywhere, and hashes as such.
    let mut implicit = flat.clone();
    implicit.albedo.clear();
    let mut explicit = flat.clone();
    explicit.albedo = vec![Mesh::DEFAULT_ALBEDO; flat.positions.len()];
    assert_eq!(implicit.albedo_hash(), explicit.albedo_hash());
    assert_eq!(implicit.albedo_at(3), Mesh::DEFAULT_ALBEDO);
}

#[test]
fn validate_refuses_an_albedo_outside_the_unit_range() {
    use layered_ao::scene::GeometryError;
    let mut scene = builtin("plane").expect("plane").scene;
    for bad in [
        Vec3::new(1.5, 0.5, 0.5),
        Vec3::new(0.5, -0.1, 0.5),
        Vec3::splat(f32::NAN),
    ] {
        scene.meshes[0].albedo = bad;
        assert!(
            matches!(
                scene.validate(),
                Err(GeometryError::AlbedoOutOfRange { mesh: 0, .. })
            ),
            "{bad}"
        );
    }
}

#[test]
fn spheres_touch_the_floor_in_one_point() {
    let s = builtin("spheres").expect("spheres");
    for mesh in &s.scene.meshes[1..] {
        let lowest = mesh.positions.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
        let at_zero = mesh.positions.iter().filter(|p| p.y == 0.0).count();
        assert_eq!((lowest, at_zero), (0.0, 1));
    }
}

// ---------------------------------------------------------------------------------------------
// glTF
// ---------------------------------------------------------------------------------------------

#[cfg(feature = "gltf")]
mod gltf_tests {
    use super::*;
    use layered_ao::scene::gltf_io::{
        export_glb, export_glb_bytes, load_glb_bytes, load_gltf, load_gltf_bytes, load_gltf_bytes_with,
        load_gltf_with, GltfError, LoadOptions, LoadedScene,
    };

    /// A triangle as 27 floats: three positions, three normals, three albedos.
    fn sorted_triangles(flat: &FlatMesh) -> Vec<[f32; 27]> {
        let mut out: Vec<[f32; 27]> = flat
            .indices
            .chunks_exact(3)
            .map(|t| {
                let mut a = [0.0; 27];
                for k in 0..3 {
                    let v = t[k] as usize;
                    let (p, n) = (flat.positions[v], flat.normals[v]);
                    a[3 * k..3 * k + 3].copy_from_slice(&p.to_array());
                    a[9 + 3 * k..9 + 3 * k + 3].copy_from_slice(&n.to_array());
                    a[18 + 3 * k..18 + 3 * k + 3].copy_from_slice(&flat.albedo_at(v).to_array());
                }
                a
            })
            .collect();
        out.sort_by(|a, b| {
            a.iter()
                .zip(b)
                .map(|(x, y)| x.total_cmp(y))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        out
    }

    #[test]
    fn export_then_import_gives_the_same_triangles_for_every_builtin() {
        for s in all_builtins() {
            let flat = s.scene.flatten();
            let glb = export_glb_bytes(&flat).expect("export");
            let loaded = load_glb_bytes(&glb).unwrap_or_else(|e| panic!("{}: {e}", s.name));
            assert!(loaded.warnings.is_empty(), "{}: {:?}", s.name, loaded.warnings);
            let back = loaded.scene.flatten();
            let (a, b) = (sorted_triangles(&flat), sorted_triangles(&back));
            assert_eq!(a.len(), b.len(), "{}", s.name);
            // Positions and albedos go through f32 bits unchanged and the node is the
            // identity; normals are renormalised on load, which moves a unit vector by at
            // most a few ulps.
            for (x, y) in a.iter().zip(&b) {
                for (u, v) in x.iter().zip(y) {
                    assert!((u - v).abs() <= 1e-6, "{}: {u} vs {v}", s.name);
                }
            }
        }
    }

    #[test]
    fn exported_glb_is_well_formed() {
        let flat = builtin("cornell").expect("cornell").scene.flatten();
        let glb = export_glb_bytes(&flat).expect("export");
        assert_eq!(&glb[0..4], b"glTF");
        let word = |at: usize| u32::from_le_bytes([glb[at], glb[at + 1], glb[at + 2], glb[at + 3]]);
        assert_eq!(word(4), 2);
        assert_eq!(word(8) as usize, glb.len());
        let json_len = word(12) as usize;
        assert_eq!(json_len % 4, 0);
        assert_eq!(&glb[16..20], b"JSON");
        let bin_at = 20 + json_len;
        assert_eq!(word(bin_at) % 4, 0);
        assert_eq!(&glb[bin_at + 4..bin_at + 8], b"BIN\0");
        assert_eq!(bin_at + 8 + word(bin_at) as usize, glb.len());
        // The gltf crate accepts it, and POSITION carries the exact bounds.
        let doc = gltf::Gltf::from_slice(&glb).expect("valid glTF");
        let acc = doc.accessors().next().expect("accessor 0");
        let bounds = flat.bounds();
        let as_vec3 = |v: Option<gltf::json::Value>| -> Vec3 {
            let v: [f32; 3] = gltf::json::deserialize::from_value(v.expect("min/max")).expect("3");
            Vec3::from_array(v)
        };
        assert_eq!(as_vec3(acc.min()), bounds.min);
        assert_eq!(as_vec3(acc.max()), bounds.max);
    }

    #[test]
    fn export_to_file_and_load_back() {
        let dir = temp_dir();
        let path = dir.path().join("spheres.glb");
        let flat = builtin("spheres").expect("spheres").scene.flatten();
        export_glb(&flat, &path).expect("export");
        let back = load_gltf(&path).expect("load").scene.flatten();
        assert_eq!(back.positions, flat.positions);
        assert_eq!(back.indices, flat.indices);
        assert_eq!(back.albedo, flat.albedo);
    }

    #[test]
    fn export_writes_one_diffuse_material_per_albedo() {
        let b = builtin("cornell").expect("cornell");
        let flat = b.scene.flatten();
        let glb = export_glb_bytes(&flat).expect("export");
        let doc = gltf::Gltf::from_slice(&glb).expect("valid glTF");
        let mut colours: Vec<[f32; 4]> = doc
            .materials()
            .map(|m| {
                assert_eq!(m.pbr_metallic_roughness().metallic_factor(), 0.0);
                m.pbr_metallic_roughness().base_color_factor()
            })
            .collect();
        // White, red and green: the blocks share the white walls' material.
        assert_eq!(colours.len(), 3, "{colours:?}");
        colours.dedup();
        assert_eq!(colours.len(), 3);
        for m in &b.scene.meshes {
            assert!(colours.iter().any(|c| Vec3::new(c[0], c[1], c[2]) == m.albedo));
        }
        // Every primitive names a material; loading gives back one mesh per albedo.
        let mesh = doc.meshes().next().expect("mesh 0");
        assert!(mesh.primitives().all(|p| p.material().index().is_some()));
        let loaded = load_glb_bytes(&glb).expect("load");
        assert_eq!(loaded.scene.meshes.len(), 3);
        // Hand-built geometry without albedo exports the default.
        let mut plain = flat.clone();
        plain.albedo.clear();
        let back = load_glb_bytes(&export_glb_bytes(&plain).expect("export")).expect("load");
        assert!(back.scene.meshes.iter().all(|m| m.albedo == Mesh::DEFAULT_ALBEDO));
        // An albedo glTF cannot hold is refused.
        plain.albedo = vec![Vec3::splat(1.5); plain.positions.len()];
        assert!(matches!(
            export_glb_bytes(&plain),
            Err(GltfError::InvalidGeometry { .. })
        ));
    }

    #[test]
    fn export_refuses_what_glb_cannot_hold() {
        assert!(matches!(
            export_glb_bytes(&FlatMesh::default()),
            Err(GltfError::NoTriangles { .. })
        ));
        let mut flat = builtin("plane").expect("plane").scene.flatten();
        flat.positions[0].x = f32::NAN;
        assert!(matches!(
            export_glb_bytes(&flat),
            Err(GltfError::NonFinitePosition { .. })
        ));
        flat.positions[0].x = 0.0;
        flat.indices[0] = 99;
        assert!(matches!(
            export_glb_bytes(&flat),
            Err(GltfError::IndexOutOfRange { .. })
        ));
    }

    // ---- hand-written documents ----

    fn base64(bytes: &[u8]) -> String {
        const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut s = String::new();
        for chunk in bytes.chunks(3) {
            let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
            let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
            for k in 0..4 {
                if k <= chunk.len() {
                    s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
                } else {
                    s.push('=');
                }
            }
        }
        s
    }

    /// Builds the binary part and the accessor/view JSON of a test document.
    #[derive(Default)]
    struct Doc {
        bin: Vec<u8>,
        views: Vec<String>,
        accessors: Vec<String>,
    }

    impl Doc {
        fn view(&mut self, bytes: &[u8]) -> usize {
            self.view_with(bytes, "")
        }
        /// A view whose elements are `stride` bytes apart.
        fn view_strided(&mut self, bytes: &[u8], stride: usize) -> usize {
            self.view_with(bytes, &format!(r#","byteStride":{stride}"#))
        }
        fn view_with(&mut self, bytes: &[u8], extra: &str) -> usize {
            while !self.bin.len().is_multiple_of(4) {
                self.bin.push(0);
            }
            self.views.push(format!(
                r#"{{"buffer":0,"byteOffset":{},"byteLength":{}{extra}}}"#,
                self.bin.len(),
                bytes.len()
            ));
            self.bin.extend_from_slice(bytes);
            self.views.len() - 1
        }
        /// A VEC3 accessor of integer components, each element padded to 4-byte alignment
        /// as vertex attributes must be. `component_type` is the glTF code (5120 BYTE ...).
        fn int_vec3(&mut self, v: &[[i32; 3]], component_type: u32, normalized: bool, name: &str) -> usize {
            let size = match component_type {
                5120 | 5121 => 1,
                _ => 2,
            };
            let stride = 4 * size;
            let mut bytes = Vec::new();
            for e in v {
                for &c in e {
                    bytes.extend_from_slice(&c.to_le_bytes()[..size]);
                }
                bytes.resize(bytes.len() + stride - 3 * size, 0);
            }
            let view = self.view_strided(&bytes, stride);
            self.accessor(format!(
                r#"{{"bufferView":{view},"componentType":{component_type},"normalized":{normalized},"count":{},"type":"VEC3","name":"{name}"}}"#,
                v.len()
            ))
        }
        fn accessor(&mut self, json: String) -> usize {
            self.accessors.push(json);
            self.accessors.len() - 1
        }
        /// Float accessor of `ty` ("VEC3", "VEC2", ...) with `comps` components.
        fn floats(&mut self, v: &[f32], ty: &str, comps: usize) -> usize {
            let bytes: Vec<u8> = v.iter().flat_map(|f| f.to_le_bytes()).collect();
            let view = self.view(&bytes);
            let count = v.len() / comps;
            self.accessor(format!(
                r#"{{"bufferView":{view},"componentType":5126,"count":{count},"type":"{ty}"}}"#
            ))
        }
        fn indices(&mut self, v: &[u32]) -> usize {
            let bytes: Vec<u8> = v.iter().flat_map(|i| i.to_le_bytes()).collect();
            let view = self.view(&bytes);
            self.accessor(format!(
                r#"{{"bufferView":{view},"componentType":5125,"count":{},"type":"SCALAR"}}"#,
                v.len()
            ))
        }
        /// The document; `uri` is the buffer's URI (None: no uri, as in a GLB) and `body`
        /// the scene part (meshes, nodes, scenes).
        fn json(&self, uri: Option<&str>, body: &str) -> String {
            let uri = uri.map(|u| format!(r#","uri":"{u}""#)).unwrap_or_default();
            format!(
                r#"{{"asset":{{"version":"2.0"}},{body},"buffers":[{{"byteLength":{}{uri}}}],"bufferViews":[{}],"accessors":[{}]}}"#,
                self.bin.len(),
                self.views.join(","),
                self.accessors.join(",")
            )
        }
        fn embedded(&self, body: &str) -> Vec<u8> {
            let uri = format!("data:application/octet-stream;base64,{}", base64(&self.bin));
            self.json(Some(&uri), body).into_bytes()
        }
    }

    const TRI: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

    /// One triangle as mesh 0, with accessors 0 (positions) and 1 (indices).
    fn one_triangle(indices: &[u32]) -> Doc {
        let mut d = Doc::default();
        d.floats(&TRI, "VEC3", 3);
        d.indices(indices);
        d
    }

    const MESH0: &str = r#""meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}]"#;

    fn single_node(mesh_json: &str) -> String {
        format!(r#"{mesh_json},"nodes":[{{"mesh":0}}],"scenes":[{{"nodes":[0]}}],"scene":0"#)
    }

    #[test]
    fn gltf_with_embedded_data_uri_loads() {
        let dir = temp_dir();
        let path = dir.path().join("tri.gltf");
        let doc = one_triangle(&[0, 1, 2]);
        std::fs::write(&path, doc.embedded(&single_node(MESH0))).expect("write");
        let loaded = load_gltf(&path).expect("load");
        assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
        let flat = loaded.scene.flatten();
        assert_eq!(flat.triangle(0), [Vec3::ZERO, Vec3::X, Vec3::Y]);
        // No NORMAL in the file: the face normal, +Z for this counter-clockwise triangle.
        assert!(flat.normals.iter().all(|&n| n == Vec3::Z));
    }

    #[test]
    fn gltf_with_external_bin_and_node_hierarchy_loads() {
        let dir = temp_dir();
        let doc = one_triangle(&[0, 1, 2]);
        std::fs::write(dir.path().join("tri data.bin"), &doc.bin).expect("write bin");
        // Parent translates by (10, 0, 0); the child scales by 2 and holds the mesh, so the
        // world positions are 2 p + (10, 0, 0). The percent-encoded space tests URI decoding.
        let body = format!(
            r#"{MESH0},"nodes":[{{"translation":[10,0,0],"children":[1]}},{{"scale":[2,2,2],"mesh":0}}],"scenes":[{{"nodes":[0]}}]"#
        );
        let path = dir.path().join("tri.gltf");
        std::fs::write(&path, doc.json(Some("tri%20data.bin"), &body)).expect("write");
        let flat = load_gltf(&path).expect("load").scene.flatten();
        let offset = Vec3::new(10.0, 0.0, 0.0);
        assert_eq!(
            flat.triangle(0),
            [offset, offset + 2.0 * Vec3::X, offset + 2.0 * Vec3::Y]
        );
    }

    #[test]
    fn glb_with_bin_chunk_loads_and_a_file_without_nodes_places_meshes_once() {
        // A hand-assembled GLB whose buffer is the BIN chunk.
        let doc = one_triangle(&[0, 1, 2]);
        let glb = make_glb(doc.json(None, MESH0).as_bytes(), &doc.bin);
        let loaded = load_glb_bytes(&glb).expect("load");
        assert_eq!(loaded.scene.nodes.len(), 1);
        assert_eq!(
            loaded.warnings.len(),
            1,
            "the no-nodes warning: {:?}",
            loaded.warnings
        );
    }

    fn load_err(bytes: &[u8]) -> GltfError {
        match load_gltf_bytes(bytes, None) {
            Ok(_) => panic!("loaded malformed input"),
            Err(e) => {
                // Every error names its input and says something.
                let text = e.to_string();
                assert!(text.starts_with("<memory>: ") && text.len() > 12, "{text}");
                e
            }
        }
    }

    #[test]
    fn truncated_json_and_garbage_are_parse_errors() {
        let good = one_triangle(&[0, 1, 2]).embedded(&single_node(MESH0));
        assert!(load_gltf_bytes(&good, None).is_ok());
        for cut in [0, 1, good.len() / 2, good.len() - 1] {
            assert!(
                matches!(load_err(&good[..cut]), GltfError::Parse { .. }),
                "cut {cut}"
            );
        }
        let garbage: Vec<u8> = (0..4096u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        assert!(matches!(load_err(&garbage), GltfError::Parse { .. }));
        assert!(matches!(load_err(b"glTF\x02\0\0\0"), GltfError::Parse { .. }));
    }

    #[test]
    fn every_truncation_of_a_glb_is_an_error_not_a_panic() {
        let glb = export_glb_bytes(&builtin("nested").expect("nested").scene.flatten()).expect("export");
        for cut in 0..glb.len() {
            assert!(load_glb_bytes(&glb[..cut]).is_err(), "cut at {cut}");
        }
        // The header's length field is honoured: too short a length is a parse error too.
        let mut short = glb.clone();
        short[8..12].copy_from_slice(&8u32.to_le_bytes());
        assert!(matches!(load_err(&short), GltfError::Parse { .. }));
    }

    /// A GLB container around `json` and `bin` (both padded to 4 bytes).
    fn make_glb(json: &[u8], bin: &[u8]) -> Vec<u8> {
        let (mut json, mut bin) = (json.to_vec(), bin.to_vec());
        while !json.len().is_multiple_of(4) {
            json.push(b' ');
        }
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut glb = Vec::new();
        glb.extend_from_slice(b"glTF");
        glb.extend_from_slice(&2u32.to_le_bytes());
        glb.extend_from_slice(&(total as u32).to_le_bytes());
        glb.extend_from_slice(&(json.len() as u32).to_le_bytes());
        glb.extend_from_slice(b"JSON");
        glb.extend_from_slice(&json);
        glb.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        glb.extend_from_slice(b"BIN\0");
        glb.extend_from_slice(&bin);
        glb
    }

    #[test]
    fn corrupted_files_never_panic() {
        // Mutations from a fixed-seed LCG: (a) random bytes anywhere in an exported GLB,
        // (b) random digits in the JSON of a hand-made GLB with a node hierarchy, which keeps
        // the JSON valid and so reaches the semantic checks (counts, offsets, indices).
        // LAYERED_AO_FUZZ_ITERS raises the count for a longer local run (10^5 runs clean).
        let iters: usize = std::env::var("LAYERED_AO_FUZZ_ITERS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(1500);
        let glb = export_glb_bytes(&builtin("halo").expect("halo").scene.flatten()).expect("glb");
        let mut doc = one_triangle(&[0, 1, 2]);
        doc.indices(&[0, 1, 2, 2, 1, 0]);
        let body = r#""meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1},{"attributes":{"POSITION":0},"indices":2,"mode":5}]}],"nodes":[{"children":[1,2]},{"mesh":0,"translation":[1,2,3]},{"mesh":0,"children":[3]},{"scale":[2,2,2]}],"scenes":[{"nodes":[0]}],"scene":0"#;
        let json = doc.json(None, body).into_bytes();
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) as usize
        };
        let digits: Vec<usize> = (0..json.len()).filter(|&i| json[i].is_ascii_digit()).collect();
        let (mut loaded, mut semantic) = (0usize, 0usize);
        for _ in 0..iters {
            let mut bytes = glb.clone();
            for _ in 0..1 + next() % 4 {
                let at = next() % bytes.len();
                bytes[at] = next() as u8;
            }
            let _ = load_glb_bytes(&bytes);

            let mut text = json.clone();
            for _ in 0..1 + next() % 3 {
                let at = digits[next() % digits.len()];
                text[at] = b'0' + (next() % 10) as u8;
            }
            match load_glb_bytes(&make_glb(&text, &doc.bin)) {
                Ok(_) => loaded += 1,
                Err(GltfError::Parse { .. }) => {}
                Err(_) => semantic += 1,
            }
        }
        // The digit mutations must reach past parsing, or they test nothing.
        assert!(
            loaded > 0 && semantic > 0,
            "{loaded} loaded, {semantic} semantic errors"
        );
    }

    #[test]
    fn missing_buffer_file_and_bad_buffers() {
        let dir = temp_dir();
        let doc = one_triangle(&[0, 1, 2]);
        let path = dir.path().join("tri.gltf");
        std::fs::write(&path, doc.json(Some("nowhere.bin"), &single_node(MESH0))).expect("write");
        let err = load_gltf(&path).expect_err("must fail");
        assert!(matches!(err, GltfError::MissingBuffer { buffer: 0, .. }), "{err}");
        assert!(err.to_string().contains("tri.gltf") && err.to_string().contains("nowhere.bin"));

        // An external file cannot be used from memory without a base directory.
        let bytes = doc.json(Some("nowhere.bin"), &single_node(MESH0)).into_bytes();
        assert!(matches!(load_err(&bytes), GltfError::MissingBuffer { .. }));
        // Bad base64, unsupported scheme, and no BIN chunk for a buffer without URI.
        for uri in [
            Some("data:application/octet-stream;base64,@@@@"),
            Some("https://example.invalid/a.bin"),
            None,
        ] {
            let bytes = doc.json(uri, &single_node(MESH0)).into_bytes();
            assert!(
                matches!(load_err(&bytes), GltfError::MissingBuffer { .. }),
                "{uri:?}"
            );
        }
        // Declared byteLength larger than the data.
        let text = String::from_utf8(doc.embedded(&single_node(MESH0))).expect("utf8");
        let longer = text.replace(
            &format!(r#""byteLength":{},"uri""#, doc.bin.len()),
            r#""byteLength":4096,"uri""#,
        );
        assert!(matches!(
            load_err(longer.as_bytes()),
            GltfError::BufferTooShort { .. }
        ));
    }

    #[test]
    fn index_out_of_range_is_a_typed_error() {
        let doc = one_triangle(&[0, 1, 3]);
        let e = load_err(&doc.embedded(&single_node(MESH0)));
        assert!(
            matches!(
                e,
                GltfError::IndexOutOfRange {
                    index: 3,
                    vertex_count: 3,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn vec2_positions_are_the_wrong_accessor_type() {
        let mut d = Doc::default();
        d.floats(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0], "VEC2", 2);
        d.indices(&[0, 1, 2]);
        let e = load_err(&d.embedded(&single_node(MESH0)));
        assert!(
            matches!(
                e,
                GltfError::WrongAccessorType {
                    semantic: "POSITION",
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn accessors_reaching_past_their_view_are_out_of_bounds() {
        let mut d = Doc::default();
        let view = d.view(&TRI.map(f32::to_le_bytes).concat());
        // 3 vertices of data, an absurd count: rejected before anything is allocated.
        d.accessor(format!(
            r#"{{"bufferView":{view},"componentType":5126,"count":1000000000000,"type":"VEC3"}}"#
        ));
        d.indices(&[0, 1, 2]);
        let e = load_err(&d.embedded(&single_node(MESH0)));
        assert!(
            matches!(e, GltfError::AccessorOutOfBounds { accessor: 0, .. }),
            "{e}"
        );
    }

    #[test]
    fn non_triangle_primitives_are_skipped_with_one_warning() {
        let mut d = one_triangle(&[0, 1, 2]);
        d.indices(&[0, 1]); // accessor 2: a line
        let body = single_node(
            r#""meshes":[{"primitives":[
                {"attributes":{"POSITION":0},"indices":2,"mode":1},
                {"attributes":{"POSITION":0},"mode":0},
                {"attributes":{"POSITION":0},"indices":1}]}]"#,
        );
        let loaded = load_gltf_bytes(&d.embedded(&body), None).expect("load");
        assert_eq!(loaded.warnings.len(), 1, "{:?}", loaded.warnings);
        assert!(
            loaded.warnings[0].contains("skipped 2 non-triangle"),
            "{:?}",
            loaded.warnings
        );
        assert_eq!(loaded.scene.flatten().triangle_count(), 1);

        // With only lines there is nothing to render.
        let body =
            single_node(r#""meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":2,"mode":1}]}]"#);
        assert!(matches!(
            load_err(&d.embedded(&body)),
            GltfError::NoTriangles { .. }
        ));
    }

    #[test]
    fn triangle_strips_and_fans_are_converted() {
        // Four vertices of a unit square, as a strip (0 1 2 3) and a fan (0 1 3 2).
        let square = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0];
        for (mode, order) in [(5, [0u32, 1, 2, 3]), (6, [0, 1, 3, 2])] {
            let mut d = Doc::default();
            d.floats(&square, "VEC3", 3);
            d.indices(&order);
            let body = single_node(&format!(
                r#""meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"mode":{mode}}}]}}]"#
            ));
            let flat = load_gltf_bytes(&d.embedded(&body), None)
                .expect("load")
                .scene
                .flatten();
            assert_eq!(flat.triangle_count(), 2, "mode {mode}");
            // Both triangles keep the counter-clockwise (+Z) orientation; area 1 in total.
            let mut area = 0.0;
            for t in 0..2 {
                let [a, b, c] = flat.triangle(t);
                let n = (b - a).cross(c - a);
                assert!(n.z > 0.0, "mode {mode} triangle {t}");
                area += 0.5 * n.length();
            }
            assert!((area - 1.0f32).abs() < 1e-6);
        }
    }

    #[test]
    fn nan_position_is_a_typed_error() {
        let mut d = Doc::default();
        d.floats(&[0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0, 1.0, 0.0], "VEC3", 3);
        d.indices(&[0, 1, 2]);
        let e = load_err(&d.embedded(&single_node(MESH0)));
        assert!(matches!(e, GltfError::NonFinitePosition { vertex: 1, .. }), "{e}");
    }

    #[test]
    fn cyclic_and_too_deep_hierarchies_are_typed_errors() {
        let d = one_triangle(&[0, 1, 2]);
        let cyclic = format!(
            r#"{MESH0},"nodes":[{{"children":[1]}},{{"mesh":0,"children":[0]}}],"scenes":[{{"nodes":[0]}}]"#
        );
        let e = load_err(&d.embedded(&cyclic));
        assert!(matches!(e, GltfError::HierarchyCycle { node: 0, .. }), "{e}");

        // A chain of 100 nodes, the mesh at the bottom.
        let mut nodes: Vec<String> = (0..99)
            .map(|i| format!(r#"{{"children":[{}]}}"#, i + 1))
            .collect();
        nodes.push(r#"{"mesh":0}"#.to_string());
        let deep = format!(
            r#"{MESH0},"nodes":[{}],"scenes":[{{"nodes":[0]}}]"#,
            nodes.join(",")
        );
        let e = load_err(&d.embedded(&deep));
        assert!(
            matches!(e, GltfError::HierarchyTooDeep { max_depth: 64, .. }),
            "{e}"
        );
    }

    #[test]
    fn a_node_reused_under_many_parents_is_bounded() {
        // Each node lists the next one twice: 2^40 paths. Must end quickly with an error.
        let d = one_triangle(&[0, 1, 2]);
        let mut nodes: Vec<String> = (0..40)
            .map(|i| format!(r#"{{"children":[{0},{0}]}}"#, i + 1))
            .collect();
        nodes.push(r#"{"mesh":0}"#.to_string());
        let body = format!(
            r#"{MESH0},"nodes":[{}],"scenes":[{{"nodes":[0]}}]"#,
            nodes.join(",")
        );
        let e = load_err(&d.embedded(&body));
        assert!(matches!(e, GltfError::TooLarge { .. }), "{e}");
    }

    #[test]
    fn missing_normals_are_face_normals_for_flat_data_and_area_weighted_when_shared() {
        // Triangle A (v0 v1 v2) faces +Z with area 0.5; triangle B (v0 v1 v3) faces +Y with
        // area 1. They share the edge v0-v1.
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(0.0, 0.0, -2.0)];
        let shared_idx = [0u32, 1, 2, 0, 1, 3];
        // The orientation and area this test assumes for B: (v1 - v0) x (v3 - v0) = (0, 2, 0).
        let nb = (p[1] - p[0]).cross(p[3] - p[0]);
        assert!(nb.y > 0.0 && (nb.length() - 2.0).abs() < 1e-6);

        let floats = |pts: &[Vec3]| pts.iter().flat_map(|v| v.to_array()).collect::<Vec<f32>>();
        let load = |pts: &[Vec3], idx: &[u32]| {
            let mut d = Doc::default();
            d.floats(&floats(pts), "VEC3", 3);
            d.indices(idx);
            let loaded = load_gltf_bytes(&d.embedded(&single_node(MESH0)), None).expect("load");
            loaded.scene.meshes[0].normals.clone()
        };

        // Shared: v0 and v1 get normalize(area-weighted sum) = (0, 2, 1) / sqrt 5, not the
        // unweighted (0, 1, 1) / sqrt 2.
        let n = load(&p, &shared_idx);
        let expected = Vec3::new(0.0, 2.0, 1.0).normalize();
        for (i, want) in [(0, expected), (1, expected), (2, Vec3::Z), (3, Vec3::Y)] {
            assert!((n[i] - want).length() < 1e-6, "vertex {i}: {} vs {want}", n[i]);
        }

        // Flat: the same triangles with six unshared vertices get their face normals.
        let flat_pts: Vec<Vec3> = shared_idx.iter().map(|&i| p[i as usize]).collect();
        let n = load(&flat_pts, &[0, 1, 2, 3, 4, 5]);
        for (i, &v) in n.iter().enumerate() {
            let want = if i < 3 { Vec3::Z } else { Vec3::Y };
            assert!((v - want).length() < 1e-6, "vertex {i}: {v} vs {want}");
        }
    }

    #[test]
    fn base_colour_factor_becomes_albedo_per_material() {
        // One mesh, three primitives: red, no material (glTF's default: white), red again.
        // The two red ones merge; a textured material's texture is ignored with a warning.
        let d = one_triangle(&[0, 1, 2]);
        let body = single_node(
            r#""meshes":[{"primitives":[
                {"attributes":{"POSITION":0},"indices":1,"material":0},
                {"attributes":{"POSITION":0},"indices":1},
                {"attributes":{"POSITION":0},"indices":1,"material":1}]}],
              "materials":[
                {"pbrMetallicRoughness":{"baseColorFactor":[0.5,0.25,0.125,1.0]}},
                {"pbrMetallicRoughness":{"baseColorFactor":[0.5,0.25,0.125,0.5],
                                         "baseColorTexture":{"index":0}}}],
              "textures":[{"source":0}],
              "images":[{"uri":"never-read.png"}]"#,
        );
        let loaded = load_gltf_bytes(&d.embedded(&body), None).expect("load");
        let albedos: Vec<Vec3> = loaded.scene.meshes.iter().map(|m| m.albedo).collect();
        assert_eq!(albedos, [Vec3::new(0.5, 0.25, 0.125), Vec3::ONE]);
        assert_eq!(loaded.scene.meshes[0].indices.len(), 6);
        assert_eq!(loaded.scene.nodes.len(), 2);
        assert_eq!(loaded.warnings.len(), 1, "{:?}", loaded.warnings);
        assert!(
            loaded.warnings[0].contains("base colour texture ignored: albedo is baseColorFactor"),
            "{:?}",
            loaded.warnings
        );
        let flat = loaded.scene.flatten();
        assert_eq!(flat.albedo.len(), flat.positions.len());
        assert_eq!(flat.albedo_at(0), Vec3::new(0.5, 0.25, 0.125));
    }

    // ---- malformed or hostile files ----

    const QUANTIZED: &str =
        r#""extensionsUsed":["KHR_mesh_quantization"],"extensionsRequired":["KHR_mesh_quantization"]"#;

    #[test]
    fn quantized_positions_without_the_extension_are_refused_naming_the_accessor() {
        let mut d = Doc::default();
        d.int_vec3(&[[0, 0, 0], [2, 0, 0], [0, 2, 0]], 5121, false, "tiny positions");
        d.indices(&[0, 1, 2]);
        let e = load_err(&d.embedded(&single_node(MESH0)));
        assert!(
            matches!(
                &e,
                GltfError::QuantizedWithoutExtension {
                    accessor: 0,
                    name: Some(name),
                    semantic: "POSITION",
                    component_type: "UNSIGNED_BYTE",
                    ..
                } if name == "tiny positions"
            ),
            "{e}"
        );
        let text = e.to_string();
        for part in [
            "accessor 0",
            "tiny positions",
            "UNSIGNED_BYTE",
            "KHR_mesh_quantization",
        ] {
            assert!(text.contains(part), "{text}");
        }
        // Normals likewise.
        let mut d = one_triangle(&[0, 1, 2]);
        d.int_vec3(&[[0, 0, 127]; 3], 5120, true, "n");
        let body = single_node(
            r#""meshes":[{"primitives":[{"attributes":{"POSITION":0,"NORMAL":2},"indices":1}]}]"#,
        );
        let e = load_err(&d.embedded(&body));
        assert!(
            matches!(
                e,
                GltfError::QuantizedWithoutExtension {
                    accessor: 2,
                    semantic: "NORMAL",
                    component_type: "BYTE",
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn quantized_positions_and_normals_load_with_the_extension() {
        let normals_body = |n: usize| {
            format!(
                r#"{QUANTIZED},"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":{n}}},"indices":1}}]}}],"nodes":[{{"mesh":0,"scale":[0.5,0.5,0.5]}}],"scenes":[{{"nodes":[0]}}]"#
            )
        };
        let expected = [Vec3::ZERO, Vec3::X, Vec3::Y];
        // Plain integers (scaled back by the node, as quantising tools do), normalised
        // unsigned and signed shorts and bytes; normals as normalised signed bytes and shorts.
        let cases: [(&[[i32; 3]], u32, bool, f32); 5] = [
            (&[[0, 0, 0], [2, 0, 0], [0, 2, 0]], 5121, false, 1.0),
            (&[[0, 0, 0], [2, 0, 0], [0, 2, 0]], 5122, false, 1.0),
            (&[[0, 0, 0], [65535, 0, 0], [0, 65535, 0]], 5123, true, 2.0),
            (&[[0, 0, 0], [255, 0, 0], [0, 255, 0]], 5121, true, 2.0),
            (&[[0, 0, 0], [127, 0, 0], [0, 127, 0]], 5120, true, 2.0),
        ];
        for (k, (positions, component_type, normalized, scale)) in cases.into_iter().enumerate() {
            for (normal_type, one) in [(5120u32, 127), (5122, 32767)] {
                let mut d = Doc::default();
                d.int_vec3(positions, component_type, normalized, "p");
                d.indices(&[0, 1, 2]);
                // -128 (or -32768) is -1 after clamping, like -127.
                let n = d.int_vec3(
                    &[[0, 0, one], [0, 0, one], [0, 0, -one - 1]],
                    normal_type,
                    true,
                    "n",
                );
                let loaded = load_gltf_bytes(&d.embedded(&normals_body(n)), None)
                    .unwrap_or_else(|e| panic!("case {k}: {e}"));
                assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
                let flat = loaded.scene.flatten();
                let tri = flat.triangle(0);
                for (got, want) in tri.iter().zip(expected) {
                    assert!((*got * scale - want).length() < 1e-6, "case {k}: {tri:?}");
                }
                assert_eq!(flat.normals, [Vec3::Z, Vec3::Z, Vec3::NEG_Z], "case {k}");
            }
        }
        // Even with the extension, NORMAL must be normalised and positions not 32-bit.
        let mut d = one_triangle(&[0, 1, 2]);
        let n = d.int_vec3(&[[0, 0, 1]; 3], 5120, false, "n");
        let e = load_err(&d.embedded(&normals_body(n)));
        assert!(
            matches!(
                e,
                GltfError::WrongAccessorType {
                    semantic: "NORMAL",
                    ..
                }
            ),
            "{e}"
        );
        let mut d = Doc::default();
        let view = d.view(&[0u8; 36]);
        d.accessor(format!(
            r#"{{"bufferView":{view},"componentType":5125,"count":3,"type":"VEC3"}}"#
        ));
        d.indices(&[0, 1, 2]);
        let body = format!("{QUANTIZED},{}", single_node(MESH0));
        let e = load_err(&d.embedded(&body));
        assert!(
            matches!(
                e,
                GltfError::WrongAccessorType {
                    semantic: "POSITION",
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn unknown_major_versions_and_higher_min_versions_are_refused() {
        let good = String::from_utf8(one_triangle(&[0, 1, 2]).embedded(&single_node(MESH0))).expect("utf8");
        let with_asset = |asset: &str| good.replace(r#""asset":{"version":"2.0"}"#, asset);
        for asset in [
            r#""asset":{"version":"7.0"}"#,
            r#""asset":{"version":"1.0"}"#,
            r#""asset":{"version":"two"}"#,
            r#""asset":{"version":"2.1","minVersion":"2.1"}"#,
            r#""asset":{"version":"3.0","minVersion":"2.0"}"#,
        ] {
            let e = load_err(with_asset(asset).as_bytes());
            assert!(matches!(e, GltfError::UnsupportedVersion { .. }), "{asset}: {e}");
        }
        let e = load_err(with_asset(r#""asset":{"version":"7.0"}"#).as_bytes());
        assert!(
            matches!(&e, GltfError::UnsupportedVersion { version, min_version: None, .. } if version == "7.0"),
            "{e}"
        );
        assert!(e.to_string().contains("\"7.0\""), "{e}");
        // A later 2.x minor that does not say it needs more than 2.0 loads.
        for asset in [
            r#""asset":{"version":"2.1"}"#,
            r#""asset":{"version":"2.0","minVersion":"2.0"}"#,
        ] {
            load_gltf_bytes(with_asset(asset).as_bytes(), None).unwrap_or_else(|e| panic!("{asset}: {e}"));
        }
    }

    /// `root/asset/` holding a `.gltf` whose buffer URI is `uri`, `root/outside.bin` holding
    /// the triangle's data, and `root/asset/inside/data.bin` the same data.
    struct UriFixture {
        root: tempfile::TempDir,
        doc: Doc,
    }

    impl UriFixture {
        fn new() -> Self {
            let root = temp_dir();
            let doc = one_triangle(&[0, 1, 2]);
            std::fs::create_dir_all(root.path().join("asset/inside")).expect("dirs");
            std::fs::write(root.path().join("outside.bin"), &doc.bin).expect("outside");
            std::fs::write(root.path().join("asset/inside/data.bin"), &doc.bin).expect("inside");
            UriFixture { root, doc }
        }
        fn asset_dir(&self) -> std::path::PathBuf {
            self.root.path().join("asset")
        }
        /// Writes the `.gltf` naming `uri` and loads it with `options`.
        fn load(&self, uri: &str, options: &LoadOptions) -> Result<LoadedScene, GltfError> {
            let path = self.asset_dir().join("scene.gltf");
            std::fs::write(&path, self.doc.json(Some(uri), &single_node(MESH0))).expect("write");
            load_gltf_with(&path, options)
        }
    }

    #[test]
    fn buffer_uris_leaving_the_asset_folder_are_refused_unless_allowed() {
        let f = UriFixture::new();
        let strict = LoadOptions::default();
        f.load("inside/data.bin", &strict)
            .expect("a file inside the folder loads");
        f.load("inside/../inside/data.bin", &strict)
            .expect("dot-dot within the folder");

        let outside = f.root.path().join("outside.bin");
        let absolute = outside.to_str().expect("UTF-8 temp path").to_string();
        for uri in [
            "../outside.bin",
            absolute.as_str(),
            "../../../../etc/hostname",
            "/etc/hostname",
            "inside/../../outside.bin",
        ] {
            let e = f.load(uri, &strict).expect_err(uri);
            assert!(
                matches!(&e, GltfError::OutsideAssetDir { buffer: 0, uri: u, .. } if u == uri),
                "{uri}: {e}"
            );
            assert!(e.to_string().contains(&format!("{uri:?}")), "{e}");
        }

        // Widened: anywhere, or one more allowed folder.
        let anywhere = LoadOptions::default().allowing_paths_outside_asset_dir();
        let parent = LoadOptions::default().with_allowed_root(f.root.path());
        for options in [&anywhere, &parent] {
            for uri in ["../outside.bin", absolute.as_str()] {
                let flat = f
                    .load(uri, options)
                    .unwrap_or_else(|e| panic!("{uri}: {e}"))
                    .scene
                    .flatten();
                assert_eq!(flat.triangle(0), [Vec3::ZERO, Vec3::X, Vec3::Y]);
            }
        }
        // An allowed folder elsewhere does not open this one.
        let elsewhere = LoadOptions::default().with_allowed_root(f.asset_dir().join("inside"));
        assert!(matches!(
            f.load("../outside.bin", &elsewhere),
            Err(GltfError::OutsideAssetDir { .. })
        ));
        // From memory, the base folder is the asset folder.
        let bytes = f
            .doc
            .json(Some("../outside.bin"), &single_node(MESH0))
            .into_bytes();
        assert!(matches!(
            load_gltf_bytes(&bytes, Some(&f.asset_dir())),
            Err(GltfError::OutsideAssetDir { .. })
        ));
        load_gltf_bytes_with(&bytes, Some(&f.asset_dir()), &anywhere).expect("widened");
    }

    #[cfg(unix)]
    #[test]
    fn a_symbolic_link_out_of_the_asset_folder_counts_as_outside() {
        let f = UriFixture::new();
        std::os::unix::fs::symlink(f.root.path().join("outside.bin"), f.asset_dir().join("link.bin"))
            .expect("symlink");
        let e = f.load("link.bin", &LoadOptions::default()).expect_err("link out");
        assert!(matches!(e, GltfError::OutsideAssetDir { .. }), "{e}");
        let parent = LoadOptions::default().with_allowed_root(f.root.path());
        f.load("link.bin", &parent).expect("allowed root");
        // A link that stays inside is fine.
        std::os::unix::fs::symlink(
            f.asset_dir().join("inside/data.bin"),
            f.asset_dir().join("local.bin"),
        )
        .expect("symlink");
        f.load("local.bin", &LoadOptions::default()).expect("link inside");
    }

    #[test]
    fn io_error_names_the_file() {
        let dir = temp_dir();
        let path = dir.path().join("layered-ao-scenes-does-not-exist.glb");
        let e = load_gltf(&path).expect_err("must fail");
        assert!(matches!(e, GltfError::Io { .. }));
        assert!(e.to_string().contains("layered-ao-scenes-does-not-exist.glb"));
        assert!(std::error::Error::source(&e).is_some());
    }
}

// ---------------------------------------------------------------------------------------------
// Images
// ---------------------------------------------------------------------------------------------

#[cfg(feature = "images")]
mod image_tests {
    use super::*;
    use layered_ao::image_io::{
        read_exr_gray_f32, write_exr_gray_f32, write_png_depth_preview, write_png_gray8, write_png_rgba8,
        ImageIoError,
    };

    #[test]
    fn exr_round_trip_is_bit_exact_with_row_zero_first() {
        let dir = temp_dir();
        let path = dir.path().join("ao.exr");
        let (w, h) = (7u32, 5u32);
        // Distinct per-pixel values plus awkward ones: denormal, negative zero, huge, NaN.
        let mut values: Vec<f32> = (0..w * h)
            .map(|i| i as f32 / 34.0 + 1e-3 * (i % 3) as f32)
            .collect();
        values[1] = 1e-40;
        values[2] = -0.0;
        values[3] = 3.0e38;
        values[4] = f32::NAN;
        write_exr_gray_f32(&path, w, h, &values).expect("write");
        let (rw, rh, back) = read_exr_gray_f32(&path).expect("read");
        assert_eq!((rw, rh), (w, h));
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&values));

        // One channel, 32-bit float.
        let img = exr::prelude::read_first_flat_layer_from_file(&path).expect("exr");
        let channels = &img.layer_data.channel_data.list;
        assert_eq!(channels.len(), 1);
        assert!(matches!(
            channels[0].sample_data,
            exr::prelude::FlatSamples::F32(_)
        ));
    }

    #[test]
    fn pngs_decode_to_the_right_size_and_values() {
        let dir = temp_dir();
        let (w, h) = (6u32, 4u32);

        let ao: Vec<f32> = (0..w * h).map(|i| i as f32 / 23.0).collect::<Vec<_>>();
        let mut ao = ao;
        ao[0] = f32::NAN;
        ao[1] = -0.5;
        ao[2] = 1.5;
        let gray = dir.path().join("ao.png");
        write_png_gray8(&gray, w, h, &ao).expect("gray");
        let img = image::open(&gray).expect("decode").to_luma8();
        assert_eq!(img.dimensions(), (w, h));
        assert_eq!(img.get_pixel(0, 0).0, [0]); // NaN
        assert_eq!(img.get_pixel(1, 0).0, [0]); // clamped
        assert_eq!(img.get_pixel(2, 0).0, [255]); // clamped
        assert_eq!(img.get_pixel(5, 3).0, [255]); // 23 / 23, bottom-right
        assert_eq!(img.get_pixel(0, 1).0, [(6.0f32 / 23.0 * 255.0).round() as u8]); // row 1

        let rgba: Vec<u8> = (0..w * h * 4).map(|i| (i * 3) as u8).collect();
        let color = dir.path().join("rgba.png");
        write_png_rgba8(&color, w, h, &rgba).expect("rgba");
        let img = image::open(&color).expect("decode").to_rgba8();
        assert_eq!(img.dimensions(), (w, h));
        assert_eq!(img.as_raw(), &rgba);

        let mut depth: Vec<f32> = (0..w * h).map(|i| 1.0 + i as f32).collect();
        depth[3] = f32::INFINITY;
        depth[4] = 0.0;
        let preview = dir.path().join("depth.png");
        write_png_depth_preview(&preview, w, h, &depth).expect("depth");
        let img = image::open(&preview).expect("decode").to_luma8();
        assert_eq!(img.dimensions(), (w, h));
        assert_eq!(img.get_pixel(0, 0).0, [255]); // nearest
        assert_eq!(img.get_pixel(5, 3).0, [38]); // farthest: 0.15 * 255
        assert_eq!(img.get_pixel(3, 0).0, [0]); // empty (inf)
        assert_eq!(img.get_pixel(4, 0).0, [0]); // empty (0)
        assert!(img.get_pixel(1, 0).0[0] < 255 && img.get_pixel(1, 0).0[0] > 38);
    }

    #[test]
    fn image_errors_are_typed_and_name_the_path() {
        let dir = temp_dir();
        let path = dir.path().join("bad.png");
        assert!(matches!(
            write_png_gray8(&path, 4, 4, &[0.0; 15]),
            Err(ImageIoError::Size { len: 15, .. })
        ));
        assert!(matches!(
            write_exr_gray_f32(&path, 0, 0, &[]),
            Err(ImageIoError::Size { .. })
        ));
        assert!(matches!(
            write_png_rgba8(&path, 2, 2, &[0; 15]),
            Err(ImageIoError::Size { .. })
        ));
        let nowhere = dir.path().join("no/such/dir/ao.exr");
        let e = write_exr_gray_f32(&nowhere, 1, 1, &[0.5]).expect_err("must fail");
        assert!(e.to_string().contains("ao.exr"), "{e}");
        let e = read_exr_gray_f32(&nowhere).expect_err("must fail");
        assert!(
            matches!(e, ImageIoError::Io { .. } | ImageIoError::Decode { .. }),
            "{e}"
        );
        std::fs::write(&path, b"not an exr").expect("write");
        assert!(read_exr_gray_f32(&path).is_err());
    }
}

/// Not a check: renders a brute-force ray-cast preview of every builtin's default view
/// (depth and normals, 160 x 120) into `$LAYERED_AO_PREVIEW_DIR` (default: a temp folder)
/// and prints each scene's depth complexity, so the scenes can be looked at without Vulkan.
/// `cargo test --test scenes -- --ignored --nocapture preview`
#[cfg(feature = "images")]
#[test]
#[ignore]
fn preview_builtins() {
    use layered_ao::image_io::{write_png_depth_preview, write_png_rgba8};
    let dir = std::env::var_os("LAYERED_AO_PREVIEW_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("layered-ao-previews"));
    std::fs::create_dir_all(&dir).expect("preview dir");
    let (w, h) = (160u32, 120u32);
    for s in all_builtins() {
        let flat = s.scene.flatten();
        let mut depth = vec![f32::INFINITY; (w * h) as usize];
        let mut rgba = vec![0u8; (w * h * 4) as usize];
        let mut layer_hist = [0usize; 16];
        for y in 0..h {
            for x in 0..w {
                let ray = s.camera.primary_ray_world(x, y, w, h);
                let hits: Vec<(f32, usize)> = {
                    let mut v: Vec<(f32, usize)> = (0..flat.triangle_count())
                        .filter_map(|t| ray_triangle(&ray, flat.triangle(t)).map(|d| (d, t)))
                        .collect();
                    v.sort_by(|a, b| a.0.total_cmp(&b.0));
                    v.dedup_by(|b, a| (b.0 - a.0).abs() <= 1e-4 * a.0.max(1.0));
                    v
                };
                layer_hist[hits.len().min(15)] += 1;
                let i = (y * w + x) as usize;
                if let Some(&(t, tri)) = hits.first() {
                    let p = ray.origin + t * ray.dir;
                    depth[i] = -s.camera.view_from_world.transform_point3(p).z;
                    let n = flat.normals[flat.indices[3 * tri] as usize];
                    let c = (n * 0.5 + Vec3::splat(0.5)) * 255.0;
                    rgba[4 * i..4 * i + 4].copy_from_slice(&[c.x as u8, c.y as u8, c.z as u8, 255]);
                }
            }
        }
        write_png_depth_preview(&dir.join(format!("{}-depth.png", s.name)), w, h, &depth).expect("depth png");
        write_png_rgba8(&dir.join(format!("{}-normal.png", s.name)), w, h, &rgba).expect("png");
        let max_layers = layer_hist.iter().rposition(|&c| c > 0).unwrap_or(0);
        println!(
            "{:8} triangles {:6}  layers per pixel (0..): {:?}  max {max_layers}",
            s.name,
            flat.triangle_count(),
            &layer_hist[..=max_layers]
        );
    }
    println!("previews in {}", dir.display());
}
