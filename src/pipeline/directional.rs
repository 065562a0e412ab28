//! The frame's directional part: bent normals and SSDO (src/ao/directional.rs), declared only
//! when [`Outputs`] asks for them and the method can give them, and what the frame leaves out
//! otherwise.
//!
//! Full resolution: the kernel's `_bent` or `_ssdo` variant writes the outputs itself (SSDO as
//! radiance, with layer 0's direct light). Dual resolution: each term writes its bent normals
//! and its irradiances E_sky and E_bounce, and the directional upsample joins them
//! ([`crate::dual::DirectionalCombine`]) and multiplies by the full-resolution albedo.

use super::graph::{LeftOut, TermKind};
use super::resources::{Declarations, ImageId, Lifetime};
use super::{InputDesc, PipelineDesc};
use crate::ao::directional::{DIRECTIONAL_FORMAT, DIRECTIONAL_USAGE};
use crate::engine::{DirectionalOutput, DirectionalOutputDesc};
use crate::lighting::Lighting;
use crate::vk::ImageDesc;
use std::fmt;

/// Which quantities the frames compute besides k_A (always computed).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Outputs {
    /// Bent normals: an RGBA16F image of view-space unit vectors
    /// ([`super::AoPipeline::bent_normal_image`]).
    pub bent_normals: bool,
    /// SSDO: the indirect radiance `L_ssdo` and layer 0's direct light, RGBA16F images
    /// ([`super::AoPipeline::ssdo_image`], [`super::AoPipeline::direct_light_image`]), lit by
    /// [`Outputs::lighting`]. A peel then also writes every layer's albedo.
    pub ssdo: bool,
    /// The sky and sun SSDO is lit by (and the direct light it writes).
    pub lighting: Lighting,
    /// Engine images the outputs also go into.
    pub engine: EngineOutputs,
}

/// The directional outputs that also go into engine images (each given every frame in
/// [`super::FrameInputs::directional_outputs`]); the crate's own images are written either way.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct EngineOutputs {
    /// Bent normals, stored.
    pub bent_normals: Option<DirectionalOutputDesc>,
    /// SSDO radiance, stored or added (to the engine's lit image).
    pub ssdo: Option<DirectionalOutputDesc>,
}

impl EngineOutputs {
    /// The outputs with an engine image, and where each goes.
    pub fn targets(&self) -> impl Iterator<Item = (DirectionalOutput, DirectionalOutputDesc)> {
        [
            self.bent_normals.map(|d| (DirectionalOutput::BentNormals, d)),
            self.ssdo.map(|d| (DirectionalOutput::Ssdo, d)),
        ]
        .into_iter()
        .flatten()
    }
}

/// This frame's engine images of [`EngineOutputs`], exactly those the description names.
#[derive(Clone, Copy, Default)]
pub struct EngineOutputImages<'a> {
    pub bent_normals: Option<super::EngineImage<'a>>,
    pub ssdo: Option<super::EngineImage<'a>>,
}

impl<'a> EngineOutputImages<'a> {
    pub(super) fn get(&self, output: DirectionalOutput) -> Option<&super::EngineImage<'a>> {
        match output {
            DirectionalOutput::BentNormals => self.bent_normals.as_ref(),
            DirectionalOutput::Ssdo => self.ssdo.as_ref(),
        }
    }
}

/// A list that [`Outputs::parse`] refuses.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownOutput(pub String);

impl fmt::Display for UnknownOutput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown output `{}` (expected a comma-separated list of ao, bent-normals, ssdo)",
            self.0
        )
    }
}

impl std::error::Error for UnknownOutput {}

impl Outputs {
    /// Everything, under the default lighting.
    pub fn all() -> Outputs {
        Outputs {
            bent_normals: true,
            ssdo: true,
            lighting: Lighting::default(),
            engine: EngineOutputs::default(),
        }
    }

    /// Whether anything besides k_A is asked for.
    pub fn any(&self) -> bool {
        self.bent_normals || self.ssdo
    }

    /// The command line's spelling: a comma-separated list of `ao`, `bent-normals`, `ssdo`
    /// (`ao` is always computed and may be left out of the list).
    pub fn parse(list: &str) -> Result<Outputs, UnknownOutput> {
        let mut out = Outputs::default();
        for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match item {
                "ao" => {}
                "bent-normals" => out.bent_normals = true,
                "ssdo" => out.ssdo = true,
                other => return Err(UnknownOutput(other.to_string())),
            }
        }
        Ok(out)
    }

    /// The names [`Outputs::parse`] reads, `ao` first.
    pub fn names(&self) -> Vec<&'static str> {
        let mut names = vec!["ao"];
        if self.bent_normals {
            names.push("bent-normals");
        }
        if self.ssdo {
            names.push("ssdo");
        }
        names
    }
}

/// Whether the frame computes bent normals or SSDO: asked for, and a method that reads
/// normals.
pub(super) fn active(desc: &PipelineDesc) -> bool {
    desc.outputs.any() && desc.ao.method.has_directional()
}

/// Whether the frame computes SSDO (and a peel writes albedo).
pub(super) fn ssdo_active(desc: &PipelineDesc) -> bool {
    active(desc) && desc.outputs.ssdo
}

