//! `hbao` (shaders-glsl/hbao.comp): horizon-based AO (Bavoil & Sainz 2008). Per pixel,
//! `directions` screen directions, each marched in `steps` steps out to the projected radius;
//! a direction's occlusion is its horizon's rise above the tangent plane in solid angle,
//! `W(r) (sin h - sin h_prev)` with `W(r) = 1 - r^2/R^2`. It is HBAO's uniformly weighted
//! integral (the seed's `k_U` form) with a falloff, so against the cosine-weighted reference it
//! reads brighter than `gtao`; multi-layer, an occluder only raises the horizon where its solid
//! interval reaches down to it (see the shader header).

use super::{MethodDefaults, Preset};

pub const SHADER: &str = "hbao.comp";
pub const USES_NORMALS: bool = true;

/// Sample counts per preset: `directions x steps` pixel visits, each fetching the layers until
/// one lies behind the radius (so K layers cost up to K fetches per visit).
///
/// | preset | directions | steps | visits |
/// |---|---|---|---|
/// | low | 4 | 4 | 16 |
/// | medium | 6 | 6 | 36 |
/// | high | 8 | 8 | 64 |
/// | ultra | 16 | 12 | 192 |
///
/// Why: the visits equal `gtao`'s at every preset (its `directions` are slices marched both
/// ways), so the two compare at the same cost. Directions and steps grow together: at a
/// 96 x 72 benchmark size, 8 x 8 beat 16 x 4 (mean RMSE over the built-in scenes 0.048 vs 0.049
/// single-layer, 0.037 vs 0.041 with 4 layers) and 4 x 4 beat 8 x 2, since too few steps
/// miss contact creases while the rotation noise already spreads few directions. Steps beyond
/// the projected radius in pixels are not taken (the kernel dithers the step count down to
/// about one per pixel), so ultra's 12 steps pay off only where the radius spans 12+ pixels.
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
        // 0.05 rad (3 degrees) above the tangent plane: enough that the depth rounding and the
        // interpolated normals of flat and finely tessellated surfaces never count as occluders
        // (plane: AO 1 at every preset), and below 0.1, which lost measurably in creases
        // (high, 4 layers: mean RMSE 0.036 at 0.05, 0.037 at 0.1, 0.041 at 0.2; 0 left a trace
        // of self-occlusion on the plane).
        bias: 0.05,
    }
}
