//! The frame plan (DESIGN.md §6): what a frame will record and allocate, derived from the
//! settings and what the scene showed last frame, before anything is allocated — and what is
//! left out, with the reason.
//!
//! The passes allocate exactly the images listed here (`tests/plan.rs` checks the bytes against
//! the allocator), so the plan is also the memory report of the benchmark and `render`.

use crate::ao::tile_classify::{
    tile_buffer_bytes, tile_grid, TileLists, AUTO_MIN_TILES, DISPATCH_BUFFER_BYTES,
};
use crate::ao::{AoMethod, AoParams, AoSettings};
use crate::dual::{half_size, Combine, DualSettings};
use crate::json::Json;
use crate::peel::{PeelSettings, DEPTH_FORMAT, MAX_LAYERS, NORMAL_FORMAT, ZBUFFER_FORMAT};
use crate::temporal::TemporalSettings;
use crate::vk::ash::vk;
use crate::vk::texel_bytes;
use std::fmt;

/// Full resolution, or dual (half resolution for the large radius).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Resolution {
    Full,
    Dual(DualSettings),
}

/// What a frame is asked to do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameRequest {
    pub width: u32,
    pub height: u32,
    pub peel: PeelSettings,
    pub ao: AoSettings,
    pub resolution: Resolution,
    pub temporal: Option<TemporalSettings>,
}

/// What the previous frame measured; `Default` (nothing known) plans for the full request.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneFacts {
    /// Layers that had coverage last frame.
    pub layers_present: Option<u32>,
}

/// One image the frame will hold.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedImage {
    pub name: String,
    pub format: vk::Format,
    pub width: u32,
    pub height: u32,
    pub layers: u32,
    /// Texel bytes x extent (what the allocator hands out on lavapipe; drivers may pad).
    pub bytes: u64,
    /// The pass that writes it.
    pub written_by: &'static str,
    /// Freed before the frame ends (scratch), or kept (the frame's results and history).
    pub scratch: bool,
}

/// One buffer the frame will hold (the tile lists; parameter blocks of a few dozen bytes are not
/// listed).
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedBuffer {
    pub name: String,
    pub bytes: u64,
    /// The pass that writes it.
    pub written_by: &'static str,
    /// Freed before the frame ends, or kept.
    pub scratch: bool,
}

/// One pass, in recording order.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedPass {
    pub name: &'static str,
    pub shader: &'static str,
    /// Pixels it dispatches over (width, height); for peeling, per layer.
    pub extent: (u32, u32),
    /// How many times it is recorded this frame (peel: once per planned layer).
    pub repeats: u32,
}

/// Something a full-featured frame would have that this one does not.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LeftOut {
    pub what: String,
    pub why: String,
}

#[derive(Clone, Debug, PartialEq)]
pub struct FramePlan {
    pub request: FrameRequest,
    /// Layers the peel will allocate at most (the scene's layers plus one probe).
    pub layers_planned: u32,
    pub passes: Vec<PlannedPass>,
    pub images: Vec<PlannedImage>,
    pub buffers: Vec<PlannedBuffer>,
    pub left_out: Vec<LeftOut>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlanError(pub String);

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "frame plan: {}", self.0)
    }
}

impl std::error::Error for PlanError {}

