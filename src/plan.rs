//! The frame plan: what a frame of an [`AoPipeline`] records and holds, and what it leaves
//! out, with the reason — read off the same declarations the pipeline allocates and executes,
//! so it is what runs ([`AoPipeline::plan`], [`AoPipeline::plan_for`]).
//!
//! [`AoPipeline`]: crate::pipeline::AoPipeline
//! [`AoPipeline::plan`]: crate::pipeline::AoPipeline::plan
//! [`AoPipeline::plan_for`]: crate::pipeline::AoPipeline::plan_for

use crate::json::Json;
use crate::pipeline::graph::FrameGraph;
use crate::pipeline::{InputDesc, Lifetime, OutputDesc, PipelineDesc, Resolution};
use crate::vk::ash::vk;
use std::fmt;

pub use crate::pipeline::LeftOut;

/// One image the frame holds.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct PlannedImage {
    pub name: String,
    #[cfg_attr(feature = "serde", serde(serialize_with = "crate::vk::names::format"))]
    pub format: vk::Format,
    pub width: u32,
    pub height: u32,
    pub layers: u32,
    /// Texel bytes x extent (what the allocator hands out on lavapipe; drivers may pad).
    pub bytes: u64,
    /// The pass that writes it.
    pub written_by: &'static str,
    pub lifetime: Lifetime,
}

/// One buffer the frame holds.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct PlannedBuffer {
    pub name: String,
    pub bytes: u64,
    pub written_by: &'static str,
    pub lifetime: Lifetime,
}

/// One pass, in recording order.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedPass {
    pub name: &'static str,
    pub shader: &'static str,
    /// Invocations it dispatches over (width, height); for peeling, per layer.
    pub extent: (u32, u32),
    /// How many dispatches or draw passes it records this frame.
    pub repeats: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct FramePlan {
    /// The description the plan was made from.
    pub desc: PipelineDesc,
    /// G-buffer layers the frame records (peel: the scene's layers plus one probe, or every
    /// layer allowed before anything is known).
    pub layers_planned: u32,
    pub passes: Vec<PlannedPass>,
    pub images: Vec<PlannedImage>,
    pub buffers: Vec<PlannedBuffer>,
    pub left_out: Vec<LeftOut>,
}

impl FramePlan {
    pub(crate) fn from_graph(desc: &PipelineDesc, graph: &FrameGraph) -> Self {
        let mut passes = Vec::new();
        for p in &graph.passes {
            for (name, shader, extent, repeats) in &p.also {
                // The tile classification runs before its kernel, the blur after it.
                if *name == "tile classify" {
                    passes.push(PlannedPass {
                        name,
                        shader,
                        extent: *extent,
                        repeats: *repeats,
                    });
                }
            }
            passes.push(PlannedPass {
                name: p.name,
                shader: p.shaders,
                extent: p.extent,
                repeats: p.repeats,
            });
            for (name, shader, extent, repeats) in &p.also {
                if *name != "tile classify" {
                    passes.push(PlannedPass {
                        name,
                        shader,
                        extent: *extent,
                        repeats: *repeats,
                    });
                }
            }
        }
        let decls = &graph.decls;
        FramePlan {
            desc: *desc,
            layers_planned: graph.layers,
            passes,
            images: decls
                .images
                .iter()
                .map(|d| PlannedImage {
                    name: d.name.clone(),
                    format: d.desc.format,
                    width: d.desc.width,
                    height: d.desc.height,
                    layers: d.desc.layers,
                    bytes: d.bytes(),
                    written_by: d.written_by,
                    lifetime: d.lifetime,
                })
                .collect(),
            buffers: decls
                .buffers
                .iter()
                .map(|b| PlannedBuffer {
                    name: b.name.clone(),
                    bytes: b.size_bytes,
                    written_by: b.written_by,
                    lifetime: b.lifetime,
                })
                .collect(),
            left_out: graph.left_out.clone(),
        }
    }

    /// Bytes of every image and buffer the frame holds.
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

    /// Bytes of the G-buffer's layers (depth and normal of every recorded layer).
    pub fn gbuffer_bytes(&self) -> u64 {
        self.images
            .iter()
            .filter(|i| i.name.starts_with("depth layer") || i.name.starts_with("normal layer"))
            .map(|i| i.bytes)
            .sum()
    }

    /// G-buffer bytes per pixel per layer.
    pub fn bytes_per_pixel_per_layer(&self) -> f64 {
        let pixels = self.desc.width as f64 * self.desc.height as f64;
        self.gbuffer_bytes() as f64 / (pixels * self.layers_planned.max(1) as f64)
    }

