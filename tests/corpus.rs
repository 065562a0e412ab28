//! The procedural scene corpus (`scene::corpus`): its split, its determinism, the soundness
//! of every mesh, and, with the CPU ray caster, what each scene's cameras promise.
//!
//! The ray-cast checks are coarse on purpose (a few thousand rays per camera): they test the
//! scenes, not the renderer, and the whole file runs in seconds.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use glam::Vec3;
use layered_ao::scene::builtin::{box_mesh, box_mesh_open_bottom, sphere_mesh, BUILTIN_NAMES};
use layered_ao::scene::corpus::{
    self, CameraRole, Closure, Corpus, CorpusScene, Family, Member, Split, RADIUS_PER_FEATURE,
};
use layered_ao::scene::Mesh;

/// The corpus, generated once for every test in this file.
fn scenes() -> &'static [CorpusScene] {
    static SCENES: OnceLock<Vec<CorpusScene>> = OnceLock::new();
    SCENES.get_or_init(corpus::all)
}

/// The held-out scenes. A scene's seed decides its split (odd = held out); this list pins it,
/// so that no edit of the table or of the rule moves a scene between the sets unnoticed.
const HELD_OUT: &[&str] = &[
    "clutter-sparse-s1",
    "clutter-dense-s3",
    "interior-s1",
    "interior-s3",
    "thin-railing-s1",
    "thin-foliage-s3",
    "corridor-narrow-s1",
    "corridor-canyon-s3",
    "terrain-s3",
    "city-s3",
];

/// Most triangles any corpus scene may have: the reference ray tracer and lavapipe run on two
/// CPU cores, and a scene of this size still renders and traces in seconds.
const MAX_TRIANGLES: usize = 50_000;

#[test]
fn corpus_has_sixteen_or_more_scenes_in_six_families_with_both_splits() {
    let specs = corpus::specs();
    assert!(specs.len() >= 16, "{} scenes", specs.len());
    assert_eq!(Family::ALL.len(), 6);
    for family in Family::ALL {
        let of: Vec<_> = specs.iter().filter(|s| s.family == family).collect();
        assert!(of.len() >= 2, "{family}: {} scenes", of.len());
        for split in [Split::Tuning, Split::HeldOut] {
            assert!(
                of.iter().any(|s| s.split() == split),
                "{family} has no {split} scene"
            );
        }
    }
}

#[test]
fn held_out_scenes_are_exactly_the_pinned_list() {
    let held_out: Vec<&str> = corpus::specs()
        .iter()
        .filter(|s| s.split() == Split::HeldOut)
        .map(|s| s.name)
        .collect();
    assert_eq!(held_out, HELD_OUT);
    let from_set: Vec<&str> = Corpus::HeldOut.members().iter().map(Member::name).collect();
    assert_eq!(from_set, HELD_OUT);
    // The built scenes carry the same split as their descriptors.
    for s in scenes() {
        assert_eq!(s.split, Split::of_seed(s.seed), "{}", s.name);
        assert_eq!(
            HELD_OUT.contains(&s.name),
            s.split == Split::HeldOut,
            "{}",
            s.name
        );
    }
}

#[test]
fn names_are_stable_lower_case_and_carry_family_and_seed() {
    let mut seen = std::collections::BTreeSet::new();
    for s in corpus::specs() {
        assert!(seen.insert(s.name), "duplicate name {}", s.name);
        assert!(
            s.name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-'),
            "{}",
            s.name
        );
        assert!(s.name.starts_with(&format!("{}-", s.family.name())), "{}", s.name);
        assert!(s.name.ends_with(&format!("-s{}", s.seed)), "{}", s.name);
        assert!(!s.purpose.is_empty() && !s.purpose.contains('\n'), "{}", s.name);
        assert_eq!(corpus::spec(s.name), Some(s));
        assert!(!BUILTIN_NAMES.contains(&s.name));
    }
    assert!(corpus::by_name("no-such-scene").is_none());
    assert_eq!(
        Corpus::Builtin
            .members()
            .iter()
            .map(Member::name)
            .collect::<Vec<_>>(),
        BUILTIN_NAMES
    );
}

