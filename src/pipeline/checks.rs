//! What the pipeline checks before it records anything: the formats of a description, and a
//! frame's inputs against the description (kinds, sizes, formats, usages, layouts).

use super::{
    EngineImage, FrameInputs, InputDesc, OutputDesc, PipelineDesc, PipelineError, Source, SurfaceImages,
};
use crate::engine::depth_import::DEPTH_FORMATS;
use crate::engine::{DirectionalMode, DirectionalOutput, OutputMode, SurfaceDesc};
use crate::peel::{DEPTH_FORMAT, NORMAL_FORMAT};
use crate::vk::ash::vk;
use crate::vk::{format_features, Gpu, Image, VkError};

/// The formats of `desc` against the crate and the device.
pub fn check_desc_formats(gpu: &Gpu, desc: &PipelineDesc) -> Result<(), PipelineError> {
    if let InputDesc::Depth {
        format,
        normals,
        surface,
    } = &desc.input
    {
        if let Some(surface) = surface {
            surface.check(gpu)?;
        }
        if !DEPTH_FORMATS.contains(format) {
            return Err(VkError::UnsupportedFormat {
                image: "engine depth".into(),
                format: *format,
                reason: format!("is not one of {DEPTH_FORMATS:?}"),
            }
            .into());
        }
        check_sampled(gpu, "engine depth", *format)?;
        if let Some(n) = normals {
            n.check()?;
            check_sampled(gpu, "engine normals", n.format)?;
        }
    }
    Ok(())
}

fn check_sampled(gpu: &Gpu, name: &str, format: vk::Format) -> Result<(), PipelineError> {
    if !format_features(gpu, format).contains(vk::FormatFeatureFlags::SAMPLED_IMAGE) {
        return Err(VkError::UnsupportedFormat {
            image: name.into(),
            format,
            reason: "cannot be sampled on this device".into(),
        }
        .into());
    }
    Ok(())
}

/// A frame's inputs against the description.
pub fn check_frame(desc: &PipelineDesc, frame: &FrameInputs<'_>) -> Result<(), PipelineError> {
    let size = (desc.width, desc.height);
    match (&desc.input, &frame.source) {
        (
            InputDesc::Depth {
                format,
                normals: desc_normals,
                surface: desc_surface,
            },
            Source::Depth {
                depth,
                normals,
                surface,
            },
        ) => {
            check_surface(size, desc_surface.as_ref(), surface.as_ref())?;
            check_engine_image("depth", depth, *format, vk::ImageUsageFlags::SAMPLED, size)?;
            if depth.before.layout == vk::ImageLayout::UNDEFINED {
                return Err(PipelineError::InvalidInput(
                    "depth: before-layout UNDEFINED would discard the depth the AO is computed from".into(),
                ));
            }
            match (normals, desc_normals) {
                (Some(n), Some(d)) => {
                    check_engine_image("normals", n, d.format, vk::ImageUsageFlags::SAMPLED, size)?;
                    if n.before.layout == vk::ImageLayout::UNDEFINED {
                        return Err(PipelineError::InvalidInput(
                            "normals: before-layout UNDEFINED would discard them".into(),
                        ));
                    }
                }
                (None, None) => {}
                (Some(_), None) => {
                    return Err(PipelineError::InvalidInput(
                        "normals given, but the pipeline was made to reconstruct them".into(),
                    ))
                }
                (None, Some(_)) => {
                    return Err(PipelineError::InvalidInput(
                        "the pipeline was made for engine normals, none given".into(),
                    ))
                }
            }
        }
        (InputDesc::Peel { layout, .. }, Source::Geometry(g)) => {
            if g.layout != *layout {
                return Err(PipelineError::InvalidInput(format!(
                    "geometry laid out as {:?}, the pipeline was made for {layout:?}",
                    g.layout
                )));
            }
        }
        (InputDesc::Layers { max_layers, normals }, Source::Layers(view)) => {
            let guard = desc.guard_px();
            if view.guard_px != guard {
                return Err(PipelineError::InvalidInput(format!(
                    "the G-buffer has a guard band of {} px, the pipeline was made for {guard}",
                    view.guard_px
                )));
            }
            let size = desc.gbuffer_size();
            check_size("G-buffer", (view.width, view.height), size)?;
            if view.layers.len() as u32 > *max_layers {
                return Err(PipelineError::InvalidInput(format!(
                    "{} layers, the pipeline was made for at most {max_layers}",
                    view.layers.len()
                )));
            }
            let size = desc.gbuffer_size();
            for (k, layer) in view.layers.iter().enumerate() {
                check_layer_image("G-buffer depth", layer.depth, DEPTH_FORMAT, size)?;
                match (k, layer.normal, normals) {
                    (0, Some(n), true) => check_layer_image("G-buffer normal", n, NORMAL_FORMAT, size)?,
                    (0, None, true) => {
                        return Err(PipelineError::InvalidInput(
                            "the pipeline was made for a G-buffer with normals; layer 0 has none".into(),
                        ))
                    }
                    (0, Some(_), false) => {
                        return Err(PipelineError::InvalidInput(
                            "layer 0 has normals, but the pipeline was made for a G-buffer without".into(),
                        ))
                    }
                    _ => {}
                }
            }
        }
        _ => {
            return Err(PipelineError::InvalidInput(
                "the frame's source is not of the kind the pipeline was made for".into(),
            ))
        }
    }
    for output in [DirectionalOutput::BentNormals, DirectionalOutput::Ssdo] {
        check_directional_output(size, desc, output, frame.directional_outputs.get(output))?;
    }
    match (&desc.output, &frame.output) {
        (OutputDesc::Own, None) => Ok(()),
        (OutputDesc::Engine { format, mode }, Some(out)) => check_output(size, *format, *mode, out),
        (OutputDesc::Own, Some(_)) => Err(PipelineError::InvalidInput(
            "an output image given, but the pipeline was made for its own output only".into(),
        )),
        (OutputDesc::Engine { .. }, None) => Err(PipelineError::InvalidInput(
            "the pipeline was made to write an engine image, none given".into(),
        )),
    }
}

