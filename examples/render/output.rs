//! What the example writes: the AO image (EXR + PNG preview), the reference and error heat map,
//! the depth layers (EXR + PNG preview), the layer-0 normal preview, `plan.json`,
//! `metrics.json`, the printed plan, and the optional glTF export.

use crate::cli::{Options, Resolution};
use crate::error::RenderError;
use crate::json::Json;
use crate::setup::{projection_info, Setup};
use crate::{AoConfig, Measured};
use layered_ao::ao::Preset;
use layered_ao::dual::{half_size, Combine};
use layered_ao::image_io::{
    is_empty_depth, write_exr_gray_f32, write_png_depth_preview, write_png_gray8, write_png_rgba8,
};
use layered_ao::peel::{self, LayeredGBuffer, DEPTH_FORMAT, NORMAL_FORMAT};
use layered_ao::scene::{gltf_io, FlatMesh};
use layered_ao::vk::ash::vk;
use layered_ao::vk::{texel_bytes, Gpu};
use std::path::Path;

/// The normal preview's file name; only written when the G-buffer has normals.
const NORMAL_PREVIEW: &str = "normal_layer0.png";
/// The files only a `--reference` run writes.
pub const REFERENCE_FILES: [&str; 2] = ["reference.exr", "error.png"];

/// What [`write_layers`] did.
pub struct Written {
    pub files_written: usize,
}

