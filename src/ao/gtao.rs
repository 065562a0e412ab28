//! `gtao` (shaders-glsl/gtao.comp): ground-truth-based AO (Jimenez et al. 2016), cosine-weighted
//! slices integrated in closed form so that it estimates the reference's `k_A`. Each slice keeps
//! a 32-sector visibility bitmask (Therrien et al. 2023) that every sample's solid interval,
//! clipped to the radius sphere, marks; the visible sectors are integrated with GTAO's inner
//! integral. With one layer and infinite thickness it is classic GTAO with a hard cut at R.

use super::{MethodDefaults, Preset};

pub const SHADER: &str = "gtao.comp";
/// The kernel with bent normals, and with SSDO (src/ao/directional.rs).
pub const SHADER_BENT: &str = "gtao_bent.comp";
pub const SHADER_SSDO: &str = "gtao_ssdo.comp";
pub const USES_NORMALS: bool = true;

/// Sample counts per preset: `directions` slices, each marched `steps` steps to both sides, so
/// `2 x directions x steps` pixel visits, each fetching the layers until one lies behind the
/// radius (K layers cost up to K fetches per visit).
///
/// | preset | slices | steps per side | visits |
/// |---|---|---|---|
/// | low | 2 | 4 | 16 |
/// | medium | 3 | 6 | 36 |
/// | high | 4 | 8 | 64 |
/// | ultra | 8 | 12 | 192 |
///
/// Why: the visits equal `hbao`'s at every preset, so the two compare at the same cost. At a
/// 96 x 72 benchmark size with 4 layers, steps were worth more than slices at equal cost
/// (mean RMSE over the built-in scenes: 2 x 4 0.032 vs 4 x 2 0.034, 3 x 6 0.023 vs 6 x 3 0.026,
/// 4 x 8 0.019 vs 8 x 4 0.022): contact needs samples near the receiver, and the per-pixel
/// rotation already spreads the slices. Steps beyond the projected radius in pixels are not
/// taken (the kernel dithers the step count down to about one per pixel), so ultra's 12 steps
/// pay off only where the radius spans 12+ pixels.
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
        // No angle bias: samples are measured in their own slice, which keeps the receiver's
        // own plane exactly on the hemisphere's edge (plane and nested: AO 1 at every preset),
        // and any bias rounds up to a whole 5.6-degree sector of lost contact occlusion.
        bias: 0.0,
    }
}