/// Refuses engine images for outputs the frames do not compute.
pub(super) fn validate_engine_outputs(desc: &PipelineDesc) -> Result<(), String> {
    for (output, _) in desc.outputs.engine.targets() {
        let computed = match output {
            DirectionalOutput::BentNormals => active(desc) && desc.outputs.bent_normals,
            DirectionalOutput::Ssdo => ssdo_active(desc),
        };
        if !computed {
            let why = match desc.ao.method.has_directional() {
                true => "it is not asked for in outputs",
                false => "the method reads no normals",
            };
            return Err(format!(
                "{} into an engine image, but the frames compute none ({why})",
                output.name()
            ));
        }
    }
    Ok(())
}

/// One term's directional images: its bent normals (or a 1x1 placeholder when only SSDO is
/// asked for) and, with SSDO, its two RGBA16F outputs (radiance and direct light at full
/// resolution; E_sky and E_bounce as dual resolution's terms).
#[derive(Clone, Copy, Debug)]
pub struct TermImages {
    pub bent: ImageId,
    pub ssdo: Option<(ImageId, ImageId)>,
}

/// The frame's directional results, as [`super::AoPipeline`] hands them out.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameImages {
    pub bent: Option<ImageId>,
    pub ssdo: Option<ImageId>,
    pub direct: Option<ImageId>,
    /// Dual resolution with one of the two asked for: the upsample's binding of the other's
    /// outputs (one texel, never written; an image it reads cannot stand in for one it writes).
    pub placeholder: Option<ImageId>,
}

fn image(decls: &mut Declarations, name: String, (w, h): (u32, u32), written_by: &'static str) -> ImageId {
    decls.image(
        name,
        ImageDesc::single_layer(DIRECTIONAL_FORMAT, w, h, DIRECTIONAL_USAGE),
        written_by,
        Lifetime::Frame,
    )
}

/// Declares the directional images of a term of `kind` at `size`; `label` tells dual
/// resolution's terms apart (as the AO images' names do).
pub(super) fn term_images(
    decls: &mut Declarations,
    desc: &PipelineDesc,
    kind: TermKind,
    label: &str,
    size: (u32, u32),
) -> Option<TermImages> {
    if !active(desc) {
        return None;
    }
    let prefix = match kind {
        TermKind::Full => "",
        TermKind::Large => "half ",
        TermKind::Small => "small-radius ",
    };
    let bent = match desc.outputs.bent_normals {
        true => image(decls, format!("{prefix}bent normals"), size, "ao"),
        // SSDO alone: the variant's bent-normal binding, never written.
        false => image(decls, format!("bent normal placeholder{label}"), (1, 1), "ao"),
    };
    let ssdo = desc.outputs.ssdo.then(|| match kind {
        TermKind::Full => (
            image(decls, "ssdo".into(), size, "ao"),
            image(decls, "direct light".into(), size, "ao"),
        ),
        _ => (
            image(decls, format!("{prefix}sky irradiance"), size, "ao"),
            image(decls, format!("{prefix}bounce irradiance"), size, "ao"),
        ),
    });
    Some(TermImages { bent, ssdo })
}

/// Declares the upsample's full-resolution outputs of dual resolution.
pub(super) fn upsample_images(decls: &mut Declarations, desc: &PipelineDesc) -> FrameImages {
    if !active(desc) {
        return FrameImages::default();
    }
    let size = (desc.width, desc.height);
    let mut out = FrameImages::default();
    if desc.outputs.bent_normals {
        out.bent = Some(image(decls, "bent normals".into(), size, "upsample"));
    }
    if desc.outputs.ssdo {
        out.ssdo = Some(image(decls, "ssdo".into(), size, "upsample"));
        out.direct = Some(image(decls, "direct light".into(), size, "upsample"));
    }
    if !(desc.outputs.bent_normals && desc.outputs.ssdo) {
        out.placeholder = Some(image(
            decls,
            "upsample output placeholder".into(),
            (1, 1),
            "upsample",
        ));
    }
    out
}

/// The full-resolution term's images as the frame's results.
pub(super) fn frame_images(desc: &PipelineDesc, term: Option<TermImages>) -> FrameImages {
    let Some(t) = term else {
        return FrameImages::default();
    };
    FrameImages {
        bent: desc.outputs.bent_normals.then_some(t.bent),
        ssdo: t.ssdo.map(|s| s.0),
        direct: t.ssdo.map(|s| s.1),
        placeholder: None,
    }
}

/// What a frame with these outputs leaves out, and why.
pub(super) fn left_out(desc: &PipelineDesc, out: &mut Vec<LeftOut>) {
    let mut push = |what: &str, why: String| {
        out.push(LeftOut {
            what: what.into(),
            why,
        })
    };
    let method = desc.ao.method;
    if desc.outputs.any() && !method.has_directional() {
        push(
            "bent normals and SSDO",
            format!(
                "{} reads no normals: without a hemisphere it has no directions to give",
                method.name()
            ),
        );
        return;
    }
    if !desc.outputs.bent_normals {
        push("bent normals", "not asked for (outputs)".into());
    }
    if !desc.outputs.ssdo {
        push(
            "SSDO, direct light and albedo layers",
            "not asked for (outputs)".into(),
        );
    }
    if !active(desc) {
        return;
    }
    if desc.temporal.is_some() {
        push(
            "temporal filtering of bent normals and SSDO",
            "the filter blends k_A alone: they are this frame's".into(),
        );
    }
    if desc.ao.blur.is_some() {
        push(
            "blur of bent normals and SSDO",
            "the blur smooths k_A alone".into(),
        );
    }
    if desc.outputs.ssdo {
        if let InputDesc::Depth { .. } = desc.input {
            push(
                "albedo of deeper layers",
                "a depth buffer holds one layer: SSDO reflects layer 0's albedo and direct light, the engine's"
                    .into(),
            );
        }
    }
}