impl FramePlan {
    pub fn new(request: &FrameRequest, facts: &SceneFacts) -> Result<Self, PlanError> {
        let r = request;
        if r.width == 0 || r.height == 0 {
            return Err(PlanError(format!("size {}x{}", r.width, r.height)));
        }
        if !(1..=MAX_LAYERS).contains(&r.peel.max_layers) {
            return Err(PlanError(format!(
                "max_layers {} outside 1..={MAX_LAYERS}",
                r.peel.max_layers
            )));
        }
        r.ao.validate().map_err(|e| PlanError(e.to_string()))?;
        let normals = r.ao.method.uses_normals();
        if normals && !r.peel.normals {
            return Err(PlanError(format!(
                "{} needs normals but the peel writes none",
                r.ao.method.name()
            )));
        }
        let mut plan = FramePlan {
            request: *r,
            layers_planned: r.peel.max_layers,
            passes: Vec::new(),
            images: Vec::new(),
            buffers: Vec::new(),
            left_out: Vec::new(),
        };
        // Only the layers the scene had last frame, plus one probe that tells when it grows.
        if let Some(present) = facts.layers_present {
            let planned = (present + 1).min(r.peel.max_layers).max(1);
            if planned < r.peel.max_layers {
                plan.left_out.push(LeftOut {
                    what: format!("layers {planned}..{}", r.peel.max_layers - 1),
                    why: format!(
                        "the scene had {present} layer(s) last frame; one probe layer is kept to notice growth"
                    ),
                });
            }
            plan.layers_planned = planned;
            if present == 0 {
                // The AO pass clears a frame without layers to 1 instead of dispatching a kernel
                // (`AoPass::run_layers`); the kernel passes below stay listed because the probe
                // may find a surface this frame.
                plan.left_out.push(LeftOut {
                    what: "AO kernels (unless the probe layer finds a surface)".into(),
                    why: "the scene was all sky last frame: the AO image is cleared to 1".into(),
                });
            }
        }
        let (w, h) = (r.width, r.height);
        let k = plan.layers_planned;
        plan.pass("peel", "peel.vert/peel.frag + peel_count.comp", (w, h), k);
        plan.image("peel z-buffer", ZBUFFER_FORMAT, w, h, "peel", true);
        // With last frame's count known, the last planned layer is the probe: freed again when
        // it comes back empty (the usual case), kept when the scene grew into it.
        let probe = facts.layers_present.is_some_and(|present| present < k);
        for layer in 0..k {
            let is_probe = probe && layer == k - 1;
            let label = if is_probe { " (probe)" } else { "" };
            plan.image(
                &format!("depth layer {layer}{label}"),
                DEPTH_FORMAT,
                w,
                h,
                "peel",
                is_probe,
            );
            if r.peel.normals {
                plan.image(
                    &format!("normal layer {layer}{label}"),
                    NORMAL_FORMAT,
                    w,
                    h,
                    "peel",
                    is_probe,
                );
            }
        }
        if !r.peel.normals {
            plan.left_out.push(LeftOut {
                what: "normal buffers".into(),
                why: format!("{} reads no normals", r.ao.method.name()),
            });
        }
        let ao_shader = match r.ao.method {
            AoMethod::Ssao => "ssao.comp",
            AoMethod::SsaoNormal => "ssao_normal.comp",
            AoMethod::Hbao => "hbao.comp",
            AoMethod::Gtao => "gtao.comp",
        };
        // Layers the AO kernels will read: last frame's (the probe rarely finds one), or all
        // requested when nothing is known.
        let ao_layers = facts.layers_present.map_or(k, |present| present.min(k));
        match r.resolution {
            Resolution::Full => {
                let tiled = plan.tiles("", w, h, ao_layers, false);
                plan.pass("ao", ao_shader, (w, h), 1 + tiled as u32);
                plan.image("ao", vk::Format::R32_SFLOAT, w, h, "ao", false);
                plan.left_out.push(LeftOut {
                    what: "half-resolution targets".into(),
                    why: "dual resolution is off".into(),
                });
            }
            Resolution::Dual(d) => {
                let (hw, hh) = (half_size(w), half_size(h));
                plan.pass("downsample", "downsample.comp", (hw, hh), k);
                for layer in 0..k {
                    plan.image(
                        &format!("half depth layer {layer}"),
                        DEPTH_FORMAT,
                        hw,
                        hh,
                        "downsample",
                        true,
                    );
                    if r.peel.normals {
                        plan.image(
                            &format!("half normal layer {layer}"),
                            NORMAL_FORMAT,
                            hw,
                            hh,
                            "downsample",
                            true,
                        );
                    }
                }
                if !r.peel.normals {
                    plan.image(
                        "half normal placeholder",
                        NORMAL_FORMAT,
                        hw,
                        hh,
                        "downsample",
                        true,
                    );
                }
                // DualPass runs each AO term as a whole run of its own (`AoPass::run_layers`),
                // whose tile lists are freed with it.
                let tiled = plan.tiles(" (half resolution)", hw, hh, ao_layers, true);
                plan.pass(
                    "ao (large radius, half resolution)",
                    ao_shader,
                    (hw, hh),
                    1 + tiled as u32,
                );
                plan.image("half ao", vk::Format::R32_SFLOAT, hw, hh, "ao", true);
                let small_layers = ao_layers.min(d.small_layers.max(1));
                let tiled = plan.tiles(" (full resolution)", w, h, small_layers, true);
                plan.pass(
                    "ao (small radius, full resolution)",
                    ao_shader,
                    (w, h),
                    1 + tiled as u32,
                );
                plan.image("small-radius ao", vk::Format::R32_SFLOAT, w, h, "ao", true);
                plan.pass("upsample", "upsample.comp", (w, h), 1);
                plan.image("ao", vk::Format::R32_SFLOAT, w, h, "upsample", false);
            }
        }
        match r.ao.blur {
            Some(_) => {
                plan.pass("blur", "blur.comp", (w, h), 2);
                plan.image("blur scratch", vk::Format::R32_SFLOAT, w, h, "blur", true);
            }
            None => plan.left_out.push(LeftOut {
                what: "blur targets".into(),
                why: "the blur is off".into(),
            }),
        }
        match r.temporal {
            Some(_) => {
                plan.pass("temporal", "temporal.comp", (w, h), 1);
                plan.image("temporal ao", vk::Format::R32_SFLOAT, w, h, "temporal", false);
                plan.image("history ao", vk::Format::R32_SFLOAT, w, h, "temporal", false);
                plan.image("history depth", DEPTH_FORMAT, w, h, "temporal", false);
                if r.peel.normals {
                    plan.image("history normal", NORMAL_FORMAT, w, h, "temporal", false);
                }
            }
            None => plan.left_out.push(LeftOut {
                what: "history".into(),
                why: "temporal filtering is off".into(),
            }),
        }
        plan.left_out.push(LeftOut {
            what: "AO work on sky pixels".into(),
            why: "every kernel writes 1 and returns where layer 0 is empty".into(),
        });
        Ok(plan)
    }