/// Geometry hashes of a few scenes. A deliberate change to a generator (or to the stream,
/// the primitives or `Scene::flatten`) changes them: update the pins in the same commit and
/// say so in its message; an accidental change fails here.
const PINNED_HASHES: &[(&str, u64)] = &[
    ("clutter-dense-s3", 0xa275_f3fe_80fa_ad79),
    ("interior-s2", 0xac22_6026_443b_573b),
    ("thin-foliage-s4", 0xd8ee_4f25_8b53_d026),
    ("corridor-canyon-s3", 0x04e9_2f7c_e91f_8b64),
    ("terrain-s3", 0x158b_a40b_8ed1_2c01),
    ("city-s4", 0x8b9c_771b_16ce_b4c7),
];

#[test]
fn the_same_seed_gives_the_same_triangles() {
    for s in scenes() {
        let again = corpus::by_name(s.name).expect("listed");
        assert_eq!(again.scene, s.scene, "{}", s.name);
        assert_eq!(
            again.scene.flatten().content_hash(),
            s.scene.flatten().content_hash()
        );
        assert_eq!(again.cameras, s.cameras, "{}", s.name);
    }
    let hash = |name: &str| {
        corpus::by_name(name)
            .expect("listed")
            .scene
            .flatten()
            .content_hash()
    };
    let actual: Vec<(&str, u64)> = PINNED_HASHES.iter().map(|&(n, _)| (n, hash(n))).collect();
    assert_eq!(
        actual, PINNED_HASHES,
        "geometry changed: see the comment on PINNED_HASHES"
    );
}

#[test]
fn different_seeds_of_one_generator_differ() {
    let all = scenes();
    for (i, a) in all.iter().enumerate() {
        for b in &all[i + 1..] {
            assert_ne!(
                a.scene.flatten().content_hash(),
                b.scene.flatten().content_hash(),
                "{} and {}",
                a.name,
                b.name
            );
        }
    }
}

/// Bit pattern of a position, with -0 and +0 the same (an edge key that welds corners).
fn key(p: Vec3) -> [u32; 3] {
    (p + Vec3::ZERO).to_array().map(f32::to_bits)
}

/// Directed edges of a mesh, welded by position: (from, to) -> count.
fn directed_edges(mesh: &Mesh) -> BTreeMap<([u32; 3], [u32; 3]), u32> {
    let mut edges = BTreeMap::new();
    for t in mesh.indices.chunks_exact(3) {
        for k in 0..3 {
            let (a, b) = (
                mesh.positions[t[k] as usize],
                mesh.positions[t[(k + 1) % 3] as usize],
            );
            *edges.entry((key(a), key(b))).or_insert(0) += 1;
        }
    }
    edges
}

