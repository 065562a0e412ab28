//! `ssao` (shaders-glsl/ssao.comp): Crytek-style sphere sampling (Mittring 2007).
//!
//! `directions` points in the ball of radius R around the receiver (uniform in its volume),
//! as `ceil(directions / 2)` antithetic pairs (s, -s), rotated by a tiled 4 x 4 random
//! pattern. A point counts as occluding when the multi-layer rule puts it inside solid matter,
//! with a range check on how far behind the covering surface it lies (full weight up to 2R,
//! falling to 0 at 4R). k_A = mean over pairs of clamp(2 - occluded points of the pair, 0, 1),
//! which is exactly 1 on a plane. No normals are read; `steps` is unused (one point per
//! sample); `bias` is a depth tolerance as a fraction of R.

use super::{MethodDefaults, Preset};

pub const SHADER: &str = "ssao.comp";
pub const USES_NORMALS: bool = false;

/// Points per pixel per preset (each tests every layer at its pixel): 8, 16, 32, 64.
///
/// Crytek's original 16 is `medium`. Measured RMSE against the reference (96 x 72, four layers, no
/// blur), low / medium / high / ultra: `cornell` 0.142 / 0.121 / 0.113 / 0.111, `spheres`
/// 0.094 / 0.088 / 0.082 / 0.082. Past 32 points the estimator's own bias (the volume fraction
/// of a ball is not the visibility of rays) dominates, and more samples mostly buy smoothness.
pub fn defaults(preset: Preset) -> MethodDefaults {
    let samples = match preset {
        Preset::Low => 8,
        Preset::Medium => 16,
        Preset::High => 32,
        Preset::Ultra => 64,
    };
    // No bias: the kernel judges points against the receiver's own plane exactly (see the
    // shader), so a flat surface needs no tolerance beyond f32 rounding.
    MethodDefaults {
        directions: samples,
        steps: 1,
        bias: 0.0,
    }
}
