//! `gtao` (shaders-glsl/gtao.comp): ground-truth-based AO, cosine-weighted slices.

use super::{MethodDefaults, Preset};

pub const SHADER: &str = "gtao.comp";
pub const USES_NORMALS: bool = true;

pub fn defaults(preset: Preset) -> MethodDefaults {
    let (directions, steps) = match preset {
        Preset::Low => (2, 4),
        Preset::Medium => (3, 6),
        Preset::High => (4, 8),
        Preset::Ultra => (8, 12),
    };
    MethodDefaults {
        directions,
        steps,
        bias: 0.0,
    }
}
