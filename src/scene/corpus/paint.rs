//! The corpus's colours: a muted albedo per mesh from its [`Part`], so that directional
//! occlusion has visible, varied bounces to get right.
//!
//! Ground and structures get one colour per family (what such a place is made of: a wood
//! floor, plaster walls, asphalt and concrete); each object draws one of eight muted colours
//! and a small brightness variation from a stream of its own, seeded by the scene's seed, so
//! objects vary from scene to scene. Every channel stays in 0.2..=0.85: dark enough that no
//! surface reflects nearly everything, bright enough that its bounce is visible. Painting
//! happens after the geometry is generated and draws from a separate stream, so it cannot
//! change a single vertex (the geometry hashes `tests/corpus.rs` pins stay as they were);
//! the paint is deterministic in the same way (exact 24-bit draws, `+ - *` only).

use glam::Vec3;

use super::rng::Rng;
use super::{Family, MeshInfo, Part};
use crate::scene::Scene;

/// The lowest and highest albedo channel the corpus uses (module docs).
pub const ALBEDO_RANGE: (f32, f32) = (0.2, 0.85);

/// What everything in a family's scenes stands on.
fn ground(family: Family) -> Vec3 {
    match family {
        // A warm grey floor for the clutter to rest on.
        Family::Clutter => Vec3::new(0.46, 0.43, 0.38),
        // Oiled wood.
        Family::Interior => Vec3::new(0.52, 0.37, 0.24),
        // Dry grass under the railings and foliage.
        Family::Thin => Vec3::new(0.34, 0.40, 0.24),
        // Flagstones.
        Family::Corridor => Vec3::new(0.40, 0.39, 0.37),
        // Earth.
        Family::Terrain => Vec3::new(0.45, 0.35, 0.25),
        // Asphalt.
        Family::City => Vec3::new(0.24, 0.24, 0.25),
    }
}

/// The fixed architecture of a family's scenes.
fn structure(family: Family) -> Vec3 {
    match family {
        // Plaster.
        Family::Interior => Vec3::new(0.76, 0.72, 0.65),
        // Sandstone canyon and corridor walls.
        Family::Corridor => Vec3::new(0.64, 0.49, 0.34),
        // Concrete facades.
        Family::City => Vec3::new(0.56, 0.55, 0.51),
        // Families without structures today: a neutral light stone, should one appear.
        Family::Clutter | Family::Thin | Family::Terrain => Vec3::new(0.66, 0.65, 0.61),
    }
}

/// Object colours: muted (no channel more than about 2.5 times another), none equal to a
/// ground or structure colour.
const OBJECT_PALETTE: [Vec3; 8] = [
    Vec3::new(0.62, 0.34, 0.24), // terracotta
    Vec3::new(0.40, 0.52, 0.36), // sage
    Vec3::new(0.30, 0.38, 0.56), // slate blue
    Vec3::new(0.68, 0.56, 0.28), // ochre
    Vec3::new(0.64, 0.42, 0.45), // dusty rose
    Vec3::new(0.26, 0.48, 0.46), // teal
    Vec3::new(0.44, 0.30, 0.46), // plum
    Vec3::new(0.78, 0.74, 0.62), // cream
];

/// Brightness of an object varies by this much either way (relative), so that two objects of
/// one palette colour still differ.
const OBJECT_BRIGHTNESS_SPREAD: f32 = 0.08;

/// Gives every mesh of a generated scene its albedo; `meshes[i]` describes `scene.meshes[i]`.
pub(crate) fn paint(scene: &mut Scene, meshes: &[MeshInfo], family: Family, seed: u64) {
    let mut rng = Rng::new(&format!("paint-{}", family.name()), seed);
    let (lo, hi) = ALBEDO_RANGE;
    for (mesh, info) in scene.meshes.iter_mut().zip(meshes) {
        mesh.albedo = match info.part {
            Part::Ground => ground(family),
            Part::Structure => structure(family),
            Part::Object => {
                let base = OBJECT_PALETTE[rng.below(OBJECT_PALETTE.len() as u32) as usize];
                let brightness = 1.0 + OBJECT_BRIGHTNESS_SPREAD * (2.0 * rng.unit() - 1.0);
                (base * brightness).clamp(Vec3::splat(lo), Vec3::splat(hi))
            }
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::corpus::specs;

    #[test]
    fn every_corpus_albedo_is_muted_and_parts_differ() {
        let (lo, hi) = ALBEDO_RANGE;
        for spec in specs() {
            let scene = spec.build();
            assert!(scene.scene.validate().is_ok(), "{}", spec.name);
            let mut by_part: [Vec<Vec3>; 3] = Default::default();
            for (mesh, info) in scene.scene.meshes.iter().zip(&scene.meshes) {
                let a = mesh.albedo;
                assert!(
                    a.min_element() >= lo && a.max_element() <= hi,
                    "{}: {a}",
                    spec.name
                );
                by_part[info.part as usize].push(a);
            }
            let [ground, structure, objects] = &by_part;
            assert!(!ground.is_empty() && !objects.is_empty(), "{}", spec.name);
            for o in objects {
                assert!(!ground.contains(o) && !structure.contains(o), "{}", spec.name);
            }
            assert!(ground.iter().all(|g| !structure.contains(g)), "{}", spec.name);
        }
    }

    #[test]
    fn objects_vary_by_seed_and_painting_is_deterministic() {
        let objects = |name: &str| {
            let scene = specs().iter().find(|s| s.name == name).map(|s| s.build());
            let scene = scene.unwrap_or_else(|| panic!("{name} is a corpus scene"));
            scene
                .scene
                .meshes
                .iter()
                .zip(&scene.meshes)
                .filter(|(_, info)| info.part == Part::Object)
                .map(|(m, _)| m.albedo)
                .collect::<Vec<_>>()
        };
        let names: Vec<&str> = specs()
            .iter()
            .filter(|s| s.family == Family::Clutter)
            .map(|s| s.name)
            .collect();
        assert!(names.len() >= 2);
        assert_eq!(objects(names[0]), objects(names[0]));
        assert_ne!(objects(names[0]), objects(names[1]));
        // Within one scene objects differ from each other too.
        let first = objects(names[0]);
        assert!(first.iter().any(|&a| a != first[0]));
    }
}