/// The engine's albedo and direct light against the description's `surface`.
fn check_surface(
    size: (u32, u32),
    desc: Option<&SurfaceDesc>,
    images: Option<&SurfaceImages<'_>>,
) -> Result<(), PipelineError> {
    let (desc, images) = match (desc, images) {
        (None, None) => return Ok(()),
        (Some(d), Some(i)) => (d, i),
        (Some(_), None) => {
            return Err(PipelineError::InvalidInput(
                "the pipeline was made for the engine's albedo (surface), none given".into(),
            ))
        }
        (None, Some(_)) => {
            return Err(PipelineError::InvalidInput(
                "surface images given, but the pipeline was made without them".into(),
            ))
        }
    };
    let inputs = [
        ("albedo", Some(desc.albedo), Some(&images.albedo)),
        ("direct light", desc.direct_light, images.direct_light.as_ref()),
    ];
    for (name, format, image) in inputs {
        match (format, image) {
            (None, None) => {}
            (Some(format), Some(image)) => {
                check_engine_image(name, image, format, vk::ImageUsageFlags::SAMPLED, size)?;
                if image.before.layout == vk::ImageLayout::UNDEFINED {
                    return Err(PipelineError::InvalidInput(format!(
                        "{name}: before-layout UNDEFINED would discard what SSDO reads"
                    )));
                }
            }
            (Some(_), None) => {
                return Err(PipelineError::InvalidInput(format!(
                    "the pipeline was made for the engine's {name}, none given"
                )))
            }
            (None, Some(_)) => {
                return Err(PipelineError::InvalidInput(format!(
                    "{name} given, but the pipeline was made to compute it"
                )))
            }
        }
    }
    Ok(())
}

/// An engine image of a directional output against the description: given exactly when
/// asked for, its format, `COLOR_ATTACHMENT`, the frame's size, contents to add to.
fn check_directional_output(
    size: (u32, u32),
    desc: &PipelineDesc,
    output: DirectionalOutput,
    image: Option<&EngineImage<'_>>,
) -> Result<(), PipelineError> {
    let target = desc
        .outputs
        .engine
        .targets()
        .find(|(o, _)| *o == output)
        .map(|(_, t)| t);
    let name = output.name();
    match (target, image) {
        (None, None) => Ok(()),
        (Some(t), Some(image)) => {
            check_engine_image(name, image, t.format, vk::ImageUsageFlags::COLOR_ATTACHMENT, size)?;
            if t.mode == DirectionalMode::Add && image.before.layout == vk::ImageLayout::UNDEFINED {
                return Err(PipelineError::InvalidInput(format!(
                    "{name}: Add reads the target, its before-layout cannot be UNDEFINED"
                )));
            }
            Ok(())
        }
        (Some(_), None) => Err(PipelineError::InvalidInput(format!(
            "the pipeline was made to write the {name} into an engine image, none given"
        ))),
        (None, Some(_)) => Err(PipelineError::InvalidInput(format!(
            "an image for the {name} given, but the pipeline was made without it"
        ))),
    }
}

