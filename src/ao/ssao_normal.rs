//! `ssao-normal` (shaders-glsl/ssao_normal.comp): the normal-oriented hemisphere variant,
//! marched so that it estimates the reference's k_A: `directions` cosine-weighted rays around
//! the normal, `steps` points each (where K > 1 the last one at the radius, so that an
//! occluder entered near the end of the ray is found on every frame); a ray is blocked when
//! one of its points is inside solid matter by the multi-layer rule.

use super::{MethodDefaults, Preset};

pub const SHADER: &str = "ssao_normal.comp";
/// The kernel with bent normals, and with SSDO (src/ao/directional.rs).
pub const SHADER_BENT: &str = "ssao_normal_bent.comp";
pub const SHADER_SSDO: &str = "ssao_normal_ssdo.comp";
pub const USES_NORMALS: bool = true;

/// Sample counts per preset: directions x steps fetches of every layer.
pub fn defaults(preset: Preset) -> MethodDefaults {
    let (directions, steps) = match preset {
        Preset::Low => (8, 4),
        Preset::Medium => (12, 6),
        Preset::High => (16, 8),
        Preset::Ultra => (32, 12),
    };
    // The first 5% of the radius is skipped: at that distance a point only meets the receiver's
    // own depth quantisation.
    MethodDefaults {
        directions,
        steps,
        bias: 0.05,
    }
}
