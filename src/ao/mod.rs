//! Ambient occlusion kernels over the layered G-buffer (docs/methods.md).
//!
//! Every method writes k_A (1 = fully visible) into an R32F image, finite and in [0, 1]; sky
//! pixels get 1. All methods share the parameter block [`AoParams`] and the multi-layer rule in
//! `shaders-glsl/include/ao_common.glsl`: a front-facing layer starts solid matter that ends at
//! the next layer when that one is back-facing (the exit), or after `thickness` when no exit was
//! peeled; behind an exit is free space.

pub mod blur;
pub mod directional;
pub mod floor;
pub mod gtao;
pub mod hbao;
pub(crate) mod params;
pub mod ssao;
pub mod ssao_normal;
pub mod tile_classify;

pub use blur::BlurSettings;
pub use directional::{DirectionalTargets, SsdoTargets, Variant};
pub use params::AoParams;
pub use tile_classify::{TileLists, TilePass, TileTargets};

use crate::camera::Camera;
use crate::peel::{GBufferView, MAX_LAYERS};
use crate::vk::ash::vk;
use crate::vk::{Bound, Buffer, ComputePipeline, Gpu, Image, Recorder, VkError};
use std::fmt;

/// The AO methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum AoMethod {
    /// Crytek-style sphere sampling, no normals.
    Ssao,
    /// Normal-oriented hemisphere, marched rays.
    SsaoNormal,
    /// Horizon-based.
    Hbao,
    /// Ground-truth-based: cosine-weighted slices in closed form.
    Gtao,
}

impl AoMethod {
    pub const ALL: [AoMethod; 4] = [
        AoMethod::Ssao,
        AoMethod::SsaoNormal,
        AoMethod::Hbao,
        AoMethod::Gtao,
    ];

    /// The command-line name (`--method`, docs/cli.md).
    pub fn name(self) -> &'static str {
        match self {
            AoMethod::Ssao => "ssao",
            AoMethod::SsaoNormal => "ssao-normal",
            AoMethod::Hbao => "hbao",
            AoMethod::Gtao => "gtao",
        }
    }

    pub fn parse(s: &str) -> Result<Self, AoError> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| AoError::InvalidSettings(format!("unknown method {s:?}")))
    }

    pub fn uses_normals(self) -> bool {
        match self {
            AoMethod::Ssao => ssao::USES_NORMALS,
            AoMethod::SsaoNormal => ssao_normal::USES_NORMALS,
            AoMethod::Hbao => hbao::USES_NORMALS,
            AoMethod::Gtao => gtao::USES_NORMALS,
        }
    }

    /// The kernel's shader under `shaders-glsl/`.
    pub fn shader(self) -> &'static str {
        match self {
            AoMethod::Ssao => ssao::SHADER,
            AoMethod::SsaoNormal => ssao_normal::SHADER,
            AoMethod::Hbao => hbao::SHADER,
            AoMethod::Gtao => gtao::SHADER,
        }
    }

    /// The shader of `variant`; `None` where the method has none (ssao reads no normals, so it
    /// has no hemisphere to take directions from).
    pub fn variant_shader(self, variant: Variant) -> Option<&'static str> {
        match (self, variant) {
            (_, Variant::Ao) => Some(self.shader()),
            (AoMethod::Ssao, _) => None,
            (AoMethod::SsaoNormal, Variant::BentNormals) => Some(ssao_normal::SHADER_BENT),
            (AoMethod::SsaoNormal, Variant::Ssdo) => Some(ssao_normal::SHADER_SSDO),
            (AoMethod::Hbao, Variant::BentNormals) => Some(hbao::SHADER_BENT),
            (AoMethod::Hbao, Variant::Ssdo) => Some(hbao::SHADER_SSDO),
            (AoMethod::Gtao, Variant::BentNormals) => Some(gtao::SHADER_BENT),
            (AoMethod::Gtao, Variant::Ssdo) => Some(gtao::SHADER_SSDO),
        }
    }

    /// Whether the method gives bent normals and SSDO.
    pub fn has_directional(self) -> bool {
        self.variant_shader(Variant::BentNormals).is_some()
    }

    fn defaults(self, preset: Preset) -> MethodDefaults {
        match self {
            AoMethod::Ssao => ssao::defaults(preset),
            AoMethod::SsaoNormal => ssao_normal::defaults(preset),
            AoMethod::Hbao => hbao::defaults(preset),
            AoMethod::Gtao => gtao::defaults(preset),
        }
    }
}

/// Quality presets; each method documents its sample counts per preset in its own file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Preset {
    Low,
    Medium,
    High,
    Ultra,
}