    /// Plans the tile classification and its buffers for an AO kernel over `w` x `h` that
    /// reads `layers` layers (src/ao/tile_classify.rs; `AoTargets::for_settings` follows the same rule).
    /// Returns whether the kernel runs over tile lists (then it is recorded once per list).
    fn tiles(&mut self, label: &str, w: u32, h: u32, layers: u32, scratch: bool) -> bool {
        let rule = self.request.ao.tiles;
        if rule == TileLists::Off {
            return false;
        }
        if layers < 2 {
            self.left_out.push(LeftOut {
                what: format!("tile lists{label}"),
                why: format!("the kernel reads {layers} layer(s): no deeper-layer work to leave out"),
            });
            return false;
        }
        if !rule.used(w, h, layers) {
            let (tx, ty) = tile_grid(w, h);
            self.left_out.push(LeftOut {
                what: format!("tile lists{label}"),
                why: format!(
                    "{} tiles, below the {AUTO_MIN_TILES} from which they save more than their fixed cost",
                    tx * ty
                ),
            });
            return false;
        }
        self.pass("tile classify", "tile_classify.comp", tile_grid(w, h), 2);
        let buffer = |name: String, bytes| PlannedBuffer {
            name,
            bytes,
            written_by: "tile classify",
            scratch,
        };
        self.buffers
            .push(buffer(format!("ao tile lists{label}"), tile_buffer_bytes(w, h)));
        self.buffers
            .push(buffer(format!("ao tile dispatch{label}"), DISPATCH_BUFFER_BYTES));
        self.buffers.push(buffer(
            format!("ao params (single-layer tiles){label}"),
            AoParams::SIZE_BYTES as u64,
        ));
        self.left_out.push(LeftOut {
            what: format!("deeper-layer AO work outside the multi-layer tiles{label}"),
            why: "8x8 tiles whose kernel reach holds no second layer read layer 0 only (tile lists, indirect dispatch)"
                .into(),
        });
        self.left_out.push(LeftOut {
            what: format!("AO work on sky-only tiles{label}"),
            why: "8x8 tiles without a surface are in no tile list; the classification writes their AO of 1"
                .into(),
        });
        true
    }

