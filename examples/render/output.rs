//! What the example writes besides its data files (`records.rs`): the AO image (EXR + PNG
//! preview), the reference and error heat map, the depth layers (EXR + PNG preview), the
//! layer-0 normal preview, the printed plan and summary, and the optional glTF export.

use crate::cli::{CameraPath, Options};
use crate::error::RenderError;
use crate::sequence::FrameRun;
use crate::setup::Setup;
use crate::{AoConfig, BytesCheck, Measured, Peeled};
use layered_ao::image_io::{
    is_empty_depth, write_exr_gray_f32, write_png_depth_preview, write_png_gray8, write_png_rgba8,
};
use layered_ao::plan::FramePlan;
use layered_ao::scene::{gltf_io, FlatMesh};
use std::fmt::Write as _;
use std::path::Path;

/// The normal preview's file name; only written when the G-buffer has normals.
const NORMAL_PREVIEW: &str = "normal_layer0.png";
/// The files only a `--reference` run writes.
pub const REFERENCE_FILES: [&str; 2] = ["reference.exr", "error.png"];

/// What [`write_layers`] did.
pub struct Written {
    pub files_written: usize,
}

/// Writes `depth_layer{k}.exr` and `.png` for every layer used and, when the G-buffer has
/// normals, `normal_layer0.png`; removes `depth_layer{k}` files left by an earlier, deeper run
/// into the same directory, and a normal preview left by a run with normals (a stale file would
/// misstate what this run peeled).
pub fn write_layers(gbuffer: &Peeled, dir: &Path) -> Result<Written, RenderError> {
    let (w, h) = (gbuffer.width, gbuffer.height);
    let has_normals = gbuffer.has_normals;
    let mut files_written = 0;
    for (k, layer) in gbuffer.layers.iter().enumerate() {
        // The EXR keeps the sentinel: +inf for an empty texel, exactly as the G-buffer holds it.
        write_exr_gray_f32(&dir.join(format!("depth_layer{k}.exr")), w, h, &layer.depth)?;
        write_png_depth_preview(&dir.join(format!("depth_layer{k}.png")), w, h, &layer.depth)?;
        files_written += 2;
        if k == 0 && has_normals {
            let rgba: Vec<u8> = layer
                .depth
                .iter()
                .zip(&layer.normal)
                .flat_map(|(&d, n)| {
                    if is_empty_depth(d) {
                        [0, 0, 0, 255]
                    } else {
                        // The usual normal-map colouring: each component from -1..1 to 0..255.
                        let c = (*n * 0.5 + 0.5).clamp(glam::Vec3::ZERO, glam::Vec3::ONE) * 255.0;
                        [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8, 255]
                    }
                })
                .collect();
            write_png_rgba8(&dir.join(NORMAL_PREVIEW), w, h, &rgba)?;
            files_written += 1;
        }
    }
    remove_stale_layers(dir, gbuffer.layers_used())?;
    if !has_normals {
        remove_stale_files(dir, &[NORMAL_PREVIEW])?;
    }
    Ok(Written { files_written })
}

/// Writes `ao.exr` (k_A as 32-bit float, bit-exact) and its 8-bit preview `ao.png`.
pub fn write_ao(dir: &Path, width: u32, height: u32, ao: &[f32]) -> Result<Written, RenderError> {
    write_exr_gray_f32(&dir.join("ao.exr"), width, height, ao)?;
    write_png_gray8(&dir.join("ao.png"), width, height, ao)?;
    Ok(Written { files_written: 2 })
}

/// Writes `reference.exr` (the ground truth's k_A, sky 1) and the heat map `error.png`.
#[cfg(feature = "reference")]
pub fn write_reference(
    dir: &Path,
    width: u32,
    height: u32,
    reference_ao: &[f32],
    heatmap_rgba: &[u8],
) -> Result<Written, RenderError> {
    write_exr_gray_f32(&dir.join(REFERENCE_FILES[0]), width, height, reference_ao)?;
    write_png_rgba8(&dir.join(REFERENCE_FILES[1]), width, height, heatmap_rgba)?;
    Ok(Written { files_written: 2 })
}

/// Removes the named files from `dir` where they exist (an earlier run's outputs that this run
/// does not produce); a missing file is not an error.
pub fn remove_stale_files(dir: &Path, names: &[&str]) -> Result<(), RenderError> {
    for name in names {
        let path = dir.join(name);
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => return Err(RenderError::Io { path, source }),
        }
    }
    Ok(())
}

/// Removes `depth_layer{k}.exr` / `.png` with `k >= layers_used`; touches no other file.
fn remove_stale_layers(dir: &Path, layers_used: u32) -> Result<(), RenderError> {
    let io = |source| RenderError::Io {
        path: dir.to_path_buf(),
        source,
    };
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let stem = name
            .strip_suffix(".exr")
            .or_else(|| name.strip_suffix(".png"))
            .and_then(|s| s.strip_prefix("depth_layer"));
        let stale = stem
            .filter(|digits| !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|digits| digits.parse::<u32>().ok())
            .is_some_and(|k| k >= layers_used);
        if stale {
            let path = entry.path();
            std::fs::remove_file(&path).map_err(|source| RenderError::Io { path, source })?;
        }
    }
    Ok(())
}

