//! `hbao` (shaders-glsl/hbao.comp): horizon-based AO.

use super::{MethodDefaults, Preset};

pub const SHADER: &str = "hbao.comp";
pub const USES_NORMALS: bool = true;

pub fn defaults(preset: Preset) -> MethodDefaults {
    let (directions, steps) = match preset {
        Preset::Low => (4, 4),
        Preset::Medium => (6, 6),
        Preset::High => (8, 8),
        Preset::Ultra => (16, 12),
    };
    MethodDefaults {
        directions,
        steps,
        bias: 0.1,
    }
}
