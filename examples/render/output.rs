//! What the example writes: the depth layers (EXR + PNG preview), the layer-0 normal preview,
//! `plan.json`, `metrics.json`, the printed plan, and the optional glTF export.

use crate::cli::Options;
use crate::error::RenderError;
use crate::json::Json;
use crate::setup::{projection_info, Setup};
use crate::Measured;
use layered_ao::image_io::{is_empty_depth, write_exr_gray_f32, write_png_depth_preview, write_png_rgba8};
use layered_ao::peel::{self, LayeredGBuffer};
use layered_ao::scene::{gltf_io, FlatMesh};
use layered_ao::vk::Gpu;
use std::path::Path;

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

/// Writes `depth_layer{k}.exr` and `.png` for every layer used and `normal_layer0.png`, and
/// removes `depth_layer{k}` files left by an earlier, deeper run into the same directory (a
/// stale layer file would misstate how many layers this run peeled).
pub fn write_layers(gpu: &Gpu, gbuffer: &LayeredGBuffer, dir: &Path) -> Result<Written, RenderError> {
    let (w, h) = (gbuffer.width, gbuffer.height);
    let mut files_written = 0;
    for k in 0..gbuffer.layers_used() {
        let layer = gbuffer.read_layer(gpu, k)?;
        // The EXR keeps the sentinel: +inf for an empty texel, exactly as the G-buffer holds it.
        write_exr_gray_f32(&dir.join(format!("depth_layer{k}.exr")), w, h, &layer.depth)?;
        write_png_depth_preview(&dir.join(format!("depth_layer{k}.png")), w, h, &layer.depth)?;
        files_written += 2;
        if k == 0 {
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
            write_png_rgba8(&dir.join("normal_layer0.png"), w, h, &rgba)?;
            files_written += 1;
        }
    }
    remove_stale_layers(dir, gbuffer.layers_used())?;
    Ok(Written { files_written })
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

fn format_name(format: layered_ao::vk::ash::vk::Format) -> String {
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

/// The frame plan as it was executed: layers requested and peeled, each layer's coverage, the
/// resources the G-buffer holds, and what was left out.
pub fn plan_json(setup: &Setup, options: &Options, g: &LayeredGBuffer) -> Json {
    let used = g.layers_used();
    let total_px = pixels(g);
    let probe_peeled = g.coverage_px.len() > used as usize;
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
    let mut left_out = Vec::new();
    if used < options.layers {
        left_out.push(Json::str(format!(
            "layers {used}..{}: layer {used} covers no pixel (the scene has no more surfaces)",
            options.layers - 1
        )));
    }
    if g.layers.iter().all(|l| l.normal.is_none()) {
        left_out.push(Json::str("normal buffers: not needed"));
    }
    let bytes = g.bytes();
    let per_px_layer = if used > 0 {
        Json::Num(bytes as f64 / (total_px as f64 * f64::from(used)))
    } else {
        Json::Null
    };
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
                ("empty_probe_peeled", Json::Bool(probe_peeled)),
            ]),
        ),
        ("passes", Json::Array(passes(g))),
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
        ("total_bytes", Json::uint(bytes)),
        ("bytes_per_pixel_per_layer", per_px_layer),
        ("left_out", Json::Array(left_out)),
    ])
}

/// One raster pass and one coverage count per peeled layer, the empty probe included.
fn passes(g: &LayeredGBuffer) -> Vec<Json> {
    (0..g.coverage_px.len())
        .flat_map(|k| {
            [
                Json::str(format!("peel layer {k} (raster)")),
                Json::str(format!("count layer {k} coverage (compute)")),
            ]
        })
        .collect()
}

/// The plan for `--print-plan`, one line per layer.
pub fn plan_text(setup: &Setup, options: &Options, g: &LayeredGBuffer) -> String {
    use std::fmt::Write as _;
    let used = g.layers_used();
    let total_px = pixels(g);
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
                format!("{formats}, {:.2} MiB", bytes as f64 / (1024.0 * 1024.0))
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
        g.bytes() as f64 / (1024.0 * 1024.0),
        used
    );
    s
}

/// `metrics.json`: the DESIGN §8 fields that exist at this stage.
pub fn metrics_json(
    setup: &Setup,
    options: &Options,
    layers_used: u32,
    coverage_px: &[u64],
    measured: &Measured,
    validation_messages: Option<u64>,
) -> Json {
    Json::object([
        ("scene", Json::str(&setup.scene_name)),
        ("width", Json::uint(options.width_px)),
        ("height", Json::uint(options.height_px)),
        (
            "projection",
            Json::str(projection_info(&setup.camera).kind.name()),
        ),
        ("layers_requested", Json::uint(options.layers)),
        ("layers_used", Json::uint(layers_used)),
        ("min_separation", Json::f32(options.min_separation)),
        (
            "coverage_px",
            Json::Array(coverage_px.iter().map(|&c| Json::uint(c)).collect()),
        ),
        ("device", Json::str(&measured.device)),
        (
            "timings_ms",
            Json::object([
                ("gbuffer", Json::Num(measured.gbuffer_ms)),
                // No AO pass exists yet: the frame is the G-buffer.
                ("total", Json::Num(measured.gbuffer_ms)),
            ]),
        ),
        ("frames_timed", Json::uint(measured.frames_timed as u64)),
        (
            "validation_messages",
            validation_messages.map_or(Json::Null, Json::uint),
        ),
    ])
}