/// Writes the scene's world-space triangles as binary glTF. The exporter writes GLB only, so a
/// `.gltf` name (which promises JSON with external buffers) is refused rather than mislabelled.
pub fn export_geometry(flat: &FlatMesh, path: &Path) -> Result<(), RenderError> {
    if path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf"))
    {
        return Err(RenderError::usage(
            "--export-gltf",
            format!("{}: the export is binary glTF; use a .glb name", path.display()),
        ));
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|source| RenderError::Io {
            path: parent.to_path_buf(),
            source,
        })?;
    }
    gltf_io::export_glb(flat, path)?;
    Ok(())
}

/// Texels the coverage counts are out of: the G-buffer, guard band included.
fn pixels(g: &Peeled) -> u64 {
    g.gbuffer_px()
}

/// How the GPU times were taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Timing {
    /// One frame: the median of `frames_timed` runs after `warmup_frames`.
    Median {
        frames_timed: usize,
        warmup_frames: usize,
    },
    /// A sequence: every frame timed once; the reported times are the medians over the frames.
    PerFrame { frames: u32 },
}

/// `--print-plan`: the library's plan of the first frame, the coverage the (last) peel found,
/// and the plan of the next frame.
pub fn plan_text(
    options: &Options,
    first: &FramePlan,
    next: &FramePlan,
    g: &Peeled,
    check: BytesCheck,
) -> String {
    let used = g.layers_used();
    let total_px = pixels(g);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "first frame (planned before the peel; nothing known about the scene):"
    );
    let _ = write!(s, "{first}");
    let which = if options.ao.frames > 1 {
        format!(" of the last frame ({})", options.ao.frames - 1)
    } else {
        String::new()
    };
    let _ = writeln!(s, "coverage{which}: {used} of {} layer(s) kept", options.layers);
    for (k, &c) in g.coverage_px.iter().enumerate() {
        let percent = 100.0 * c as f64 / total_px as f64;
        let what = if k < used as usize {
            "kept"
        } else {
            "empty: the probe that notices a new layer"
        };
        let _ = writeln!(s, "  layer {k}: {c:>9} px covered ({percent:5.1}%)  {what}");
    }
    match check.warning() {
        None => {
            let _ = writeln!(
                s,
                "allocated: {} bytes, as the next frame's plan counts (with allocation rounding)",
                check.allocated
            );
        }
        Some(text) => {
            let _ = writeln!(s, "{text}");
        }
    }
    let _ = writeln!(s, "next frame (planned from the {used} layer(s) found):");
    let _ = write!(s, "{next}");
    s
}

/// What the ground truth and the comparison against it gave, for `metrics.json`. Plain
/// numbers, so this file does not depend on the `reference` feature.
pub struct ReferenceSummary {
    pub rays_per_pixel: u32,
    pub mean_stderr: f32,
    pub rays_per_second: f64,
    /// Wall-clock seconds of the computation (as stored, for a cache hit).
    pub seconds: f64,
    /// "hit", "computed", or "recomputed (why)".
    pub cache: String,
    pub rmse: f64,
    pub mae: f64,
    pub bias: f64,
    pub psnr: f64,
    pub p95: f64,
    pub edge_rmse: Option<f64>,
    pub pixels: usize,
    pub edge_pixels: usize,
    /// |AO - reference| at which error.png saturates.
    pub heatmap_scale: f32,
    pub noise_floor_warning: Option<String>,
}

/// RMSE over all pixels and over the edge band (`None`: the frame has no edge pixel).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorPair {
    pub rmse: f64,
    pub edge_rmse: Option<f64>,
}

/// One frame of a sequence against its own reference.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameErrors {
    pub unfiltered: ErrorPair,
    /// `None` with `--no-temporal`.
    pub filtered: Option<ErrorPair>,
    pub mean_stderr: f32,
    /// How the cache answered for this frame's camera.
    pub cache: String,
}

impl FrameErrors {
    pub fn filtered_rmse(&self) -> Option<f64> {
        self.filtered.map(|f| f.rmse)
    }

    pub fn filtered_edge_rmse(&self) -> Option<f64> {
        self.filtered.and_then(|f| f.edge_rmse)
    }
}

/// The mean of the values that are there; `None` when none is.
fn mean(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = values.flatten().collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn fixed(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.4}"))
}

