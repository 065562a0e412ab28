//! The frame plan: what a frame of an [`AoPipeline`] records and holds, and what it leaves
//! out, with the reason — read off the same declarations the pipeline allocates and executes,
//! so it is what runs ([`AoPipeline::plan`], [`AoPipeline::plan_for`]).
//!
//! [`AoPipeline`]: crate::pipeline::AoPipeline
//! [`AoPipeline::plan`]: crate::pipeline::AoPipeline::plan
//! [`AoPipeline::plan_for`]: crate::pipeline::AoPipeline::plan_for

use crate::pipeline::graph::FrameGraph;
use crate::pipeline::{FrameGenerator, Lifetime, PipelineDesc, Resolution};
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
    /// A peeled frame's layer generator: the setting, what the frame runs, and why.
    pub generator: Option<FrameGenerator>,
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
            generator: graph.generator.clone(),
        }
    }

    /// Bytes of the fragment generator's buffers (counts, offsets, row sums, cursors, store,
    /// totals): zero for a frame that only peels.
    pub fn fragment_bytes(&self) -> u64 {
        self.buffers
            .iter()
            .filter(|b| b.written_by.starts_with("fragment"))
            .map(|b| b.bytes)
            .sum()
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
}

/// `plan.json`: the description the plan was made from (`request`), the passes, the images
/// (format by its Vulkan name), the buffers, what was left out and why, and the totals, in the
/// order of the [`fmt::Display`] text.
#[cfg(feature = "serde")]
impl serde::Serialize for FramePlan {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct as _;
        let mut plan = s.serialize_struct("FramePlan", 11)?;
        plan.serialize_field("request", &self.desc)?;
        plan.serialize_field("layers_planned", &self.layers_planned)?;
        plan.serialize_field("passes", &self.passes)?;
        plan.serialize_field("images", &self.images)?;
        plan.serialize_field("buffers", &self.buffers)?;
        plan.serialize_field("left_out", &self.left_out)?;
        plan.serialize_field("generator", &self.generator)?;
        plan.serialize_field("fragment_bytes", &self.fragment_bytes())?;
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

/// `full` or `dual`, and for an automatic choice what it resolved to (`auto: dual`).
fn resolution_label(d: &crate::pipeline::PipelineDesc) -> String {
    match d.resolution {
        Resolution::Auto(_) => format!("auto: {}", d.resolved_resolution().name()),
        r => r.name().to_string(),
    }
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
            resolution_label(d),
            self.layers_planned,
            d.max_layers()
        )?;
        if let Some(g) = &self.generator {
            writeln!(
                f,
                "layer generator: {} (setting {}), fragment buffers {} bytes: {}",
                g.used.name(),
                g.requested.name(),
                self.fragment_bytes(),
                g.why
            )?;
        }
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

#[cfg(all(test, feature = "serde"))]
mod tests {
    use crate::ao::{AoMethod, AoSettings, Preset};
    use crate::pipeline::{AoPipeline, PipelineDesc, Resolution};

    #[test]
    fn plan_json_names_every_resource_by_its_vulkan_format_and_keeps_the_totals() {
        let desc = PipelineDesc {
            resolution: Resolution::dual(),
            ..PipelineDesc::for_mesh(64, 48, AoSettings::new(AoMethod::Ssao, Preset::Low, 0.5), 3)
        };
        let plan = AoPipeline::plan_for(&desc).expect("plan");
        let j = serde_json::to_value(&plan).expect("serializes");
        assert_eq!(j["request"]["resolution"]["mode"], "dual");
        assert_eq!(j["request"]["input"]["kind"], "peel");
        assert_eq!(j["request"]["temporal"], serde_json::Value::Null);
        assert_eq!(j["layers_planned"], 3);
        assert_eq!(j["total_bytes"], plan.total_bytes());
        assert_eq!(j["gbuffer_bytes"], plan.gbuffer_bytes());
        let images = j["images"].as_array().expect("images");
        assert_eq!(images.len(), plan.images.len());
        for (json, image) in images.iter().zip(&plan.images) {
            assert_eq!(json["name"], image.name.as_str());
            assert_eq!(json["format"], format!("{:?}", image.format));
            assert_eq!(json["bytes"], image.bytes);
        }
        let pass = &j["passes"][0];
        assert_eq!(
            (pass["width"].as_u64(), pass["height"].as_u64()),
            (Some(64), Some(48))
        );
        assert_eq!(j["left_out"].as_array().map(Vec::len), Some(plan.left_out.len()));
    }
}
