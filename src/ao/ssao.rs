//! `ssao` (shaders-glsl/ssao.comp): Crytek-style sphere sampling as the seed describes it.

use super::{MethodDefaults, Preset};

pub const SHADER: &str = "ssao.comp";
pub const USES_NORMALS: bool = false;

pub fn defaults(preset: Preset) -> MethodDefaults {
    let samples = match preset {
        Preset::Low => 8,
        Preset::Medium => 16,
        Preset::High => 32,
        Preset::Ultra => 64,
    };
    MethodDefaults {
        directions: samples,
        steps: 1,
        bias: 0.0,
    }
}
