//! The corpus's scene list: every scene's name, family, seed and generator, in one table.

use super::{clutter, corridor, thin, CorpusScene, Family, Kind, SceneSpec};

/// Every corpus scene, in a fixed order (by family, then seed). Changing this table changes
/// the corpus: `tests/corpus.rs` pins the names, the splits and some geometry hashes.
pub(super) const SCENES: &[SceneSpec] = &[
    SceneSpec {
        name: "clutter-sparse-s1",
        family: Family::Clutter,
        seed: 1,
        purpose: "16 boxes and spheres in an 8 m square: contact, the free space under floating objects",
        kind: Kind::Clutter(clutter::Density::Sparse),
    },
    SceneSpec {
        name: "clutter-sparse-s2",
        family: Family::Clutter,
        seed: 2,
        purpose: "16 boxes and spheres in an 8 m square: contact, the free space under floating objects",
        kind: Kind::Clutter(clutter::Density::Sparse),
    },
    SceneSpec {
        name: "clutter-dense-s3",
        family: Family::Clutter,
        seed: 3,
        purpose: "52 boxes and spheres in an 8 m square: objects in front of objects, narrow gaps",
        kind: Kind::Clutter(clutter::Density::Dense),
    },
    SceneSpec {
        name: "clutter-dense-s4",
        family: Family::Clutter,
        seed: 4,
        purpose: "52 boxes and spheres in an 8 m square: objects in front of objects, narrow gaps",
        kind: Kind::Clutter(clutter::Density::Dense),
    },
    SceneSpec {
        name: "interior-s1",
        family: Family::Interior,
        seed: 1,
        purpose: "two furnished rooms and a doorway: wall creases, table legs, reveals",
        kind: Kind::Interior,
    },
    SceneSpec {
        name: "interior-s2",
        family: Family::Interior,
        seed: 2,
        purpose: "two furnished rooms and a doorway: wall creases, table legs, reveals",
        kind: Kind::Interior,
    },
    SceneSpec {
        name: "interior-s3",
        family: Family::Interior,
        seed: 3,
        purpose: "two furnished rooms and a doorway: wall creases, table legs, reveals",
        kind: Kind::Interior,
    },
    SceneSpec {
        name: "thin-railing-s1",
        family: Family::Thin,
        seed: 1,
        purpose: "a deck with a balustrade, a lattice and chairs: rows of thin bars",
        kind: Kind::Thin(thin::Variant::Railing),
    },
    SceneSpec {
        name: "thin-railing-s2",
        family: Family::Thin,
        seed: 2,
        purpose: "a deck with a balustrade, a lattice and chairs: rows of thin bars",
        kind: Kind::Thin(thin::Variant::Railing),
    },
    SceneSpec {
        name: "thin-foliage-s3",
        family: Family::Thin,
        seed: 3,
        purpose: "bushes of thin cards on stems behind a picket fence: one-sided thin occluders",
        kind: Kind::Thin(thin::Variant::Foliage),
    },
    SceneSpec {
        name: "thin-foliage-s4",
        family: Family::Thin,
        seed: 4,
        purpose: "bushes of thin cards on stems behind a picket fence: one-sided thin occluders",
        kind: Kind::Thin(thin::Variant::Foliage),
    },
    SceneSpec {
        name: "corridor-narrow-s1",
        family: Family::Corridor,
        seed: 1,
        purpose: "a 1.6-2.6 m corridor between tall walls, crates at their feet: the floor below the frame",
        kind: Kind::Corridor(corridor::Variant::Narrow),
    },
    SceneSpec {
        name: "corridor-narrow-s2",
        family: Family::Corridor,
        seed: 2,
        purpose: "a 1.6-2.6 m corridor between tall walls, crates at their feet: the floor below the frame",
        kind: Kind::Corridor(corridor::Variant::Narrow),
    },
    SceneSpec {
        name: "corridor-canyon-s3",
        family: Family::Corridor,
        seed: 3,
        purpose: "a canyon between jagged cliffs, boulders along them: deep creases, tall occluders",
        kind: Kind::Corridor(corridor::Variant::Canyon),
    },
    SceneSpec {
        name: "corridor-canyon-s4",
        family: Family::Corridor,
        seed: 4,
        purpose: "a canyon between jagged cliffs, boulders along them: deep creases, tall occluders",
        kind: Kind::Corridor(corridor::Variant::Canyon),
    },
    SceneSpec {
        name: "terrain-s2",
        family: Family::Terrain,
        seed: 2,
        purpose: "hills with arches, a tunnel, capped pillars and leaning slabs: ground under overhangs",
        kind: Kind::Terrain,
    },
    SceneSpec {
        name: "terrain-s3",
        family: Family::Terrain,
        seed: 3,
        purpose: "hills with arches, a tunnel, capped pillars and leaning slabs: ground under overhangs",
        kind: Kind::Terrain,
    },
    SceneSpec {
        name: "terrain-s4",
        family: Family::Terrain,
        seed: 4,
        purpose: "hills with arches, a tunnel, capped pillars and leaning slabs: ground under overhangs",
        kind: Kind::Terrain,
    },
    SceneSpec {
        name: "city-s2",
        family: Family::City,
        seed: 2,
        purpose: "blocks of buildings hundreds of radii across: sub-pixel radii, street creases",
        kind: Kind::City,
    },
    SceneSpec {
        name: "city-s3",
        family: Family::City,
        seed: 3,
        purpose: "blocks of buildings hundreds of radii across: sub-pixel radii, street creases",
        kind: Kind::City,
    },
    SceneSpec {
        name: "city-s4",
        family: Family::City,
        seed: 4,
        purpose: "blocks of buildings hundreds of radii across: sub-pixel radii, street creases",
        kind: Kind::City,
    },
];

/// Every corpus scene's descriptor, in the corpus's fixed order; builds nothing.
pub fn specs() -> &'static [SceneSpec] {
    SCENES
}

/// The descriptor of the corpus scene called `name`.
pub fn spec(name: &str) -> Option<&'static SceneSpec> {
    SCENES.iter().find(|s| s.name == name)
}

/// The corpus scene called `name`, generated; `None` for a name not in the corpus.
pub fn by_name(name: &str) -> Option<CorpusScene> {
    spec(name).map(SceneSpec::build)
}

/// Every corpus scene, generated (all 21: a few hundred milliseconds).
pub fn all() -> Vec<CorpusScene> {
    SCENES.iter().map(SceneSpec::build).collect()
}