    /// The plan as JSON, for `plan.json`: the description it was made from, the passes, the
    /// images (format by its Vulkan name, extent, bytes, lifetime), what was left out and why,
    /// and the totals. Fields keep the order of the [`fmt::Display`] text.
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
                    ("format", Json::str(format!("{:?}", i.format))),
                    ("width", Json::uint(i.width)),
                    ("height", Json::uint(i.height)),
                    ("layers", Json::uint(i.layers)),
                    ("bytes", Json::uint(i.bytes)),
                    ("written_by", Json::str(i.written_by)),
                    ("lifetime", Json::str(lifetime_name(i.lifetime))),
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
                    ("lifetime", Json::str(lifetime_name(b.lifetime))),
                ])
            })
            .collect();
        let left_out = self
            .left_out
            .iter()
            .map(|l| Json::object([("what", Json::str(&l.what)), ("why", Json::str(&l.why))]))
            .collect();
        Json::object([
            ("request", desc_json(&self.desc)),
            ("layers_planned", Json::uint(self.layers_planned)),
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

/// `plan.json`: the description the plan was made from (`request`), the passes, the images
/// (format by its Vulkan name), the buffers, what was left out and why, and the totals, in the
/// order of the [`fmt::Display`] text.
#[cfg(feature = "serde")]
impl serde::Serialize for FramePlan {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct as _;
        let mut plan = s.serialize_struct("FramePlan", 9)?;
        plan.serialize_field("request", &self.desc)?;
        plan.serialize_field("layers_planned", &self.layers_planned)?;
        plan.serialize_field("passes", &self.passes)?;
        plan.serialize_field("images", &self.images)?;
        plan.serialize_field("buffers", &self.buffers)?;
        plan.serialize_field("left_out", &self.left_out)?;
        plan.serialize_field("total_bytes", &self.total_bytes())?;
        plan.serialize_field("gbuffer_bytes", &self.gbuffer_bytes())?;
        plan.serialize_field("bytes_per_pixel_per_layer", &self.bytes_per_pixel_per_layer())?;
        plan.end()
    }
}

/// A pass as `{name, shader, width, height, repeats}`: the extent's two sides by name.
#[cfg(feature = "serde")]
impl serde::Serialize for PlannedPass {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct as _;
        let mut pass = s.serialize_struct("PlannedPass", 5)?;
        pass.serialize_field("name", self.name)?;
        pass.serialize_field("shader", self.shader)?;
        pass.serialize_field("width", &self.extent.0)?;
        pass.serialize_field("height", &self.extent.1)?;
        pass.serialize_field("repeats", &self.repeats)?;
        pass.end()
    }
}

fn lifetime_name(l: Lifetime) -> &'static str {
    match l {
        Lifetime::Frame => "frame",
        Lifetime::Persistent => "persistent",
    }
}

/// Everything of a description that changes what the frame computes.
fn desc_json(d: &PipelineDesc) -> Json {
    let a = &d.ao;
    let input = match d.input {
        InputDesc::Depth { format, normals } => Json::object([
            ("kind", Json::str("depth")),
            ("format", Json::str(format!("{format:?}"))),
            ("engine_normals", Json::Bool(normals.is_some())),
        ]),
        InputDesc::Peel { peel, .. } => Json::object([
            ("kind", Json::str("peel")),
            ("max_layers", Json::uint(peel.max_layers)),
            ("min_separation", Json::f32(peel.min_separation)),
            ("normals", Json::Bool(peel.normals)),
        ]),
        InputDesc::Layers { max_layers, normals } => Json::object([
            ("kind", Json::str("layers")),
            ("max_layers", Json::uint(max_layers)),
            ("normals", Json::Bool(normals)),
        ]),
    };
    let resolution = match d.resolution {
        Resolution::Full => Json::object([("mode", Json::str("full"))]),
        Resolution::Dual(dual) => {
            let small = dual.small_settings(a);
            Json::object([
                ("mode", Json::str("dual")),
                ("half_width", Json::uint(crate::dual::half_size(d.width))),
                ("half_height", Json::uint(crate::dual::half_size(d.height))),
                ("small_radius", Json::f32(small.radius)),
                ("small_directions", Json::uint(small.directions)),
                ("small_steps", Json::uint(small.steps)),
                ("small_layers", Json::uint(dual.small_layers)),
                (
                    "combine",
                    Json::str(match dual.combine {
                        crate::dual::Combine::Min => "min",
                        crate::dual::Combine::Product => "product",
                    }),
                ),
                ("depth_tolerance", Json::f32(dual.depth_tolerance)),
                ("normal_power", Json::f32(dual.normal_power)),
            ])
        }
    };
    let blur = a.blur.map_or(Json::Null, |b| {
        Json::object([
            ("radius_px", Json::uint(b.radius_px)),
            ("sharpness", Json::f32(b.sharpness)),
        ])
    });
    let temporal = d.temporal.map_or(Json::Null, |t| {
        Json::object([
            ("history_weight", Json::f32(t.history_weight)),
            ("depth_tolerance", Json::f32(t.depth_tolerance)),
            ("normal_min_cos", Json::f32(t.normal_min_cos)),
        ])
    });
    let output = match d.output {
        OutputDesc::Own => Json::str("own"),
        OutputDesc::Engine { format, mode } => Json::object([
            ("format", Json::str(format!("{format:?}"))),
            ("mode", Json::str(format!("{mode:?}").to_lowercase())),
        ]),
    };
    Json::object([
        ("width", Json::uint(d.width)),
        ("height", Json::uint(d.height)),
        ("input", input),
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
        ("output", output),
        ("frames_in_flight", Json::uint(d.frames_in_flight)),
    ])
}

impl fmt::Display for FramePlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let d = &self.desc;
        writeln!(
            f,
            "frame plan: {}x{}, {} {}, {}, {} of {} layer(s) planned",
            d.width,
            d.height,
            d.ao.method.name(),
            d.ao.preset.name(),
            d.resolution.name(),
            self.layers_planned,
            d.max_layers()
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
                "  {:<28} {:<20} {:>5}x{:<5} {:>10} bytes  ({})",
                i.name,
                format!("{:?}", i.format),
                i.width,
                i.height,
                i.bytes,
                lifetime_name(i.lifetime)
            )?;
        }
        if !self.buffers.is_empty() {
            writeln!(f, "buffers:")?;
        }
        for b in &self.buffers {
            writeln!(
                f,
                "  {:<48} {:>10} bytes  ({})",
                b.name,
                b.bytes,
                lifetime_name(b.lifetime)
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