impl Preset {
    pub const ALL: [Preset; 4] = [Preset::Low, Preset::Medium, Preset::High, Preset::Ultra];

    pub fn name(self) -> &'static str {
        match self {
            Preset::Low => "low",
            Preset::Medium => "medium",
            Preset::High => "high",
            Preset::Ultra => "ultra",
        }
    }

    pub fn parse(s: &str) -> Result<Self, AoError> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| AoError::InvalidSettings(format!("unknown preset {s:?}")))
    }
}

/// A method's sample counts and bias for one preset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MethodDefaults {
    pub directions: u32,
    pub steps: u32,
    pub bias: f32,
}

/// Everything a kernel needs to know. Build with [`AoSettings::new`] and adjust fields.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AoSettings {
    pub method: AoMethod,
    pub preset: Preset,
    /// Near-field radius R in world units (the reference's R).
    pub radius: f32,
    pub directions: u32,
    pub steps: u32,
    pub bias: f32,
    /// Exponent on k_A; 1 keeps the quantity the reference computes.
    pub intensity: f32,
    /// World-unit thickness assumed behind a front face without a peeled exit; +inf is the
    /// classic single-layer assumption (an open wall really is infinitely thick for AO).
    pub thickness: f32,
    /// `hbao` only: the outer fraction of the radius, in (0, 1], over which its attenuation
    /// falls from 1 to 0 (1 = the classic `W(r) = 1 - r^2/R^2`; see
    /// [`hbao::FALLOFF_FRACTION`]).
    /// The other kernels cut hard at R, as the reference does.
    pub falloff_fraction: f32,
    /// Screen-space radius clamp in pixels.
    pub radius_px_max: f32,
    /// Rotates the noise (temporal filtering); 0 for single frames.
    pub frame_index: u32,
    /// Bilateral blur after the kernel, inside the same "ao" timing region; `None` leaves the
    /// kernel's raw output, so errors stay comparable with runs made before the blur existed
    /// and each kernel's own noise is visible. [`BlurSettings::default`] is the usual choice.
    pub blur: Option<BlurSettings>,
    /// Tile lists (src/ao/tile_classify.rs): with two or more layers, deeper layers are read only by
    /// the tiles that can reach one, and sky-only tiles are not dispatched. The output is the
    /// same as without. `Auto` by default: what they save grows with the pixels, what they cost
    /// (two classification dispatches and a second kernel dispatch) is nearly fixed, so they are
    /// used from [`tile_classify::AUTO_MIN_TILES`] tiles on (320x240; where they measured to
    /// cost on lavapipe below it, see there). `On` forces them at any size, `Off` never.
    pub tiles: TileLists,
    /// Receivers where `radius_world` spans fewer than `below_px` pixels take it instead of
    /// [`AoSettings::radius`] (dual resolution's small term, whose half-resolution partner
    /// resolves nothing there; [`crate::dual::DualSettings::small_full_radius_below_px`]).
    /// `None` everywhere else.
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub full_radius_below: Option<FullRadiusBelow>,
}

/// A radius a kernel widens to where it covers few pixels (see
/// [`AoSettings::full_radius_below`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FullRadiusBelow {
    pub radius_world: f32,
    pub below_px: f32,
    pub directions: u32,
    pub steps: u32,
}

/// Upper bound on directions x steps: beyond it a kernel takes seconds per frame on lavapipe.
pub const MAX_SAMPLES_PER_PIXEL: u32 = 4096;

impl AoSettings {
    pub fn new(method: AoMethod, preset: Preset, radius: f32) -> Self {
        let d = method.defaults(preset);
        Self {
            method,
            preset,
            radius,
            directions: d.directions,
            steps: d.steps,
            bias: d.bias,
            intensity: 1.0,
            thickness: f32::INFINITY,
            falloff_fraction: hbao::FALLOFF_FRACTION,
            // A quarter of a 1080p screen: past that, samples stop resolving near-field contact
            // and only cost bandwidth.
            radius_px_max: 256.0,
            frame_index: 0,
            blur: None,
            tiles: TileLists::Auto,
            full_radius_below: None,
        }
    }