    fn pass(&mut self, name: &'static str, shader: &'static str, extent: (u32, u32), repeats: u32) {
        self.passes.push(PlannedPass {
            name,
            shader,
            extent,
            repeats,
        });
    }

    fn image(
        &mut self,
        name: &str,
        format: vk::Format,
        w: u32,
        h: u32,
        written_by: &'static str,
        scratch: bool,
    ) {
        let bytes = texel_bytes(format).unwrap_or(4) as u64 * w as u64 * h as u64;
        self.images.push(PlannedImage {
            name: name.to_string(),
            format,
            width: w,
            height: h,
            layers: 1,
            bytes,
            written_by,
            scratch,
        });
    }

    /// Bytes of every image and buffer the frame holds at its peak (scratch included).
    pub fn total_bytes(&self) -> u64 {
        self.images.iter().map(|i| i.bytes).sum::<u64>() + self.buffers.iter().map(|b| b.bytes).sum::<u64>()
    }

    /// Bytes of the tile-list buffers (zero when the kernels run over the whole image).
    pub fn tile_bytes(&self) -> u64 {
        self.buffers
            .iter()
            .filter(|b| b.written_by == "tile classify")
            .map(|b| b.bytes)
            .sum()
    }

    /// Bytes of the G-buffer layers kept after the peel (depth and normal of every planned
    /// layer but the probe).
    pub fn gbuffer_bytes(&self) -> u64 {
        self.images
            .iter()
            .filter(|i| i.written_by == "peel" && !i.scratch)
            .map(|i| i.bytes)
            .sum()
    }

    /// Layers kept after the peel: the planned ones without the probe.
    pub fn layers_kept(&self) -> u32 {
        self.images
            .iter()
            .filter(|i| i.written_by == "peel" && !i.scratch && i.name.starts_with("depth"))
            .count() as u32
    }

    /// G-buffer bytes per pixel per kept layer.
    pub fn bytes_per_pixel_per_layer(&self) -> f64 {
        self.gbuffer_bytes() as f64
            / (self.request.width as f64 * self.request.height as f64 * self.layers_kept().max(1) as f64)
    }

    /// The plan as JSON, for `plan.json`: the request it was derived from, the passes, the
    /// images (format by its Vulkan name, extent, bytes, whether scratch), what was left out
    /// and why, and the totals. Fields keep the order of the [`fmt::Display`] text.
    pub fn to_json(&self) -> Json {
        let passes = self
            .passes
            .iter()
            .map(|p| {
                Json::object([
                    ("name", Json::str(p.name)),
                    ("shader", Json::str(p.shader)),
                    ("width", Json::uint(p.extent.0)),
                    ("height", Json::uint(p.extent.1)),
                    ("repeats", Json::uint(p.repeats)),
                ])
            })
            .collect();
        let images = self
            .images
            .iter()
            .map(|i| {
                Json::object([
                    ("name", Json::str(&i.name)),
                    ("format", Json::str(format_name(i.format))),
                    ("width", Json::uint(i.width)),
                    ("height", Json::uint(i.height)),
                    ("layers", Json::uint(i.layers)),
                    ("bytes", Json::uint(i.bytes)),
                    ("written_by", Json::str(i.written_by)),
                    ("scratch", Json::Bool(i.scratch)),
                ])
            })
            .collect();
        let buffers = self
            .buffers
            .iter()
            .map(|b| {
                Json::object([
                    ("name", Json::str(&b.name)),
                    ("bytes", Json::uint(b.bytes)),
                    ("written_by", Json::str(b.written_by)),
                    ("scratch", Json::Bool(b.scratch)),
                ])
            })
            .collect();
        let left_out = self
            .left_out
            .iter()
            .map(|l| Json::object([("what", Json::str(&l.what)), ("why", Json::str(&l.why))]))
            .collect();
        Json::object([
            ("request", request_json(&self.request)),
            ("layers_planned", Json::uint(self.layers_planned)),
            ("layers_kept", Json::uint(self.layers_kept())),
            ("passes", Json::Array(passes)),
            ("images", Json::Array(images)),
            ("buffers", Json::Array(buffers)),
            ("left_out", Json::Array(left_out)),
            ("total_bytes", Json::uint(self.total_bytes())),
            ("gbuffer_bytes", Json::uint(self.gbuffer_bytes())),
            (
                "bytes_per_pixel_per_layer",
                Json::Num(self.bytes_per_pixel_per_layer()),
            ),
        ])
    }
}