/// The lines printed after a run.
pub fn summary(
    setup: &Setup,
    options: &Options,
    config: &AoConfig,
    m: &Measured,
    reference: Option<&ReferenceSummary>,
    frames: &[FrameRun],
) -> String {
    let s = &config.settings;
    let mut text = format!(
        "{}: {} x {}, {} {} {}, radius {} ({}), {} of {} layers\n",
        setup.scene_name,
        options.width_px,
        options.height_px,
        s.method.name(),
        s.preset.name(),
        options.ao.resolution.name(),
        s.radius,
        config.radius_source.name(),
        m.layers_used,
        options.layers,
    );
    match m.timing {
        Timing::Median {
            frames_timed,
            warmup_frames,
        } => {
            let _ = writeln!(
                text,
                "G-buffer {:.3} ms + AO {:.3} ms = {:.3} ms (medians of {frames_timed} after \
                 {warmup_frames} warm-up on {})",
                m.gbuffer_ms,
                m.ao_ms,
                m.gbuffer_ms + m.ao_ms,
                m.provenance.device
            );
        }
        Timing::PerFrame { frames: n } => {
            let path = match options.ao.path {
                CameraPath::Orbit { total_deg } => format!("a {total_deg}-degree orbit"),
                CameraPath::Dolly { fraction } => format!("a dolly of {fraction} of the distance"),
            };
            let filter = match options.ao.temporal {
                Some(t) => format!("temporal filter (history weight {})", t.history_weight),
                None => "no temporal filter (--no-temporal)".to_string(),
            };
            let temporal = m
                .temporal_ms
                .map_or(String::new(), |t| format!(" + temporal {t:.3} ms"));
            let _ = writeln!(
                text,
                "{n} frames along {path}, {filter}\n\
                 G-buffer {:.3} ms + AO {:.3} ms{temporal} = {:.3} ms (medians over the frames, each \
                 timed once, on {})",
                m.gbuffer_ms,
                m.ao_ms,
                m.gbuffer_ms + m.ao_ms + m.temporal_ms.unwrap_or(0.0),
                m.provenance.device
            );
        }
    }
    if !frames.is_empty() {
        let _ = writeln!(
            text,
            "frame  layers  rmse unfiltered  rmse filtered  edge unfiltered  edge filtered    ao ms  temporal ms"
        );
        for f in frames {
            let e = f.errors.as_ref();
            let _ = writeln!(
                text,
                "{:>5}  {:>6}  {:>15}  {:>13}  {:>15}  {:>13}  {:>7.3}  {:>11}",
                f.frame,
                f.layers_used,
                fixed(e.map(|e| e.unfiltered.rmse)),
                fixed(e.and_then(FrameErrors::filtered_rmse)),
                fixed(e.and_then(|e| e.unfiltered.edge_rmse)),
                fixed(e.and_then(FrameErrors::filtered_edge_rmse)),
                f.ao_ms,
                f.temporal_ms.map_or("-".to_string(), |t| format!("{t:.3}")),
            );
        }
        let errors = || frames.iter().map(|f| f.errors.as_ref());
        let unfiltered = mean(errors().map(|e| e.map(|e| e.unfiltered.rmse)));
        let filtered = mean(errors().map(|e| e.and_then(FrameErrors::filtered_rmse)));
        let edge_unfiltered = mean(errors().map(|e| e.and_then(|e| e.unfiltered.edge_rmse)));
        let edge_filtered = mean(errors().map(|e| e.and_then(FrameErrors::filtered_edge_rmse)));
        if let Some(u) = unfiltered {
            let _ = write!(
                text,
                "mean over {} frames: RMSE unfiltered {u:.4}, edge RMSE unfiltered {}",
                frames.len(),
                fixed(edge_unfiltered)
            );
            if let Some(f) = filtered {
                let ratio = |a: f64, b: Option<f64>| match b {
                    Some(b) if b > 0.0 => format!(" ({:.2} x unfiltered)", a / b),
                    _ => String::new(),
                };
                let _ = write!(
                    text,
                    "; RMSE filtered {f:.4}{}, edge RMSE filtered {}{}",
                    ratio(f, Some(u)),
                    fixed(edge_filtered),
                    edge_filtered.map_or(String::new(), |e| ratio(e, edge_unfiltered)),
                );
            }
            text.push('\n');
        }
    }
    if let Some(r) = reference {
        let edge = r.edge_rmse.map_or("n/a".to_string(), |e| format!("{e:.4}"));
        let of = if frames.is_empty() {
            ""
        } else {
            " (last frame's result)"
        };
        let _ = writeln!(
            text,
            "reference {} rays/px ({}), mean standard error {:.4}; RMSE {:.4}, MAE {:.4}, \
             bias {:+.4}, PSNR {:.1} dB, p95 {:.4}, edge RMSE {edge}{of}",
            r.rays_per_pixel, r.cache, r.mean_stderr, r.rmse, r.mae, r.bias, r.psnr, r.p95
        );
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_files_go_and_missing_ones_are_fine() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("error.png"), b"old").unwrap();
        std::fs::write(dir.path().join("keep.txt"), b"mine").unwrap();
        remove_stale_files(dir.path(), &REFERENCE_FILES).unwrap();
        assert!(!dir.path().join("error.png").exists());
        assert!(dir.path().join("keep.txt").exists());
    }
}