    pub fn validate(&self) -> Result<(), AoError> {
        let bad = |m: String| Err(AoError::InvalidSettings(m));
        if !(self.radius > 0.0 && self.radius.is_finite()) {
            return bad(format!("radius {} must be finite and > 0", self.radius));
        }
        if self.directions == 0 || self.steps == 0 {
            return bad(format!(
                "{} directions x {} steps: both must be >= 1",
                self.directions, self.steps
            ));
        }
        if self.directions.saturating_mul(self.steps) > MAX_SAMPLES_PER_PIXEL {
            return bad(format!(
                "{} x {} samples exceed {MAX_SAMPLES_PER_PIXEL}",
                self.directions, self.steps
            ));
        }
        let intensity_ok = self.intensity > 0.0 && self.intensity.is_finite();
        if !(self.bias.is_finite() && intensity_ok) {
            return bad(format!(
                "bias {} / intensity {} must be finite, intensity > 0",
                self.bias, self.intensity
            ));
        }
        // Written as "not greater" so that NaN is refused too.
        if self.thickness.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return bad(format!("thickness {} must be > 0 (+inf allowed)", self.thickness));
        }
        if !(self.falloff_fraction > 0.0 && self.falloff_fraction <= 1.0) {
            return bad(format!(
                "falloff_fraction {} must be in (0, 1]",
                self.falloff_fraction
            ));
        }
        if !matches!(
            self.radius_px_max.partial_cmp(&1.0),
            Some(std::cmp::Ordering::Greater | std::cmp::Ordering::Equal)
        ) {
            return bad(format!("radius_px_max {} must be >= 1", self.radius_px_max));
        }
        if let Some(blur) = &self.blur {
            blur.validate()?;
        }
        Ok(())
    }
}

#[derive(Debug)]
#[non_exhaustive]
pub enum AoError {
    Vk(VkError),
    InvalidSettings(String),
    /// The G-buffer lacks what the method needs (e.g. normals).
    MissingInput(String),
}

impl fmt::Display for AoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AoError::Vk(e) => write!(f, "ambient occlusion: {e}"),
            AoError::InvalidSettings(m) => write!(f, "ambient occlusion: invalid settings: {m}"),
            AoError::MissingInput(m) => write!(f, "ambient occlusion: missing input: {m}"),
        }
    }
}

impl std::error::Error for AoError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            AoError::Vk(e) => Some(e),
            _ => None,
        }
    }
}

impl From<VkError> for AoError {
    fn from(e: VkError) -> Self {
        AoError::Vk(e)
    }
}

/// Usage of the AO output: written by the kernel, read by the blur, upsample and temporal
/// passes and by readback, cleared for sky-only frames.
pub const OUTPUT_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::STORAGE.as_raw()
        | vk::ImageUsageFlags::SAMPLED.as_raw()
        | vk::ImageUsageFlags::TRANSFER_SRC.as_raw()
        | vk::ImageUsageFlags::TRANSFER_DST.as_raw(),
);

/// Usage of a kernel's parameter block: rewritten inside the command buffer (so a frame still
/// in flight keeps its own values) and read as a uniform buffer. A whole-image dispatch also
/// binds it in the kernels' tile-list slot, which they do not read then (`tile_list_offset` <
/// 0), so no buffer exists just for that slot.
pub const PARAMS_USAGE: vk::BufferUsageFlags = vk::BufferUsageFlags::from_raw(
    vk::BufferUsageFlags::UNIFORM_BUFFER.as_raw()
        | vk::BufferUsageFlags::STORAGE_BUFFER.as_raw()
        | vk::BufferUsageFlags::TRANSFER_DST.as_raw(),
);

/// What one AO term (one kernel run over one G-buffer) writes: the R32F output, its parameter
/// block, and where configured the blur's ping-pong partner, the tile lists and the
/// directional outputs. The frame's resources own them; a term borrows them for one record.
pub struct TermTargets<'a> {
    pub image: &'a Image,
    pub params: &'a Buffer,
    pub blur_scratch: Option<&'a Image>,
    pub tiles: Option<TileTargets<'a>>,
    /// Bent normals and SSDO: the kernel's `_bent` or `_ssdo` variant runs.
    pub directional: Option<DirectionalTargets<'a>>,
}

/// The AO kernels (each created the first time a frame asks for its method and variant), the
/// blur and the tile classification (created when first needed).
pub struct AoPass {
    pipelines: Vec<(AoMethod, ComputePipeline)>,
    directional: Vec<(AoMethod, Variant, ComputePipeline<directional::DirectionalPush>)>,
    blur: Option<blur::BlurPass>,
    tiles: Option<TilePass>,
}

impl AoPass {
    /// No pipelines yet; [`AoPass::prepare`] makes what a configuration needs.
    pub fn new() -> Self {
        Self {
            pipelines: Vec::new(),
            directional: Vec::new(),
            blur: None,
            tiles: None,
        }
    }