/// A format by its Vulkan name without the `VK_FORMAT_` prefix (`R32_SFLOAT`), as ash prints it.
fn format_name(format: vk::Format) -> String {
    format!("{format:?}")
}

fn combine_name(c: Combine) -> &'static str {
    match c {
        Combine::Min => "min",
        Combine::Product => "product",
    }
}

/// Everything of a [`FrameRequest`] that changes what the frame computes.
fn request_json(r: &FrameRequest) -> Json {
    let a = &r.ao;
    let resolution = match r.resolution {
        Resolution::Full => Json::object([("mode", Json::str("full"))]),
        Resolution::Dual(d) => Json::object([
            ("mode", Json::str("dual")),
            ("half_width", Json::uint(half_size(r.width))),
            ("half_height", Json::uint(half_size(r.height))),
            ("small_radius", Json::f32(a.radius * d.small_radius_fraction)),
            // DualPass runs the small-radius term at the method's low preset.
            ("small_preset", Json::str(crate::ao::Preset::Low.name())),
            ("small_layers", Json::uint(d.small_layers)),
            ("combine", Json::str(combine_name(d.combine))),
            ("depth_tolerance", Json::f32(d.depth_tolerance)),
            ("normal_power", Json::f32(d.normal_power)),
        ]),
    };
    let blur = a.blur.map_or(Json::Null, |b| {
        Json::object([
            ("radius_px", Json::uint(b.radius_px)),
            ("sharpness", Json::f32(b.sharpness)),
        ])
    });
    let temporal = r.temporal.map_or(Json::Null, |t| {
        Json::object([
            ("history_weight", Json::f32(t.history_weight)),
            ("depth_tolerance", Json::f32(t.depth_tolerance)),
            ("normal_min_cos", Json::f32(t.normal_min_cos)),
        ])
    });
    Json::object([
        ("width", Json::uint(r.width)),
        ("height", Json::uint(r.height)),
        (
            "peel",
            Json::object([
                ("max_layers", Json::uint(r.peel.max_layers)),
                ("min_separation", Json::f32(r.peel.min_separation)),
                ("normals", Json::Bool(r.peel.normals)),
            ]),
        ),
        (
            "ao",
            Json::object([
                ("method", Json::str(a.method.name())),
                ("preset", Json::str(a.preset.name())),
                ("radius", Json::f32(a.radius)),
                ("directions", Json::uint(a.directions)),
                ("steps", Json::uint(a.steps)),
                ("bias", Json::f32(a.bias)),
                ("intensity", Json::f32(a.intensity)),
                // +inf (no peeled exit means infinitely thick) prints as null.
                ("thickness", Json::f32(a.thickness)),
                ("radius_px_max", Json::f32(a.radius_px_max)),
                ("frame_index", Json::uint(a.frame_index)),
                ("blur", blur),
                ("tiles", Json::str(a.tiles.name())),
            ]),
        ),
        ("resolution", resolution),
        ("temporal", temporal),
    ])
}