pub fn write_text(path: &Path, text: &str) -> Result<(), RenderError> {
    std::fs::write(path, text).map_err(|source| RenderError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `depth_layer{k}.exr` and `.png` for every layer used and, when the G-buffer has
/// normals, `normal_layer0.png`; removes `depth_layer{k}` files left by an earlier, deeper run
/// into the same directory, and a normal preview left by a run with normals (a stale file would
/// misstate what this run peeled).
pub fn write_layers(gpu: &Gpu, gbuffer: &LayeredGBuffer, dir: &Path) -> Result<Written, RenderError> {
    let (w, h) = (gbuffer.width, gbuffer.height);
    let has_normals = gbuffer.layers.first().is_some_and(|l| l.normal.is_some());
    let mut files_written = 0;
    for k in 0..gbuffer.layers_used() {
        let layer = gbuffer.read_layer(gpu, k)?;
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
        return Err(RenderError::usage(format!(
            "--export-gltf {}: the export is binary glTF; use a .glb name",
            path.display()
        )));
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

fn format_name(format: vk::Format) -> String {
    // ash prints formats by their Vulkan names without the VK_FORMAT_ prefix (R32_SFLOAT).
    format!("{format:?}")
}

fn projection_json(setup: &Setup) -> Json {
    let p = projection_info(&setup.camera);
    let opt = |v: Option<f32>| v.map_or(Json::Null, Json::f32);
    Json::object([
        ("kind", Json::str(p.kind.name())),
        ("fov_y_deg", opt(p.fov_y_deg)),
        ("near", Json::f32(p.near)),
        ("far", opt(p.far)),
        ("ortho_height", opt(p.ortho_height)),
    ])
}

fn pixels(g: &LayeredGBuffer) -> u64 {
    u64::from(g.width) * u64::from(g.height)
}

const MIB: f64 = 1024.0 * 1024.0;

/// One image the AO part of the frame creates.
struct PlannedImage {
    name: String,
    format: vk::Format,
    width: u32,
    height: u32,
    note: &'static str,
}

impl PlannedImage {
    fn bytes(&self) -> u64 {
        // Every format planned here is one texel_bytes knows; 0 would only understate memory.
        u64::from(texel_bytes(self.format).unwrap_or(0)) * u64::from(self.width) * u64::from(self.height)
    }

    fn json(&self) -> Json {
        Json::object([
            ("name", Json::str(&self.name)),
            ("format", Json::str(format_name(self.format))),
            ("width", Json::uint(self.width)),
            ("height", Json::uint(self.height)),
            ("array_layers", Json::uint(1u32)),
            ("bytes", Json::uint(self.bytes())),
            ("note", Json::str(self.note)),
        ])
    }
}

/// The AO part of the frame plan: its passes, the images they create, and what was left out.
struct AoPlan {
    passes: Vec<String>,
    images: Vec<PlannedImage>,
    left_out: Vec<String>,
}

impl AoPlan {
    fn bytes(&self) -> u64 {
        self.images.iter().map(PlannedImage::bytes).sum()
    }
}

fn combine_name(c: Combine) -> &'static str {
    match c {
        Combine::Min => "min",
        Combine::Product => "product",
    }
}

/// What `AoPass::run` or `DualPass::run` record for this G-buffer and these settings.
fn ao_plan(config: &AoConfig, g: &LayeredGBuffer) -> AoPlan {
    let s = &config.settings;
    let (method, preset) = (s.method.name(), s.preset.name());
    let used = g.layers_used();
    let (w, h) = (g.width, g.height);
    let r32 = |name: String, width, height, note| PlannedImage {
        name,
        format: vk::Format::R32_SFLOAT,
        width,
        height,
        note,
    };
    let mut passes = Vec::new();
    let mut images = Vec::new();
    let mut left_out = Vec::new();
    if used == 0 {
        passes.push("clear ao to 1 (transfer)".to_string());
        images.push(r32("ao".into(), w, h, "the output, k_A"));
        left_out.push("ao kernels: no layer has coverage, the frame is sky".to_string());
    } else {
        match config.resolution {
            Resolution::Full => {
                passes.push(format!(
                    "ao {method} {preset}, {used} layer(s), radius {} (compute)",
                    s.radius
                ));
                images.push(r32("ao".into(), w, h, "the output, k_A"));
                left_out.push("half-resolution targets: --resolution full".to_string());
            }
            Resolution::Dual => {
                let (hw, hh) = (half_size(w), half_size(h));
                let d = &config.dual;
                let small_layers = used.min(d.small_layers.max(1));
                for k in 0..used {
                    passes.push(format!("downsample layer {k} to {hw} x {hh} (compute)"));
                    images.push(PlannedImage {
                        name: format!("half_depth_layer{k}"),
                        format: DEPTH_FORMAT,
                        width: hw,
                        height: hh,
                        note: "edge-keeping downsample of the layer's depth",
                    });
                    if s.method.uses_normals() {
                        images.push(PlannedImage {
                            name: format!("half_normal_layer{k}"),
                            format: NORMAL_FORMAT,
                            width: hw,
                            height: hh,
                            note: "the normal of the texel the depth downsample kept",
                        });
                    }
                }
                if !s.method.uses_normals() {
                    // DualPass binds a half-size normal image even for a method without normals
                    // (the downsample shader's layout has the slot); it is allocated, so it is
                    // listed.
                    images.push(PlannedImage {
                        name: "half_normal_placeholder".into(),
                        format: NORMAL_FORMAT,
                        width: hw,
                        height: hh,
                        note: "bound in the normal slot of the downsample; never read",
                    });
                }
                passes.push(format!(
                    "ao {method} {preset} at half resolution, {used} layer(s), radius {} (compute)",
                    s.radius
                ));
                images.push(r32(
                    "ao_half".into(),
                    hw,
                    hh,
                    "large-radius AO at half resolution",
                ));
                passes.push(format!(
                    "ao {method} {} at full resolution, {small_layers} layer(s), radius {} (compute)",
                    Preset::Low.name(),
                    s.radius * d.small_radius_fraction
                ));
                images.push(r32("ao_small".into(), w, h, "small-radius AO at full resolution"));
                passes.push(format!(
                    "joint bilateral upsample, combine by {} (compute)",
                    combine_name(d.combine)
                ));
                images.push(r32("ao".into(), w, h, "the output, k_A"));
            }
        }
    }
    if !s.method.uses_normals() {
        left_out.push(format!("normal buffers: {method} uses no normals"));
    }
    if s.blur.is_none() {
        left_out.push("blur: off, each kernel's own output is measured".to_string());
    }
    left_out.push("temporal history: no temporal filtering (--frames 1)".to_string());
    AoPlan {
        passes,
        images,
        left_out,
    }
}

fn ao_settings_json(config: &AoConfig, g: &LayeredGBuffer) -> Json {
    let s = &config.settings;
    let mut fields = vec![
        ("method", Json::str(s.method.name())),
        ("preset", Json::str(s.preset.name())),
        ("resolution", Json::str(config.resolution.name())),
        ("radius", Json::f32(s.radius)),
        ("radius_source", Json::str(config.radius_source.name())),
        ("directions", Json::uint(s.directions)),
        ("steps", Json::uint(s.steps)),
        ("bias", Json::f32(s.bias)),
        // +inf (no peeled exit means infinitely thick) prints as null.
        ("thickness", Json::f32(s.thickness)),
        ("radius_px_max", Json::f32(s.radius_px_max)),
    ];
    if config.resolution == Resolution::Dual {
        let d = &config.dual;
        fields.push((
            "dual",
            Json::object([
                ("half_width", Json::uint(half_size(g.width))),
                ("half_height", Json::uint(half_size(g.height))),
                ("small_radius", Json::f32(s.radius * d.small_radius_fraction)),
                // DualPass runs the small-radius term at the method's low preset.
                ("small_preset", Json::str(Preset::Low.name())),
                ("combine", Json::str(combine_name(d.combine))),
                ("depth_tolerance", Json::f32(d.depth_tolerance)),
                ("normal_power", Json::f32(d.normal_power)),
            ]),
        ));
    }
    Json::object(fields)
}

/// The frame plan as it was executed: layers requested and peeled, each layer's coverage, the
/// resources the G-buffer and the AO passes hold, and what was left out.
pub fn plan_json(setup: &Setup, options: &Options, config: &AoConfig, g: &LayeredGBuffer) -> Json {
    let used = g.layers_used();
    let total_px = pixels(g);
    let probe_peeled = g.coverage_px.len() > used as usize;
    let ao = ao_plan(config, g);
    let layers: Vec<Json> = g
        .coverage_px
        .iter()
        .enumerate()
        .map(|(k, &c)| {
            Json::object([
                ("index", Json::uint(k as u64)),
                ("coverage_px", Json::uint(c)),
                ("coverage_fraction", Json::Num(c as f64 / total_px as f64)),
                ("kept", Json::Bool(k < used as usize)),
            ])
        })
        .collect();
    let mut resources = Vec::new();
    for (k, layer) in g.layers.iter().enumerate() {
        let images =
            std::iter::once(("depth", &layer.depth)).chain(layer.normal.as_ref().map(|n| ("normal", n)));
        for (what, image) in images {
            resources.push(Json::object([
                ("name", Json::str(format!("{what}_layer{k}"))),
                ("format", Json::str(format_name(image.format))),
                ("width", Json::uint(image.width)),
                ("height", Json::uint(image.height)),
                ("array_layers", Json::uint(image.layers)),
                ("bytes", Json::uint(image.size_bytes())),
            ]));
        }
    }
    resources.extend(ao.images.iter().map(PlannedImage::json));
    let mut left_out = Vec::new();
    if used < options.layers {
        left_out.push(Json::str(format!(
            "layers {used}..{}: layer {used} covers no pixel (the scene has no more surfaces)",
            options.layers - 1
        )));
    }
    left_out.extend(ao.left_out.iter().map(Json::str));
    let gbuffer_bytes = g.bytes();
    let per_px_layer = if used > 0 {
        Json::Num(gbuffer_bytes as f64 / (total_px as f64 * f64::from(used)))
    } else {
        Json::Null
    };
    let passes = peel_passes(g)
        .into_iter()
        .chain(ao.passes.iter().map(Json::str))
        .collect();
    Json::object([
        ("scene", Json::str(&setup.scene_name)),
        ("width", Json::uint(g.width)),
        ("height", Json::uint(g.height)),
        ("projection", projection_json(setup)),
        (
            "peel",
            Json::object([
                ("layers_requested", Json::uint(options.layers)),
                ("layers_used", Json::uint(used)),
                ("min_separation", Json::f32(options.min_separation)),
                ("relative_epsilon", Json::f32(peel::RELATIVE_EPSILON)),
                ("normals", Json::Bool(config.settings.method.uses_normals())),
                ("empty_probe_peeled", Json::Bool(probe_peeled)),
            ]),
        ),
        ("ao", ao_settings_json(config, g)),
        ("passes", Json::Array(passes)),
        ("layers", Json::Array(layers)),
        ("resources", Json::Array(resources)),
        (
            "transient",
            Json::Array(vec![Json::object([
                ("name", Json::str("peel z-buffer")),
                ("format", Json::str(format_name(peel::ZBUFFER_FORMAT))),
                ("width", Json::uint(g.width)),
                ("height", Json::uint(g.height)),
                (
                    "note",
                    Json::str("scratch depth test of every layer, freed after the peel"),
                ),
            ])]),
        ),
        ("gbuffer_bytes", Json::uint(gbuffer_bytes)),
        ("ao_bytes", Json::uint(ao.bytes())),
        ("total_bytes", Json::uint(gbuffer_bytes + ao.bytes())),
        ("bytes_per_pixel_per_layer", per_px_layer),
        ("left_out", Json::Array(left_out)),
    ])
}

/// One raster pass and one coverage count per peeled layer, the empty probe included.
fn peel_passes(g: &LayeredGBuffer) -> Vec<Json> {
    (0..g.coverage_px.len())
        .flat_map(|k| {
            [
                Json::str(format!("peel layer {k} (raster)")),
                Json::str(format!("count layer {k} coverage (compute)")),
            ]
        })
        .collect()
}

/// The plan for `--print-plan`: one line per layer, then the AO passes and what was left out.
pub fn plan_text(setup: &Setup, options: &Options, config: &AoConfig, g: &LayeredGBuffer) -> String {
    use std::fmt::Write as _;
    let used = g.layers_used();
    let total_px = pixels(g);
    let ao = ao_plan(config, g);
    let mut s = String::new();
    let p = projection_info(&setup.camera);
    let _ = writeln!(
        s,
        "plan: {} at {} x {}, {} projection; {} layer(s) requested, {} used",
        setup.scene_name,
        g.width,
        g.height,
        p.kind.name(),
        options.layers,
        used
    );
    for (k, &c) in g.coverage_px.iter().enumerate() {
        let percent = 100.0 * c as f64 / total_px as f64;
        let what = match g.layers.get(k) {
            Some(layer) => {
                let bytes = layer.depth.size_bytes() + layer.normal.as_ref().map_or(0, |n| n.size_bytes());
                let formats = match &layer.normal {
                    Some(n) => format!("{} + {}", format_name(layer.depth.format), format_name(n.format)),
                    None => format_name(layer.depth.format),
                };
                format!("{formats}, {:.2} MiB", bytes as f64 / MIB)
            }
            None => "empty: peeling stops here; freed".to_string(),
        };
        let _ = writeln!(s, "  layer {k}: {c:>9} px covered ({percent:5.1}%)  {what}");
    }
    if used < options.layers && g.coverage_px.len() == used as usize {
        // Cannot happen with the probe recorded, but say so rather than print nothing.
        let _ = writeln!(s, "  (peeling stopped after layer {})", used.saturating_sub(1));
    }
    let _ = writeln!(
        s,
        "  G-buffer memory: {:.2} MiB in {} layer(s)",
        g.bytes() as f64 / MIB,
        used
    );
    for pass in &ao.passes {
        let _ = writeln!(s, "  pass: {pass}");
    }
    for image in &ao.images {
        let _ = writeln!(
            s,
            "  image: {} {} {} x {}, {:.2} MiB",
            image.name,
            format_name(image.format),
            image.width,
            image.height,
            image.bytes() as f64 / MIB
        );
    }
    let _ = writeln!(
        s,
        "  AO memory: {:.2} MiB; total {:.2} MiB",
        ao.bytes() as f64 / MIB,
        (g.bytes() + ao.bytes()) as f64 / MIB
    );
    for what in &ao.left_out {
        let _ = writeln!(s, "  left out: {what}");
    }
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

/// `metrics.json`: the fields of DESIGN §8, and a few more that say how they were obtained.
pub fn metrics_json(
    setup: &Setup,
    options: &Options,
    config: &AoConfig,
    measured: &Measured,
    reference: Option<&ReferenceSummary>,
) -> Json {
    let s = &config.settings;
    let mut fields = vec![
        ("scene", Json::str(&setup.scene_name)),
        ("width", Json::uint(options.width_px)),
        ("height", Json::uint(options.height_px)),
        ("method", Json::str(s.method.name())),
        ("preset", Json::str(s.preset.name())),
        ("layers_requested", Json::uint(options.layers)),
        ("layers_used", Json::uint(measured.layers_used)),
        ("resolution", Json::str(config.resolution.name())),
        ("radius", Json::f32(s.radius)),
        ("radius_source", Json::str(config.radius_source.name())),
        (
            "projection",
            Json::str(projection_info(&setup.camera).kind.name()),
        ),
        ("min_separation", Json::f32(options.min_separation)),
        (
            "coverage_px",
            Json::Array(measured.coverage_px.iter().map(|&c| Json::uint(c)).collect()),
        ),
        ("device", Json::str(&measured.device)),
        (
            "timings_ms",
            Json::object([
                ("gbuffer", Json::Num(measured.gbuffer_ms)),
                ("ao", Json::Num(measured.ao_ms)),
                // The sum of the two medians (they are measured separately, DESIGN §10).
                ("total", Json::Num(measured.gbuffer_ms + measured.ao_ms)),
            ]),
        ),
        ("frames_timed", Json::uint(measured.frames_timed as u64)),
        ("warmup_frames", Json::uint(measured.warmup_frames as u64)),
        (
            "validation_messages",
            measured.validation_messages.map_or(Json::Null, Json::uint),
        ),
    ];
    if let Some(r) = reference {
        fields.push((
            "reference",
            Json::object([
                ("rays_per_pixel", Json::uint(r.rays_per_pixel)),
                ("mean_stderr", Json::f32(r.mean_stderr)),
                ("rays_per_second", Json::Num(r.rays_per_second)),
                ("seconds", Json::Num(r.seconds)),
                ("cache", Json::str(&r.cache)),
            ]),
        ));
        fields.push((
            "error",
            Json::object([
                ("rmse", Json::Num(r.rmse)),
                ("mae", Json::Num(r.mae)),
                ("bias", Json::Num(r.bias)),
                // +inf (an exact match) prints as null.
                ("psnr", Json::Num(r.psnr)),
                ("p95", Json::Num(r.p95)),
                ("edge_rmse", r.edge_rmse.map_or(Json::Null, Json::Num)),
                ("pixels", Json::uint(r.pixels as u64)),
                ("edge_pixels", Json::uint(r.edge_pixels as u64)),
                ("heatmap_scale", Json::f32(r.heatmap_scale)),
                (
                    "noise_floor_warning",
                    r.noise_floor_warning.as_ref().map_or(Json::Null, Json::str),
                ),
            ]),
        ));
    }
    Json::object(fields)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::CameraArgs;
    use layered_ao::ao::{AoMethod, AoSettings};
    use layered_ao::dual::DualSettings;

    fn measured() -> Measured {
        Measured {
            device: "test device".into(),
            gbuffer_ms: 1.5,
            ao_ms: 2.25,
            frames_timed: 20,
            warmup_frames: 3,
            layers_used: 2,
            coverage_px: vec![10, 5, 0],
            validation_messages: Some(0),
        }
    }

    fn keys(j: &Json) -> Vec<&str> {
        match j {
            Json::Object(fields) => fields.iter().map(|(k, _)| k.as_str()).collect(),
            _ => Vec::new(),
        }
    }

    fn field<'a>(j: &'a Json, key: &str) -> Option<&'a Json> {
        match j {
            Json::Object(fields) => fields.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }

    #[test]
    fn metrics_hold_the_design_fields() {
        let setup = crate::setup::load("halo", &CameraArgs::default(), 4.0 / 3.0).unwrap();
        let options = Options::default();
        let config = AoConfig {
            settings: AoSettings::new(AoMethod::Ssao, Preset::Low, 0.8),
            resolution: Resolution::Dual,
            dual: DualSettings::default(),
            radius_source: crate::setup::RadiusSource::Scene,
        };
        let plain = metrics_json(&setup, &options, &config, &measured(), None);
        for key in [
            "scene",
            "width",
            "height",
            "method",
            "preset",
            "layers_requested",
            "layers_used",
            "resolution",
            "radius",
            "device",
            "timings_ms",
            "frames_timed",
            "validation_messages",
        ] {
            assert!(keys(&plain).contains(&key), "{key} missing");
        }
        assert!(field(&plain, "reference").is_none() && field(&plain, "error").is_none());
        let timings = field(&plain, "timings_ms").unwrap();
        assert_eq!(keys(timings), ["gbuffer", "ao", "total"]);
        assert_eq!(field(timings, "total"), Some(&Json::Num(3.75)));
        assert_eq!(field(&plain, "method"), Some(&Json::str("ssao")));
        assert_eq!(field(&plain, "resolution"), Some(&Json::str("dual")));

        let summary = ReferenceSummary {
            rays_per_pixel: 64,
            mean_stderr: 0.01,
            rays_per_second: 1e6,
            seconds: 2.0,
            cache: "hit".into(),
            rmse: 0.05,
            mae: 0.02,
            bias: -0.01,
            psnr: 26.0,
            p95: 0.1,
            edge_rmse: None,
            pixels: 15,
            edge_pixels: 0,
            heatmap_scale: 0.25,
            noise_floor_warning: None,
        };
        let with = metrics_json(&setup, &options, &config, &measured(), Some(&summary));
        let reference = field(&with, "reference").unwrap();
        for key in ["rays_per_pixel", "mean_stderr", "rays_per_second"] {
            assert!(keys(reference).contains(&key), "reference.{key} missing");
        }
        let error = field(&with, "error").unwrap();
        for key in ["rmse", "mae", "bias", "psnr", "p95", "edge_rmse", "heatmap_scale"] {
            assert!(keys(error).contains(&key), "error.{key} missing");
        }
        // An empty edge band is null, not a made-up number.
        assert_eq!(field(error, "edge_rmse"), Some(&Json::Null));
    }

    #[test]
    fn stale_files_go_and_missing_ones_are_fine() {
        let dir = std::env::temp_dir().join(format!("render-stale-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("error.png"), b"old").unwrap();
        std::fs::write(dir.join("keep.txt"), b"mine").unwrap();
        remove_stale_files(&dir, &REFERENCE_FILES).unwrap();
        assert!(!dir.join("error.png").exists());
        assert!(dir.join("keep.txt").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