    /// Creates the pipelines `settings` need that do not exist yet: the method's kernel, the
    /// blur when one is configured, the tile classification when `tiles` says it runs.
    pub fn prepare(&mut self, gpu: &Gpu, settings: &AoSettings, tiles: bool) -> Result<(), AoError> {
        self.prepare_variant(gpu, settings, tiles, Variant::Ao)
    }

    /// [`AoPass::prepare`] for a kernel variant (bent normals, SSDO); a method without the
    /// variant is refused.
    pub fn prepare_variant(
        &mut self,
        gpu: &Gpu,
        settings: &AoSettings,
        tiles: bool,
        variant: Variant,
    ) -> Result<(), AoError> {
        let method = settings.method;
        match variant {
            Variant::Ao if !self.pipelines.iter().any(|(m, _)| *m == method) => {
                let pipeline = ComputePipeline::new(gpu, method.shader())?;
                self.pipelines.push((method, pipeline));
            }
            Variant::Ao => {}
            _ if !self
                .directional
                .iter()
                .any(|(m, v, _)| (*m, *v) == (method, variant)) =>
            {
                let shader = method.variant_shader(variant).ok_or_else(|| {
                    AoError::InvalidSettings(format!("{} gives no bent normals or SSDO", method.name()))
                })?;
                let pipeline = ComputePipeline::new(gpu, shader)?;
                self.directional.push((method, variant, pipeline));
            }
            _ => {}
        }
        if settings.blur.is_some() && self.blur.is_none() {
            self.blur = Some(blur::BlurPass::new(gpu)?);
        }
        if tiles && self.tiles.is_none() {
            self.tiles = Some(TilePass::new(gpu)?);
        }
        Ok(())
    }

    /// Records AO of layer 0 of `gbuffer` (reading at most `max_layers` layers) into
    /// `targets.image`, blur included when configured, into a command buffer being recorded.
    /// The pipelines must have been prepared for `settings`; every check is made before the
    /// first command is recorded. Submits nothing.
    pub fn record(
        &self,
        rec: &mut Recorder<'_>,
        gbuffer: &GBufferView<'_>,
        camera: &Camera,
        settings: &AoSettings,
        max_layers: u32,
        targets: &TermTargets<'_>,
    ) -> Result<(), AoError> {
        settings.validate()?;
        let (width, height) = gbuffer.image_size();
        if (targets.image.width, targets.image.height) != (width, height) {
            return Err(AoError::InvalidSettings(format!(
                "AO target is {}x{}, the G-buffer's image {width}x{height}",
                targets.image.width, targets.image.height
            )));
        }
        let blur = match (&settings.blur, targets.blur_scratch, &self.blur) {
            (None, _, _) => None,
            (Some(b), Some(scratch), Some(pass)) => Some((b, scratch, pass)),
            _ => {
                return Err(AoError::InvalidSettings(
                    "a blur is configured but its scratch image or pipeline was not made".into(),
                ))
            }
        };
        let Some(first) = gbuffer.layers.first() else {
            // Nothing was peeled: the whole frame is sky, AO 1 (directional outputs 0), and no
            // kernel runs.
            rec.clear_color(targets.image, [1.0; 4]);
            for image in targets.directional.iter().flat_map(|d| d.written()) {
                rec.clear_color(image, [0.0; 4]);
            }
            return Ok(());
        };
        let normal = if settings.method.uses_normals() {
            Some(first.normal.ok_or_else(|| {
                AoError::MissingInput(format!(
                    "{} needs normals; peel with normals on",
                    settings.method.name()
                ))
            })?)
        } else {
            None
        };
        let layer_count = (gbuffer.layers.len() as u32).min(max_layers.max(1));
        let params = AoParams::for_frame(camera, width, height, layer_count, settings).in_gbuffer(gbuffer);
        let depths = layer_depth_slots(gbuffer).unwrap_or_default();
        // Tile lists only pay where there are deeper layers to leave out.
        let tiles = targets
            .tiles
            .as_ref()
            .filter(|_| settings.tiles.used(width, height, layer_count))
            .zip(self.tiles.as_ref());
        let kernel = Kernel {
            params,
            targets,
            depths: &depths,
            normal,
            size: [width, height],
        };
        let not_prepared = || AoError::InvalidSettings(format!("{} not prepared", settings.method.name()));
        match &targets.directional {
            None => {
                let pipeline = self
                    .pipelines
                    .iter()
                    .find(|(m, _)| *m == settings.method)
                    .map(|(_, p)| p)
                    .ok_or_else(not_prepared)?;
                kernel.dispatch(rec, pipeline, &(), tiles)?;
            }
            Some(d) => {
                let variant = d.variant();
                let pipeline = self
                    .directional
                    .iter()
                    .find(|(m, v, _)| (*m, *v) == (settings.method, variant))
                    .map(|(_, _, p)| p)
                    .ok_or_else(not_prepared)?;
                if tiles.is_some() {
                    // Sky-only tiles are in no tile list: their directional values must be 0.
                    for image in d.written() {
                        rec.clear_color(image, [0.0; 4]);
                    }
                }
                kernel.dispatch(rec, pipeline, &d.push, tiles)?;
            }
        }
        if let Some((b, scratch, pass)) = blur {
            let blur_targets = blur::BlurTargets {
                ao: targets.image,
                scratch,
                guard_px: gbuffer.guard_px,
                depth: first.depth,
                // The blur uses normals whenever the G-buffer has them, also for a method that
                // does not: they separate the faces of a crease that depth alone cannot.
                normal: first.normal,
            };
            pass.record(rec, &blur_targets, camera, b)?;
        }
        Ok(())
    }
}

