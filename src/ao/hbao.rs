//! `hbao` (shaders-glsl/hbao.comp): horizon-based AO (Bavoil & Sainz 2008). Per pixel,
//! `directions` screen directions over the full circle, each marched in `steps` steps out to
//! the projected radius. It estimates the reference's cosine-weighted `k_A` (GTAO's slice
//! integral on each half slice), with HBAO's quadratic attenuation `W(r)` over the outer
//! [`FALLOFF_FRACTION`] of the radius (`1 - r^2/R^2` when that is 1): a sample's occlusion is
//! the cosine-weighted measure of the elevations it is the first to block, times `W(r)`. Occluded elevations are kept in a 32-sector bitmask per direction, so a solid
//! interval (multi-layer: entry to exit) blocks only the angles it covers. Without the
//! falloff it would be `gtao` with one-sided directions; with it, it reads brighter than the
//! reference wherever occluders are near the radius (see the shader header).

use super::{MethodDefaults, Preset};

pub const SHADER: &str = "hbao.comp";
/// The kernel with bent normals, and with SSDO (src/ao/directional.rs).
pub const SHADER_BENT: &str = "hbao_bent.comp";
pub const SHADER_SSDO: &str = "hbao_ssdo.comp";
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
        // (measured on the uniformly weighted kernel this one replaced, high, 4 layers: mean
        // RMSE 0.036 at 0.05, 0.037 at 0.1, 0.041 at 0.2; 0 left a trace of self-occlusion on
        // the plane). With the cosine weight the bias costs less still: the measure of the
        // first 0.05 rad above the tangent plane is about 0.05^2 / 2 of the half slice's 1/2.
        bias: 0.05,
    }
}

/// The outer fraction of the radius over which `W` falls from 1 to 0, the default of
/// [`super::AoSettings::falloff_fraction`]: `W(r) = (R^2 - r^2) / (R^2 - r0^2)` clamped to
/// [0, 1], with `r0 = (1 - fraction) R`, so 1 is the classic `W(r) = 1 - r^2/R^2` over the whole
/// radius. Why 0.1: the falloff exists to hide the cut where an occluder leaves the radius (any
/// band > 0 makes W continuous there, so an occluder fades in instead of popping), while the
/// reference cuts hard at R, so every wider band only drops occlusion the reference counts.
/// Measured at 160 x 120, high, 4 layers, reference 512 rays (RMSE at fraction 1 / 0.5 / 0.2 /
/// 0.1): halo 0.0229 / 0.0218 / 0.0173 / 0.0143, thin 0.0403 / 0.0344 / 0.0289 / 0.0274,
/// cornell 0.0821 / 0.0648 / 0.0445 / 0.0384, spheres 0.0620 / 0.0475 / 0.0299 / 0.0251. With
/// the classic falloff the layers barely help on `halo` (K = 1 -> 4: -3%): the slab's matter
/// lies 0.75 R to R from the wall, where `1 - r^2/R^2` is at most 0.44.
pub const FALLOFF_FRACTION: f32 = 0.1;