impl fmt::Display for FramePlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = &self.request;
        writeln!(
            f,
            "frame plan: {}x{}, {} {}, {} of {} layer(s) planned",
            r.width,
            r.height,
            r.ao.method.name(),
            r.ao.preset.name(),
            self.layers_planned,
            r.peel.max_layers
        )?;
        writeln!(f, "passes:")?;
        for p in &self.passes {
            let times = if p.repeats > 1 {
                format!(" x{}", p.repeats)
            } else {
                String::new()
            };
            writeln!(
                f,
                "  {:<38} {:<40} {}x{}{times}",
                p.name, p.shader, p.extent.0, p.extent.1
            )?;
        }
        writeln!(f, "images:")?;
        for i in &self.images {
            writeln!(
                f,
                "  {:<28} {:<20} {:>5}x{:<5} {:>10} bytes{}",
                i.name,
                format!("{:?}", i.format),
                i.width,
                i.height,
                i.bytes,
                if i.scratch { "  (scratch)" } else { "" }
            )?;
        }
        if !self.buffers.is_empty() {
            writeln!(f, "buffers:")?;
        }
        for b in &self.buffers {
            writeln!(
                f,
                "  {:<48} {:>10} bytes{}",
                b.name,
                b.bytes,
                if b.scratch { "  (scratch)" } else { "" }
            )?;
        }
        writeln!(
            f,
            "total {} bytes; G-buffer {:.1} bytes per pixel per layer",
            self.total_bytes(),
            self.bytes_per_pixel_per_layer()
        )?;
        writeln!(f, "left out:")?;
        for l in &self.left_out {
            writeln!(f, "  {}: {}", l.what, l.why)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ao::Preset;

    fn request(method: AoMethod, layers: u32, resolution: Resolution) -> FrameRequest {
        FrameRequest {
            width: 160,
            height: 120,
            peel: PeelSettings {
                max_layers: layers,
                min_separation: 0.0,
                normals: method.uses_normals(),
            },
            ao: AoSettings::new(method, Preset::High, 0.5),
            resolution,
            temporal: None,
        }
    }

    #[test]
    fn crytek_ssao_plans_no_normals_and_full_resolution_no_half_targets() {
        let plan = FramePlan::new(
            &request(AoMethod::Ssao, 4, Resolution::Full),
            &SceneFacts::default(),
        )
        .expect("plan");
        assert!(plan.images.iter().all(|i| !i.name.contains("normal")));
        assert!(plan.images.iter().all(|i| !i.name.contains("half")));
        assert!(plan.left_out.iter().any(|l| l.what == "normal buffers"));
        assert!(plan.left_out.iter().any(|l| l.what == "history"));
        // 4 bytes of depth per pixel per layer without normals, 8 with.
        assert_eq!(plan.bytes_per_pixel_per_layer(), 4.0);
        let gtao = FramePlan::new(
            &request(AoMethod::Gtao, 4, Resolution::Full),
            &SceneFacts::default(),
        )
        .expect("plan");
        assert_eq!(gtao.bytes_per_pixel_per_layer(), 8.0);
    }

    #[test]
    fn measured_layers_plus_one_probe_are_planned() {
        let facts = SceneFacts {
            layers_present: Some(1),
        };
        let plan = FramePlan::new(&request(AoMethod::Hbao, 8, Resolution::Full), &facts).expect("plan");
        assert_eq!(plan.layers_planned, 2);
        assert_eq!(
            plan.images
                .iter()
                .filter(|i| i.name.starts_with("depth layer"))
                .count(),
            2
        );
        assert_eq!(plan.layers_kept(), 1, "the second is the probe");
        assert!(plan.left_out.iter().any(|l| l.what == "layers 2..7"));
        // Growth: the probe found a layer, so next frame plans one more.
        let grown = FramePlan::new(
            &request(AoMethod::Hbao, 8, Resolution::Full),
            &SceneFacts {
                layers_present: Some(2),
            },
        )
        .expect("plan");
        assert_eq!(grown.layers_planned, 3);
    }

    #[test]
    fn dual_plans_half_resolution_targets_rounded_up() {
        let mut r = request(AoMethod::Gtao, 2, Resolution::Dual(DualSettings::default()));
        (r.width, r.height) = (641, 479);
        let plan = FramePlan::new(&r, &SceneFacts::default()).expect("plan");
        let half = plan
            .images
            .iter()
            .find(|i| i.name == "half depth layer 1")
            .expect("half depth");
        assert_eq!((half.width, half.height), (321, 240));
        assert!(!plan.left_out.iter().any(|l| l.what == "half-resolution targets"));
    }

    /// The value under `key` of a JSON object.
    fn field<'a>(j: &'a Json, key: &str) -> Option<&'a Json> {
        match j {
            Json::Object(fields) => fields.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }

    fn items(j: Option<&Json>) -> &[Json] {
        match j {
            Some(Json::Array(items)) => items,
            _ => &[],
        }
    }

    #[test]
    fn json_lists_every_image_and_every_left_out_item() {
        let mut r = request(AoMethod::Ssao, 4, Resolution::Dual(DualSettings::default()));
        r.temporal = Some(TemporalSettings::default());
        let plan = FramePlan::new(
            &r,
            &SceneFacts {
                layers_present: Some(2),
            },
        )
        .expect("plan");
        let j = plan.to_json();
        let images = items(field(&j, "images"));
        assert_eq!(images.len(), plan.images.len());
        for (json, image) in images.iter().zip(&plan.images) {
            assert_eq!(field(json, "name"), Some(&Json::str(&image.name)));
            assert_eq!(field(json, "bytes"), Some(&Json::uint(image.bytes)));
            assert_eq!(field(json, "scratch"), Some(&Json::Bool(image.scratch)));
        }
        let placeholder = images
            .iter()
            .find(|i| field(i, "name") == Some(&Json::str("half normal placeholder")))
            .expect("the dual placeholder is listed");
        assert_eq!(field(placeholder, "format"), Some(&Json::str("R16G16_SFLOAT")));
        assert!(images
            .iter()
            .any(|i| field(i, "name") == Some(&Json::str("history ao"))));
        let left_out = items(field(&j, "left_out"));
        assert_eq!(left_out.len(), plan.left_out.len());
        for (json, l) in left_out.iter().zip(&plan.left_out) {
            assert_eq!(field(json, "what"), Some(&Json::str(&l.what)));
            assert_eq!(field(json, "why"), Some(&Json::str(&l.why)));
        }
        assert!(left_out
            .iter()
            .any(|l| field(l, "what") == Some(&Json::str("normal buffers"))));
        assert_eq!(field(&j, "total_bytes"), Some(&Json::uint(plan.total_bytes())));
        assert_eq!(
            field(&j, "gbuffer_bytes"),
            Some(&Json::uint(plan.gbuffer_bytes()))
        );
        assert_eq!(field(&j, "layers_planned"), Some(&Json::uint(3u32)));
        assert_eq!(items(field(&j, "passes")).len(), plan.passes.len());
        let asked = field(&j, "request").expect("request");
        let resolution = field(asked, "resolution").expect("resolution");
        assert_eq!(field(resolution, "mode"), Some(&Json::str("dual")));
        assert!(field(asked, "temporal").is_some_and(|t| *t != Json::Null));
        // Without temporal filtering the request says so, and the history is left out.
        let plain = FramePlan::new(
            &request(AoMethod::Gtao, 4, Resolution::Full),
            &SceneFacts::default(),
        )
        .expect("plan")
        .to_json();
        assert_eq!(
            field(field(&plain, "request").expect("request"), "temporal"),
            Some(&Json::Null)
        );
        assert!(items(field(&plain, "left_out"))
            .iter()
            .any(|l| field(l, "what") == Some(&Json::str("history"))));
    }

    #[test]
    fn a_sky_frame_plans_one_probe_and_says_the_kernels_may_not_run() {
        let plan = FramePlan::new(
            &request(AoMethod::Gtao, 4, Resolution::Full),
            &SceneFacts {
                layers_present: Some(0),
            },
        )
        .expect("plan");
        assert_eq!((plan.layers_planned, plan.layers_kept()), (1, 0));
        assert_eq!(plan.gbuffer_bytes(), 0);
        assert!(plan.left_out.iter().any(|l| l.what.starts_with("AO kernels")));
    }

    #[test]
    fn bad_requests_are_errors() {
        let mut r = request(AoMethod::Gtao, 2, Resolution::Full);
        r.peel.normals = false;
        assert!(FramePlan::new(&r, &SceneFacts::default()).is_err());
        let mut r = request(AoMethod::Gtao, 0, Resolution::Full);
        assert!(FramePlan::new(&r, &SceneFacts::default()).is_err());
        r.peel.max_layers = 2;
        r.width = 0;
        assert!(FramePlan::new(&r, &SceneFacts::default()).is_err());
    }
}