impl Default for AoPass {
    fn default() -> Self {
        Self::new()
    }
}

/// One kernel dispatch's inputs: the parameter block, the targets, the layers.
struct Kernel<'k, 'a> {
    params: AoParams,
    targets: &'k TermTargets<'a>,
    depths: &'k [&'a Image],
    normal: Option<&'a Image>,
    size: [u32; 2],
}

impl Kernel<'_, '_> {
    /// Records the kernel over the whole image, or over the two tile lists after their
    /// classification.
    fn dispatch<P: crate::vk::GpuBlock>(
        &self,
        rec: &mut Recorder<'_>,
        pipeline: &ComputePipeline<P>,
        push: &P,
        tiles: Option<(&TileTargets<'_>, &TilePass)>,
    ) -> Result<(), AoError> {
        let targets = self.targets;
        match tiles {
            None => {
                rec.update_buffer(targets.params, self.params.to_bytes())?;
                let set = self.set(pipeline, targets.params, targets.params)?;
                rec.dispatch(pipeline, &set, push, self.size)?;
            }
            Some((tiles, classify)) => {
                let count = tiles.tile_count() as i32;
                // Tile buffer words: classification [0, n), single-layer list [n, 2n),
                // multi-layer list [2n, 3n) (src/ao/tile_classify.rs).
                let mut params = self.params;
                params.tile_list_offset = 2 * count;
                let mut single = params;
                single.layer_count = 1;
                single.deeper_layers_empty = 1;
                single.tile_list_offset = count;
                rec.update_buffer(targets.params, params.to_bytes())?;
                rec.update_buffer(tiles.single_params, single.to_bytes())?;
                classify.record(rec, targets.params, targets.image, self.depths, tiles)?;
                for (ubo, offset) in [
                    (tiles.single_params, tile_classify::DISPATCH_OFFSETS_BYTES[0]),
                    (targets.params, tile_classify::DISPATCH_OFFSETS_BYTES[1]),
                ] {
                    let set = self.set(pipeline, ubo, tiles.tiles)?;
                    rec.dispatch_indirect(pipeline, &set, push, tiles.dispatch, offset)?;
                }
            }
        }
        Ok(())
    }

    /// The kernel's bindings: parameters, output, layers, layer 0's normal (methods that read
    /// it), the tile list, then the directional variant's.
    fn set<'r, P: crate::vk::GpuBlock>(
        &'r self,
        pipeline: &ComputePipeline<P>,
        params: &'r Buffer,
        tile_list: &'r Buffer,
    ) -> Result<crate::vk::DescriptorSet<'r>, AoError> {
        let mut resources = vec![
            Bound::UniformBuffer(params),
            Bound::StorageImage(self.targets.image),
            Bound::SampledImages(self.depths),
        ];
        if let Some(n) = self.normal {
            resources.push(Bound::SampledImage(n));
        }
        resources.push(Bound::StorageBuffer(tile_list));
        if let Some(d) = &self.targets.directional {
            d.bindings(&mut resources);
        }
        Ok(pipeline.descriptor_set(&resources)?)
    }
}

/// The G-buffer's depth layers for the kernels' `layer_depth[MAX_LAYERS]` array: slots past
/// the peeled layers are bound to layer 0 (valid descriptors the kernels never read, since they
/// stop at `layer_count`). `None` when nothing was peeled.
pub(crate) fn layer_depth_slots<'a>(gbuffer: &GBufferView<'a>) -> Option<Vec<&'a Image>> {
    let first = gbuffer.layers.first()?;
    Some(
        (0..MAX_LAYERS as usize)
            .map(|k| gbuffer.layers.get(k).unwrap_or(first).depth)
            .collect(),
    )
}