fn check_size(name: &'static str, found: (u32, u32), expected: (u32, u32)) -> Result<(), PipelineError> {
    if found != expected {
        return Err(PipelineError::SizeMismatch {
            image: name,
            expected_px: expected,
            found_px: found,
        });
    }
    Ok(())
}

fn check_layer_image(
    name: &'static str,
    image: &Image,
    format: vk::Format,
    size: (u32, u32),
) -> Result<(), PipelineError> {
    check_image(image, name, format, vk::ImageUsageFlags::SAMPLED)?;
    check_size(name, (image.width, image.height), size)
}

fn check_engine_image(
    name: &'static str,
    input: &EngineImage<'_>,
    format: vk::Format,
    usage: vk::ImageUsageFlags,
    size: (u32, u32),
) -> Result<(), PipelineError> {
    check_layouts(name, input)?;
    check_image(input.image, name, format, usage)?;
    check_size(name, (input.image.width, input.image.height), size)
}

/// The output's rules: layouts its usage allows, the pipeline's format, `COLOR_ATTACHMENT`
/// usage, the pipeline's size, and contents to read in Multiply mode.
fn check_output(
    size: (u32, u32),
    format: vk::Format,
    mode: OutputMode,
    output: &EngineImage<'_>,
) -> Result<(), PipelineError> {
    check_engine_image(
        "output",
        output,
        format,
        vk::ImageUsageFlags::COLOR_ATTACHMENT,
        size,
    )?;
    if mode == OutputMode::Multiply && output.before.layout == vk::ImageLayout::UNDEFINED {
        return Err(PipelineError::InvalidInput(
            "output: Multiply reads the target, its before-layout cannot be UNDEFINED".into(),
        ));
    }
    Ok(())
}

fn check_image(
    image: &Image,
    name: &'static str,
    format: vk::Format,
    usage: vk::ImageUsageFlags,
) -> Result<(), PipelineError> {
    if image.format != format {
        return Err(PipelineError::FormatMismatch {
            image: name,
            expected: format,
            found: image.format,
        });
    }
    if !image.usage.contains(usage) {
        return Err(VkError::MissingUsage {
            image: name.to_string(),
            needed: usage,
            has: image.usage,
        }
        .into());
    }
    if image.layers != 1 {
        return Err(PipelineError::InvalidInput(format!(
            "{name}: {} array layers, one expected",
            image.layers
        )));
    }
    Ok(())
}

/// Refuses a `before` or `after` layout the image's usage does not allow (a transition to it
/// would be invalid Vulkan), e.g. SHADER_READ_ONLY_OPTIMAL without SAMPLED.
fn check_layouts(name: &'static str, input: &EngineImage<'_>) -> Result<(), PipelineError> {
    use vk::ImageLayout as L;
    use vk::ImageUsageFlags as U;
    for layout in [input.before.layout, input.after.layout] {
        let needed = match layout {
            L::SHADER_READ_ONLY_OPTIMAL => U::SAMPLED,
            L::COLOR_ATTACHMENT_OPTIMAL => U::COLOR_ATTACHMENT,
            L::DEPTH_ATTACHMENT_OPTIMAL
            | L::DEPTH_STENCIL_ATTACHMENT_OPTIMAL
            | L::DEPTH_READ_ONLY_OPTIMAL
            | L::DEPTH_STENCIL_READ_ONLY_OPTIMAL => U::DEPTH_STENCIL_ATTACHMENT,
            L::TRANSFER_SRC_OPTIMAL => U::TRANSFER_SRC,
            L::TRANSFER_DST_OPTIMAL => U::TRANSFER_DST,
            _ => U::empty(),
        };
        // SHADER_READ_ONLY also admits input attachments.
        let input_attachment =
            layout == L::SHADER_READ_ONLY_OPTIMAL && input.image.usage.contains(U::INPUT_ATTACHMENT);
        if !input.image.usage.contains(needed) && !input_attachment {
            return Err(VkError::MissingUsage {
                image: format!("{name} (for layout {layout:?})"),
                needed,
                has: input.image.usage,
            }
            .into());
        }
    }
    Ok(())
}
