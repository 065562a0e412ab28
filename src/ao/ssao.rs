//! `ssao` (shaders-glsl/ssao.comp): Crytek-style sphere sampling (Mittring 2007).
//!
//! `directions` points in the ball of radius R around the receiver (uniform in its volume),
//! as `ceil(directions / 2)` antithetic pairs (s, -s), rotated by a tiled 4 x 4 random
//! pattern. A point counts as occluding when the multi-layer rule puts it inside solid matter,
//! with a range check on how far behind the covering surface it lies (full weight up to 2R,
//! falling to 0 at 4R). k_A = mean over pairs of clamp(2 - occluded points of the pair, 0, 1),
//! which is exactly 1 on a plane. No normals are read; `steps` is unused (one point per
//! sample); `bias` is a depth tolerance as a fraction of R.
//!
//! The layers' free space counts only where the receiver can see it: a point below the
//! receiver's plane (fitted from the depth), or behind matter that ends behind the receiver's
//! depth, keeps the single-layer answer, and with K > 1 a point whose segment from the receiver
//! has its midpoint inside matter is occluded. Without these, K = 4 was less accurate than
//! K = 1 on 9 of the 44 tuning and built-in cameras (320x240, preset high: corridor-narrow-s2
//! along RMSE 0.157 against 0.138), with them on 1 (0.135), for 10-25% more AO time on lavapipe.

use super::{MethodDefaults, Preset};

pub const SHADER: &str = "ssao.comp";
pub const USES_NORMALS: bool = false;

/// Points per pixel per preset (each tests every layer at its pixel): 8, 16, 32, 64.
///
/// The classic 16 is `medium`. Measured RMSE against the reference (96 x 72, four layers, no
/// blur, 512 rays), low / medium / high / ultra: `cornell` 0.143 / 0.114 / 0.102 / 0.096,
/// `spheres` 0.089 / 0.081 / 0.074 / 0.073. Past 32 points the estimator's own bias (the volume
/// fraction of a ball is not the visibility of rays) dominates, and more samples mostly buy
/// smoothness.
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
