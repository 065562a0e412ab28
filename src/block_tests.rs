//! Every parameter block of every shader against its host mirror: the shaders' uniform and
//! push-constant blocks, reflected from the SPIR-V, must each have a registered host struct
//! whose members sit at the same offsets with the same types, and every host member must be
//! read by at least one of the shaders it is written for.

use crate::vk::{check_block, reflect, BlockEntry};

/// Shaders that only the crate's own tests and the example engine use; their push constants
/// are checked by the pipelines that the tests and the example make.
const TEST_ONLY: [&str; 5] = [
    "busywork.comp",
    "copyimage.comp",
    "roundtrip.comp",
    "integrate_depth.vert",
    "integrate_depth.frag",
];

fn entries() -> Vec<BlockEntry> {
    [
        crate::ao::params::BLOCKS,
        crate::ao::blur::BLOCKS,
        crate::ao::tile_classify::BLOCKS,
        crate::dual::BLOCKS,
        crate::temporal::BLOCKS,
        crate::engine::depth_import::BLOCKS,
        crate::peel::BLOCKS,
    ]
    .concat()
}

#[test]
fn every_host_block_matches_its_shaders() {
    for entry in entries() {
        let mut read = Vec::new();
        for shader in entry.shaders {
            let words = crate::shaders::by_name(shader).unwrap_or_else(|| panic!("{shader} compiled"));
            let r = reflect(words).unwrap_or_else(|e| panic!("{shader}: {e}"));
            let block = match entry.uniform_binding {
                None => r.push_constants.clone(),
                Some(b) => r
                    .uniform_blocks
                    .iter()
                    .find(|(set, binding, _)| (*set, *binding) == (0, b))
                    .map(|(_, _, l)| l.clone()),
            };
            let block = block.unwrap_or_else(|| panic!("{shader} has no block for {}", entry.name));
            match check_block(entry.members, entry.size_bytes, &block) {
                Ok(m) => read.extend(m),
                Err(e) => panic!("{} in {shader}: {e}", entry.name),
            }
        }
        for m in entry.members.iter().filter(|m| !m.name.starts_with("_pad")) {
            assert!(
                read.contains(&m.name),
                "{}: host member {} is in none of its shaders' blocks",
                entry.name,
                m.name
            );
        }
    }
}

#[test]
fn every_shader_block_has_a_host_mirror() {
    let entries = entries();
    for (shader, words) in crate::shaders::ALL {
        if TEST_ONLY.contains(shader) {
            continue;
        }
        let r = reflect(words).unwrap_or_else(|e| panic!("{shader}: {e}"));
        let covered = |uniform: Option<u32>| {
            entries
                .iter()
                .any(|e| e.uniform_binding == uniform && e.shaders.contains(shader))
        };
        if r.push_constants.is_some() {
            assert!(covered(None), "{shader}: push constants without a host mirror");
        }
        for (_, binding, _) in &r.uniform_blocks {
            assert!(
                covered(Some(*binding)),
                "{shader}: uniform block {binding} without a host mirror"
            );
        }
    }
}