/// Signed volume enclosed by a mesh (positive when wound outward), object space.
fn signed_volume(mesh: &Mesh) -> f64 {
    mesh.indices
        .chunks_exact(3)
        .map(|t| {
            let [a, b, c] = [0, 1, 2].map(|k| mesh.positions[t[k] as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// Checks one mesh against what its [`Closure`] promises; `Err` says what is wrong.
fn check_closure(mesh: &Mesh, closure: Closure) -> Result<(), String> {
    let edges = directed_edges(mesh);
    if let Some(((a, b), n)) = edges.iter().find(|(_, &n)| n > 1) {
        return Err(format!(
            "edge {a:?} -> {b:?} used {n} times in one direction (inconsistent winding)"
        ));
    }
    let (mut min, mut max) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for &p in &mesh.positions {
        min = min.min(p);
        max = max.max(p);
    }
    let on_bounds_face = |a: [u32; 3], b: [u32; 3]| {
        let (a, b) = (
            Vec3::from_array(a.map(f32::from_bits)),
            Vec3::from_array(b.map(f32::from_bits)),
        );
        (0..3).any(|k| (a[k] == min[k] && b[k] == min[k]) || (a[k] == max[k] && b[k] == max[k]))
    };
    for (&(a, b), _) in edges.iter() {
        if edges.contains_key(&(b, a)) {
            continue;
        }
        match closure {
            Closure::Closed => return Err(format!("open edge {a:?} -> {b:?}")),
            Closure::ClosedBySupport if !on_bounds_face(a, b) => {
                return Err(format!("open edge {a:?} -> {b:?} off the bounding box's faces"))
            }
            _ => {}
        }
    }
    if closure == Closure::Closed && signed_volume(mesh) <= 0.0 {
        return Err(format!("wound inward (volume {})", signed_volume(mesh)));
    }
    Ok(())
}

/// The closure check itself: it accepts a box, refuses it open or wound inward, and accepts
/// an open bottom only where that is declared.
#[test]
fn closure_check_tells_closed_from_open_and_inward() {
    let closed = box_mesh(Vec3::ZERO, Vec3::ONE);
    assert_eq!(check_closure(&closed, Closure::Closed), Ok(()));
    let open = box_mesh_open_bottom(Vec3::ZERO, Vec3::ONE);
    assert!(check_closure(&open, Closure::Closed).is_err());
    assert_eq!(check_closure(&open, Closure::ClosedBySupport), Ok(()));
    let mut inward = closed.clone();
    inward.indices.chunks_exact_mut(3).for_each(|t| t.swap(1, 2));
    assert!(check_closure(&inward, Closure::Closed).is_err());
    // A hole in the middle of a sphere is off its bounding box: no support closes it.
    let mut holed = sphere_mesh(Vec3::ZERO, 1.0, 16, 8);
    let middle = holed.indices.len() / 2 / 3 * 3;
    holed.indices.drain(middle..middle + 3);
    assert!(check_closure(&holed, Closure::ClosedBySupport).is_err());
    // Two copies of one triangle wound the same way are inconsistent even for a surface.
    let mut doubled = closed;
    doubled.indices.extend_from_within(0..3);
    assert!(check_closure(&doubled, Closure::Open).is_err());
}

#[test]
fn every_mesh_is_well_formed_and_closes_as_declared() {
    for s in scenes() {
        s.scene.validate().unwrap_or_else(|e| panic!("{}: {e}", s.name));
        assert_eq!(s.meshes.len(), s.scene.meshes.len(), "{}", s.name);
        assert_eq!(s.scene.nodes.len(), s.scene.meshes.len(), "{}", s.name);
        let mut closed = 0;
        for (i, (mesh, info)) in s.scene.meshes.iter().zip(&s.meshes).enumerate() {
            assert_eq!(s.scene.nodes[i].mesh, i, "{}: node {i}", s.name);
            assert!(!mesh.indices.is_empty(), "{}: mesh {i} is empty", s.name);
            for n in &mesh.normals {
                assert!((n.length() - 1.0).abs() < 1e-5, "{}: mesh {i} normal {n}", s.name);
            }
            check_closure(mesh, info.closure)
                .unwrap_or_else(|e| panic!("{}: mesh {i} ({info:?}): {e}", s.name));
            closed += (info.closure != Closure::Open) as usize;
        }
        assert!(closed > 0, "{}: no solids", s.name);
        // No zero-area or sliver triangles where they are rendered: the shortest height of
        // every triangle is at least 1e-4 of its longest edge.
        let flat = s.scene.flatten();
        for t in 0..flat.triangle_count() {
            let [a, b, c] = flat.triangle(t).map(|p| p.as_dvec3());
            let longest = (b - a).length().max((c - b).length()).max((a - c).length());
            let twice_area = (b - a).cross(c - a).length();
            assert!(
                twice_area >= 1e-4 * longest * longest,
                "{}: triangle {t} is degenerate",
                s.name
            );
            assert!(flat.triangle(t).iter().all(|p| p.is_finite()));
        }
        for n in &flat.normals {
            assert!(
                (n.length() - 1.0).abs() < 1e-5,
                "{}: flattened normal {n}",
                s.name
            );
        }
    }
}

#[test]
fn radius_follows_the_rule_and_is_small_against_the_scene() {
    for s in scenes() {
        assert!(s.feature_size_m > 0.0, "{}", s.name);
        assert_eq!(
            s.radius_world,
            RADIUS_PER_FEATURE * s.feature_size_m,
            "{}",
            s.name
        );
        let across = s.scene.bounds().diagonal() / s.radius_world;
        // Near field everywhere; "far larger than the radius" for the city blocks.
        let least = if s.family == Family::City { 100.0 } else { 8.0 };
        assert!(
            across >= least,
            "{}: the scene is only {across:.0} radii across",
            s.name
        );
    }
}

#[test]
fn triangle_counts_stay_within_budget() {
    for s in scenes() {
        let n = s.triangle_count();
        assert_eq!(n, s.scene.flatten().triangle_count());
        assert!(n <= MAX_TRIANGLES, "{}: {n} triangles", s.name);
    }
}

#[test]
fn every_scene_has_named_cameras_and_one_for_off_screen_occluders() {
    for s in scenes() {
        assert!(s.cameras.len() >= 2, "{}", s.name);
        let mut names: Vec<&str> = s.cameras.iter().map(|c| c.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), s.cameras.len(), "{}: camera names repeat", s.name);
        assert!(
            s.cameras.iter().any(|c| c.role == CameraRole::OffScreenOccluders),
            "{}: no off-screen-occluder camera",
            s.name
        );
        for c in &s.cameras {
            assert!(
                c.camera.near() > 0.0 && c.camera.far() > c.camera.near(),
                "{} {}",
                s.name,
                c.name
            );
            assert_eq!(s.camera(c.name), Some(c));
        }
    }
}

/// Regenerate with `LAYERED_AO_WRITE_DOCS=1 cargo test --test corpus docs_table`.
#[test]
fn docs_table_matches_the_generated_scenes() {
    let (begin, end) = ("<!-- corpus-table:begin -->\n", "<!-- corpus-table:end -->");
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/corpus.md");
    let text = std::fs::read_to_string(&path).expect("docs/corpus.md");
    let (Some(a), Some(b)) = (text.find(begin), text.find(end)) else {
        panic!("docs/corpus.md lacks the {begin:?} ... {end:?} markers");
    };
    let expected = docs_tables(scenes());
    if text[a + begin.len()..b] != expected {
        if std::env::var_os("LAYERED_AO_WRITE_DOCS").is_some() {
            let updated = format!("{}{}{}", &text[..a + begin.len()], expected, &text[b..]);
            std::fs::write(&path, updated).expect("write docs/corpus.md");
        } else {
            panic!("docs/corpus.md's tables are out of date; they should read:\n{expected}");
        }
    }
}

fn docs_tables(scenes: &[CorpusScene]) -> String {
    let mut out =
        String::from("| family | scenes | tuning | held-out | triangles |\n|---|---|---|---|---|\n");
    for family in Family::ALL {
        let of: Vec<&CorpusScene> = scenes.iter().filter(|s| s.family == family).collect();
        let count = |split| of.iter().filter(|s| s.split == split).count();
        let tris = of.iter().map(|s| s.triangle_count());
        let (lo, hi) = (tris.clone().min().unwrap_or(0), tris.max().unwrap_or(0));
        out += &format!(
            "| `{family}` | {} | {} | {} | {lo}-{hi} |\n",
            of.len(),
            count(Split::Tuning),
            count(Split::HeldOut)
        );
    }
    out += "\n| scene | family | split | triangles | cameras | R (m) | purpose |\n|---|---|---|---|---|---|---|\n";
    for s in scenes {
        let cameras: Vec<String> = s
            .cameras
            .iter()
            .map(|c| match c.role {
                CameraRole::OffScreenOccluders => format!("*{}*", c.name),
                _ => c.name.to_string(),
            })
            .collect();
        out += &format!(
            "| `{}` | {} | {} | {} | {} | {:.2} | {} |\n",
            s.name,
            s.family,
            s.split,
            s.triangle_count(),
            cameras.join(", "),
            s.radius_world,
            s.purpose
        );
    }
    out
}

#[cfg(feature = "reference")]
mod rays {
    //! Checks with the CPU ray caster.

    use super::*;
    use layered_ao::camera::Camera;
    use layered_ao::raycast::{Hit, RayCaster};
    use layered_ao::scene::corpus::Part;

    /// Linear view depth of a world point (distance along the view axis).
    fn view_depth(camera: &Camera, p: Vec3) -> f32 {
        -camera.view_from_world.transform_point3(p).z
    }

    /// Which mesh a hit triangle belongs to.
    fn mesh_of(ranges: &[std::ops::Range<usize>], triangle: usize) -> usize {
        ranges.partition_point(|r| r.end <= triangle)
    }

    fn casters() -> &'static [RayCaster] {
        static CASTERS: OnceLock<Vec<RayCaster>> = OnceLock::new();
        CASTERS.get_or_init(|| {
            scenes()
                .iter()
                .map(|s| RayCaster::new(&s.scene.flatten()))
                .collect()
        })
    }

    /// Every camera sees the scene: at least 40% of a 32 x 24 grid of primary rays hit
    /// geometry inside the view volume, and nothing is nearer than the near plane or beyond
    /// the far one (so the rasteriser clips nothing the scene meant to show).
    #[test]
    fn every_camera_sees_geometry_and_clips_none() {
        let (w, h) = (32, 24);
        let mut problems = Vec::new();
        for (s, caster) in scenes().iter().zip(casters()) {
            for c in &s.cameras {
                let mut seen = 0;
                for y in 0..h {
                    for x in 0..w {
                        let ray = c.camera.primary_ray_world(x, y, w, h);
                        let Some(hit) = caster.nearest(ray.origin, ray.dir, f32::INFINITY) else {
                            continue;
                        };
                        let depth = view_depth(&c.camera, hit.position);
                        if depth < c.camera.near() || depth > c.camera.far() {
                            problems.push(format!(
                                "{} {}: pixel ({x}, {y}) hits at depth {depth}, outside {}..{}",
                                s.name,
                                c.name,
                                c.camera.near(),
                                c.camera.far()
                            ));
                        }
                        seen += 1;
                    }
                }
                let fraction = seen as f32 / (w * h) as f32;
                eprintln!("{} {}: {:.0}% hit", s.name, c.name, 100.0 * fraction);
                if fraction < 0.4 {
                    problems.push(format!(
                        "{} {}: only {:.0}% of rays hit",
                        s.name,
                        c.name,
                        100.0 * fraction
                    ));
                }
            }
        }
        assert!(problems.is_empty(), "{}", problems.join("\n"));
    }

    /// 64 cosine-weighted directions around `n`, stratified on an 8 x 8 grid.
    fn hemisphere(n: Vec3) -> Vec<Vec3> {
        let (t, b) = n.any_orthonormal_pair();
        (0..64)
            .map(|k| {
                let (u, v) = (((k / 8) as f32 + 0.5) / 8.0, ((k % 8) as f32 + 0.5) / 8.0);
                let (r, phi) = (u.sqrt(), std::f32::consts::TAU * v);
                (r * phi.cos()) * t + (r * phi.sin()) * b + (1.0 - u).sqrt() * n
            })
            .collect()
    }

    /// Whether a world point lies outside the camera's view volume for a `w` x `h` image.
    fn outside_frame(camera: &Camera, p: Vec3, w: u32, h: u32) -> bool {
        let v = camera.view_from_world.transform_point3(p);
        let depth = -v.z;
        let layered_ao::camera::Projection::Perspective { fov_y_rad, .. } = camera.projection else {
            return true;
        };
        let tan = (0.5 * fov_y_rad).tan();
        let aspect = w as f32 / h as f32;
        depth < camera.near()
            || depth > camera.far()
            || (v.x / depth).abs() > aspect * tan
            || (v.y / depth).abs() > tan
    }

    /// The visible surface of a primary ray: its hit and the normal facing the camera.
    fn visible(
        caster: &RayCaster,
        camera: &Camera,
        x: u32,
        y: u32,
        w: u32,
        h: u32,
    ) -> Option<(Hit, Vec3, Vec3)> {
        let ray = camera.primary_ray_world(x, y, w, h);
        let hit = caster.nearest(ray.origin, ray.dir, f32::INFINITY)?;
        let depth = view_depth(camera, hit.position);
        if depth < camera.near() || depth > camera.far() {
            return None;
        }
        let n = if hit.shading_normal.dot(ray.dir) > 0.0 {
            -hit.shading_normal
        } else {
            hit.shading_normal
        };
        Some((hit, n, ray.dir))
    }

    /// For each edge of a `w` x `h` frame (top, bottom, left, right), the share of its band of
    /// pixels (the outer two rows or columns) that lose at least 2 of 64 hemisphere rays to
    /// geometry outside the frame: rays whose every hit within the radius lies outside the
    /// view volume, so that AO computed from what the frame holds (all its layers) would
    /// count them open. That is the error a guard band removes.
    fn off_screen_shares(s: &CorpusScene, caster: &RayCaster, camera: &Camera, w: u32, h: u32) -> [f32; 4] {
        let mut counts = [(0u32, 0u32); 4];
        for y in 0..h {
            for x in 0..w {
                let bands = [y < 2, y + 2 >= h, x < 2, x + 2 >= w];
                if !bands.iter().any(|&b| b) {
                    continue;
                }
                let Some((hit, n, dir)) = visible(caster, camera, x, y, w, h) else {
                    continue;
                };
                let origin = hit.spawn_origin(-dir);
                let lost = hemisphere(n)
                    .into_iter()
                    .filter(|&d| {
                        let hits = caster.hits_along(origin, d, s.radius_world, 32);
                        !hits.is_empty() && hits.iter().all(|hit| outside_frame(camera, hit.position, w, h))
                    })
                    .count();
                for (k, _) in bands.iter().enumerate().filter(|(_, &b)| b) {
                    counts[k].0 += 1;
                    counts[k].1 += (lost >= 2) as u32;
                }
            }
        }
        counts.map(|(visible, losing)| losing as f32 / visible.max(1) as f32)
    }

    /// The cameras that promise off-screen occluders keep that promise along one frame edge
    /// at 4:3 and at 16:9: at least a fifth of that edge's pixels lose some of their true
    /// openness to geometry outside the frame within the radius. (Walls and boxes just past
    /// the edge reach 50-100%; a table's 5 cm legs, the weakest case, 21-37%.)
    #[test]
    fn off_screen_cameras_have_occluders_just_outside_the_frame() {
        let mut problems = Vec::new();
        for (s, caster) in scenes().iter().zip(casters()) {
            for c in s
                .cameras
                .iter()
                .filter(|c| c.role == CameraRole::OffScreenOccluders)
            {
                for (w, h) in [(64, 48), (80, 45)] {
                    let shares = off_screen_shares(s, caster, &c.camera, w, h);
                    let best = shares.iter().copied().fold(0.0, f32::max);
                    if best < 0.2 {
                        problems.push(format!(
                            "{} {} at {w}x{h}: edge shares {shares:?}",
                            s.name, c.name
                        ));
                    }
                }
            }
        }
        assert!(problems.is_empty(), "{}", problems.join("\n"));
    }

    /// Primary-ray surfaces along every ray of a 64 x 48 image: the mesh of each crossing.
    fn crossings(s: &CorpusScene, caster: &RayCaster, camera: &Camera) -> Vec<Vec<usize>> {
        let ranges = s.triangle_ranges();
        let (w, h) = (64, 48);
        let mut out = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let ray = camera.primary_ray_world(x, y, w, h);
                let hits = caster.hits_along(ray.origin, ray.dir, f32::INFINITY, 16);
                out.push(hits.iter().map(|h| mesh_of(&ranges, h.triangle)).collect());
            }
        }
        out
    }

    /// Share of a camera's 64 x 48 pixels whose primary-ray crossings satisfy `pred`.
    fn share(s: &CorpusScene, caster: &RayCaster, camera: &Camera, pred: impl Fn(&[usize]) -> bool) -> f32 {
        let px = crossings(s, caster, camera);
        px.iter().filter(|p| pred(p)).count() as f32 / px.len() as f32
    }

    /// Terrain has real multi-layer depth: on some camera at least 5% of the pixels see an
    /// overhang first and the ground later along the same ray, three or more crossings in all
    /// (the ground under an arch, a cap rock or a slab, or inside the tunnel).
    #[test]
    fn terrain_shows_ground_under_overhangs() {
        for (s, caster) in scenes()
            .iter()
            .zip(casters())
            .filter(|(s, _)| s.family == Family::Terrain)
        {
            let best = s
                .cameras
                .iter()
                .map(|c| {
                    share(s, caster, &c.camera, |p| {
                        p.len() >= 3
                            && s.meshes[p[0]].part != Part::Ground
                            && p[1..].iter().any(|&m| s.meshes[m].part == Part::Ground)
                    })
                })
                .fold(0.0, f32::max);
            assert!(best >= 0.05, "{}: {:.1}% of pixels at best", s.name, 100.0 * best);
        }
    }

    /// Clutter has objects in front of objects: on some camera at least 0.5% of the pixels
    /// (5% for the dense scenes) cross two or more different objects. (Measured: 1.1-2.1% for
    /// the sparse scenes, 12-13% for the dense ones.)
    #[test]
    fn clutter_shows_objects_in_front_of_objects() {
        for (s, caster) in scenes()
            .iter()
            .zip(casters())
            .filter(|(s, _)| s.family == Family::Clutter)
        {
            let best = s
                .cameras
                .iter()
                .map(|c| {
                    share(s, caster, &c.camera, |p| {
                        let mut objects: Vec<usize> = p
                            .iter()
                            .copied()
                            .filter(|&m| s.meshes[m].part == Part::Object)
                            .collect();
                        objects.dedup();
                        objects.len() >= 2
                    })
                })
                .fold(0.0, f32::max);
            let least = if s.name.contains("dense") { 0.05 } else { 0.005 };
            assert!(
                best >= least,
                "{}: {:.1}% of pixels at best",
                s.name,
                100.0 * best
            );
        }
    }
}
