//! [`AoPipeline`]: the one object that turns a frame's input into ambient occlusion, for the
//! crate's own scenes and for engines alike.
//!
//! A [`PipelineDesc`] says what the frames are: the input (an engine's depth buffer with
//! optional normals, vertex and index buffers to depth-peel into K layers, or a layered
//! G-buffer the caller made), the method and its settings, full or dual resolution, the
//! temporal filter, where k_A goes (the crate's own R32F image, or stored or multiplied into
//! an engine image), and the bent normals and SSDO radiance besides it ([`Outputs`], each also
//! into an engine image if asked). The pipeline plans the frame from it ([`AoPipeline::plan`]: every
//! pass it will record, every resource with its bytes, what it leaves out and why), allocates
//! exactly what the plan lists, and records frames into a command buffer it is given: it
//! submits nothing unless asked ([`AoPipeline::render`]).
//!
//! Frames in flight: frame `n` may be recorded once frame `n - frames_in_flight` has finished
//! on the GPU, and command buffers are submitted to one queue in recording order. Frames
//! recorded into one command buffer are in flight together: with a peel, recording more than
//! `frames_in_flight` of them before a submission reads coverage the GPU has not written yet, so
//! a peel's layer count then follows older frames. Resources
//! that a change of plan retires (the scene lost a layer) are freed only after the frames that
//! may use them. [`AoPipeline::resize`] and [`AoPipeline::reconfigure`] need the GPU to be done
//! with every recorded frame, like dropping the pipeline.

mod checks;
mod directional;
pub(crate) mod generator;
pub(crate) mod graph;
mod record;
mod resources;

pub use directional::{EngineOutputImages, EngineOutputs, Outputs, UnknownOutput};
pub use generator::{FragmentOverflow, FrameGenerator};
pub use graph::LeftOut;
pub use resources::{BufferDecl, ImageDecl, Lifetime};

use crate::ao::{AoError, AoPass, AoSettings, BlurSettings};
use crate::camera::Camera;
use crate::dual::{DualPass, DualSettings};
use crate::engine::{AoOutputPass, DepthImport, DirectionalOutputPass, NormalsDesc, OutputMode, SurfaceDesc};
use crate::peel::{
    DepthPeeler, FragmentPeeler, GBufferView, LayerGenerator, PeelError, PeelGeometry, PeelSettings,
    VertexLayout, MAX_LAYERS,
};
use crate::plan::FramePlan;
use crate::temporal::{TemporalPass, TemporalSettings};
use crate::vk::ash::vk;
use crate::vk::{Buffer, ExternalState, Gpu, GpuTimer, Image, Recorder, VkError};
use std::fmt;

/// Full resolution, or dual (the large radius at half resolution, a small radius at full).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
// `{"mode": "full"}` or `{"mode": "dual", ...its settings}`: the mode is a field like any other.
#[cfg_attr(feature = "serde", serde(tag = "mode", rename_all = "kebab-case"))]
pub enum Resolution {
    Full,
    Dual(DualSettings),
    /// Dual resolution where it pays, full resolution elsewhere: dual when the image's smaller
    /// side is at least [`DUAL_MIN_SIDE_PX`] (see [`Resolution::resolve`]). The plan shows which
    /// one the frame runs and, for full, why dual was left out.
    Auto(DualSettings),
}

/// The smallest image side at which [`Resolution::Auto`] picks dual resolution. Below it the
/// half-resolution grid no longer resolves the small occluders within the radius. Measured on
/// the corpus's tuning scenes (preset high, K = 4, 512-ray reference; dual/full RMSE, geometric
/// mean over cameras, and the worst family): hbao 1.23 / 1.14 at 160x120 / 320x240 (worst
/// family clutter 1.58, city 1.28), 1.03 at 640x480 on the clutter, interior and terrain
/// scenes measured before the choice (worst 1.06); gtao 1.21 / 1.10 / 0.97, ssao-normal
/// 1.16 / 1.06 / 0.93. The tuning city scenes, measured at 640x480 after it, lose 1.29x
/// there: a rule on the image side is too permissive for wide views of large blocks (see
/// docs/accuracy.md).
pub const DUAL_MIN_SIDE_PX: u32 = 480;

impl Resolution {
    /// Dual resolution with the crate's defaults, whose combination rule was chosen by measured
    /// error (see [`crate::dual::Combine`]).
    pub fn dual() -> Self {
        Resolution::Dual(DualSettings::default())
    }

    /// Dual resolution with the crate's defaults where it pays ([`Resolution::Auto`]).
    pub fn auto() -> Self {
        Resolution::Auto(DualSettings::default())
    }

    /// The command-line name: `full`, `dual` or `auto`.
    pub fn name(&self) -> &'static str {
        match self {
            Resolution::Full => "full",
            Resolution::Dual(_) => "dual",
            Resolution::Auto(_) => "auto",
        }
    }

    /// Whether this is an explicit dual request (what `Auto` runs depends on the size: see
    /// [`Resolution::resolve`]).
    pub fn is_dual(&self) -> bool {
        matches!(self, Resolution::Dual(_))
    }

    /// What a `width` x `height` frame runs: `Full` and `Dual` as asked (an explicit request
    /// is honoured at any size), `Auto` as dual from [`DUAL_MIN_SIDE_PX`] up, full below.
    pub fn resolve(&self, width: u32, height: u32) -> Resolution {
        match *self {
            Resolution::Auto(d) if width.min(height) >= DUAL_MIN_SIDE_PX => Resolution::Dual(d),
            Resolution::Auto(_) => Resolution::Full,
            other => other,
        }
    }
}

/// A border of the G-buffer beyond the visible frame, so that occluders within the radius but
/// just off screen are seen. Every layer is rendered into it with the projection widened so
/// that each visible pixel keeps its ray; AO is computed for the visible pixels only, and
/// every output keeps the visible size.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum GuardBand {
    /// No border: what the frame does not show never occludes.
    #[default]
    Off,
    /// This many pixels on every side (rounded up to an even count, so that the
    /// half-resolution G-buffer of dual resolution has a whole border too).
    Px(u32),
    /// [`GUARD_BAND_AUTO_FRACTION`] of the image's smaller side, at most the kernels' radius
    /// clamp in pixels (no sample reaches farther).
    Auto,
}

/// The share of the image's smaller side an automatic guard band takes. Measured on the
/// corpus's tuning scenes (hbao and gtao high, K = 4, 192x144, every camera): RMSE 0.80x
/// without a band at 0.1, 0.73x at 0.2, 0.70x at 0.3, 0.67x at 0.5, for a G-buffer 1.23x,
/// 1.47x, 1.58x, 2.09x as costly (frame 1.04x to 1.21x); past 0.2 each step buys less error for
/// more time and memory (see docs/guard-band.md).
pub const GUARD_BAND_AUTO_FRACTION: f32 = 0.2;

impl GuardBand {
    /// Pixels on each side for a `width` x `height` image and these AO settings.
    pub fn px(&self, width: u32, height: u32, ao: &AoSettings) -> u32 {
        let px = match *self {
            GuardBand::Off => 0,
            GuardBand::Px(n) => n,
            GuardBand::Auto => {
                let side = width.min(height) as f32;
                (GUARD_BAND_AUTO_FRACTION * side).min(ao.radius_px_max).ceil() as u32
            }
        };
        px.div_ceil(2) * 2
    }
}

/// What the frames read.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "kebab-case"))]
pub enum InputDesc {
    /// An engine's hardware depth buffer, optionally with its normals (without, they are
    /// reconstructed from depth): one layer, imported every frame.
    Depth {
        /// `D32_SFLOAT`, `D24_UNORM_S8_UINT` or `D16_UNORM`.
        #[cfg_attr(feature = "serde", serde(serialize_with = "crate::vk::names::format"))]
        format: vk::Format,
        normals: Option<NormalsDesc>,
        /// The engine's albedo (and direct light) for SSDO; read only when SSDO is on.
        surface: Option<SurfaceDesc>,
    },
    /// Vertex and index buffers (an engine's, or a crate mesh's in [`VertexLayout::CRATE`])
    /// depth-peeled into up to `peel.max_layers` layers. The layer count follows the scene:
    /// all layers in the first frame, then those that had coverage plus one probe layer.
    Peel {
        peel: PeelSettings,
        layout: VertexLayout,
    },
    /// A layered G-buffer the caller made in the crate's layer format (R32F signed linear
    /// depth, RG16F octahedral normals on layer 0 when `normals`), up to `max_layers` layers.
    Layers { max_layers: u32, normals: bool },
}

/// Where k_A goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum OutputDesc {
    /// Only the crate's own R32F image ([`AoPipeline::ao_image`]).
    Own,
    /// Also into an engine image of `format`, stored or multiplied in.
    Engine {
        #[cfg_attr(feature = "serde", serde(serialize_with = "crate::vk::names::format"))]
        format: vk::Format,
        mode: OutputMode,
    },
}

/// Everything the pipeline is made for.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct PipelineDesc {
    /// Size of the frame in pixels (input, AO and output alike).
    pub width: u32,
    pub height: u32,
    pub input: InputDesc,
    /// Method, preset, radius, blur, tile lists (see [`AoSettings`]).
    pub ao: AoSettings,
    pub resolution: Resolution,
    /// `Some` filters the AO over time (the pipeline remembers the last frame's camera).
    pub temporal: Option<TemporalSettings>,
    pub output: OutputDesc,
    /// Frames the caller records ahead of the GPU, 1..=[`MAX_FRAMES_IN_FLIGHT`].
    pub frames_in_flight: u32,
    /// The G-buffer's border beyond the frame (none for an engine depth buffer, which has no
    /// pixels beyond it).
    pub guard_band: GuardBand,
    /// Bent normals and SSDO besides k_A, and the lighting of SSDO.
    pub outputs: Outputs,
}

/// The most frames in flight: beyond this an engine has a queue far deeper than the usual 2-3
/// frames, and the layer count would follow the scene more than 8 frames late.
pub const MAX_FRAMES_IN_FLIGHT: u32 = 8;

impl PipelineDesc {
    /// Frames of the crate's own meshes: `layers` layers peeled (normals where the method
    /// reads them), full resolution, no temporal filter, the crate's own output, one frame in
    /// flight.
    pub fn for_mesh(width: u32, height: u32, ao: AoSettings, layers: u32) -> Self {
        Self {
            width,
            height,
            input: InputDesc::Peel {
                peel: PeelSettings {
                    max_layers: layers,
                    // A method without normals gets a G-buffer without them: the peel is
                    // cheaper, and that saving belongs to the method.
                    normals: ao.method.uses_normals(),
                    ..PeelSettings::default()
                },
                layout: VertexLayout::CRATE,
            },
            ao,
            resolution: Resolution::Full,
            temporal: None,
            output: OutputDesc::Own,
            frames_in_flight: 1,
            guard_band: GuardBand::Off,
            outputs: Outputs::default(),
        }
    }

    /// The resolution the frames run: [`Resolution::resolve`] at this size.
    pub fn resolved_resolution(&self) -> Resolution {
        self.resolution.resolve(self.width, self.height)
    }

    /// Pixels of G-buffer beyond the frame on each side.
    pub fn guard_px(&self) -> u32 {
        match self.input {
            InputDesc::Depth { .. } => 0,
            _ => self.guard_band.px(self.width, self.height, &self.ao),
        }
    }

    /// Size of the G-buffer's layers: the frame and its guard band.
    pub fn gbuffer_size(&self) -> (u32, u32) {
        let g = 2 * self.guard_px();
        (self.width + g, self.height + g)
    }

    /// The most layers a frame can have.
    pub fn max_layers(&self) -> u32 {
        match self.input {
            InputDesc::Depth { .. } => 1,
            InputDesc::Peel { peel, .. } => peel.max_layers,
            InputDesc::Layers { max_layers, .. } => max_layers,
        }
    }

    /// Refuses what no frame could run: a zero size, settings out of range, a method that needs
    /// normals from an input without them, a layer or frames-in-flight count out of range.
    pub fn validate(&self) -> Result<(), PipelineError> {
        let bad = |m: String| Err(PipelineError::InvalidDesc(m));
        if self.width == 0 || self.height == 0 {
            return bad(format!(
                "size {}x{} px has a zero dimension",
                self.width, self.height
            ));
        }
        self.ao.validate()?;
        if let Resolution::Dual(d) | Resolution::Auto(d) = &self.resolution {
            d.validate()?;
            d.large_settings(&self.ao).validate()?;
            d.small_settings(&self.ao).validate()?;
        }
        if let Some(t) = &self.temporal {
            t.validate()?;
        }
        if !(1..=MAX_FRAMES_IN_FLIGHT).contains(&self.frames_in_flight) {
            return bad(format!(
                "frames_in_flight {} outside 1..={MAX_FRAMES_IN_FLIGHT}",
                self.frames_in_flight
            ));
        }
        if !(1..=MAX_LAYERS).contains(&self.max_layers()) {
            return bad(format!("{} layers outside 1..={MAX_LAYERS}", self.max_layers()));
        }
        if self.ao.method.uses_normals() && !graph::has_normals(self) {
            return bad(format!(
                "{} needs normals, but the input has none",
                self.ao.method.name()
            ));
        }
        if let InputDesc::Peel { peel, .. } = &self.input {
            let (w, h) = self.gbuffer_size();
            crate::peel::validate(peel, w, h)?;
        }
        if directional::ssdo_active(self) {
            match self.input {
                InputDesc::Peel { layout, .. } if layout.albedo.is_some() => {}
                InputDesc::Depth { surface: Some(_), .. } => {}
                InputDesc::Depth { surface: None, .. } => {
                    return bad(
                        "SSDO over an engine depth buffer reads the engine's albedo: give `surface`".into(),
                    )
                }
                _ => {
                    return bad(
                        "SSDO reads every layer's albedo, which only a peel of vertices with albedo writes"
                            .into(),
                    )
                }
            }
            if let Err(field) = self.outputs.lighting.validate() {
                return bad(format!("lighting: {} is unusable", field.name()));
            }
        }
        directional::validate_engine_outputs(self).or_else(bad)?;
        Ok(())
    }
}

/// One of the engine's images for one frame, with the state the engine leaves it in before the
/// crate's commands and the state the crate is to leave it in after them.
#[derive(Clone, Copy)]
pub struct EngineImage<'a> {
    /// Wrapped once with [`Image::from_external`] (or any image of the context).
    pub image: &'a Image,
    /// Layout, stage and access of the engine's last use before the crate's commands.
    pub before: ExternalState,
    /// Layout, stage and access of the engine's next use after them (the crate's commands end
    /// with the barrier to it).
    pub after: ExternalState,
}

/// An engine's surface images of one frame ([`SurfaceDesc`]), the frame's size.
#[derive(Clone, Copy)]
pub struct SurfaceImages<'a> {
    pub albedo: EngineImage<'a>,
    /// Exactly when the description's `direct_light` names a format.
    pub direct_light: Option<EngineImage<'a>>,
}

/// This frame's input, of the kind the pipeline was made for.
#[derive(Clone, Copy)]
pub enum Source<'a> {
    /// [`InputDesc::Depth`]: the engine's depth, and its normals exactly when the description
    /// has them.
    Depth {
        depth: EngineImage<'a>,
        normals: Option<EngineImage<'a>>,
        /// The albedo and direct light, exactly as the description's `surface` names them.
        surface: Option<SurfaceImages<'a>>,
    },
    /// [`InputDesc::Peel`]: the buffers, layout, index type and draws with their transforms.
    Geometry(PeelGeometry<'a>),
    /// [`InputDesc::Layers`]: the caller's layers, in the crate's layer format.
    Layers(&'a GBufferView<'a>),
}

/// How a timer given with a frame is filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Timing {
    /// One region per stage: `gbuffer`, `ao`, `temporal`, `output` (those the frame has).
    Stages,
    /// One region per pass, named as in the plan.
    Passes,
}

/// Everything one frame needs.
#[derive(Clone, Copy)]
pub struct FrameInputs<'a> {
    /// This frame's view and projection (any supported projection). The temporal filter
    /// reprojects the last frame's AO with the last recorded frame's camera.
    pub camera: &'a Camera,
    pub source: Source<'a>,
    /// The engine image k_A goes into, exactly when the output is [`OutputDesc::Engine`].
    pub output: Option<EngineImage<'a>>,
    /// The engine images bent normals and SSDO go into, exactly those of
    /// [`Outputs::engine`].
    pub directional_outputs: EngineOutputImages<'a>,
    /// Forget the temporal history (a camera cut): this frame is its own AO.
    pub camera_cut: bool,
    /// GPU timestamps of this frame's work; the timer needs room for its regions.
    pub timer: Option<(&'a GpuTimer, Timing)>,
}

impl<'a> FrameInputs<'a> {
    /// A frame of `source` seen by `camera`, into the crate's own image, untimed.
    pub fn new(camera: &'a Camera, source: Source<'a>) -> Self {
        Self {
            camera,
            source,
            output: None,
            directional_outputs: EngineOutputImages::default(),
            camera_cut: false,
            timer: None,
        }
    }
}

/// What one recorded frame did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordedFrame {
    /// Frame number (0 for the first record since the pipeline was made or resized).
    pub frame: u64,
    /// G-buffer layers the frame recorded (peel: its last may be the empty probe).
    pub layers: u32,
}

/// What the pipeline refuses, and why.
#[derive(Debug)]
#[non_exhaustive]
pub enum PipelineError {
    Vk(VkError),
    /// Settings the AO passes refuse.
    Ao(AoError),
    /// The peel's input (buffers, layout, draws) or settings.
    Peel(PeelError),
    /// A description no frame could run.
    InvalidDesc(String),
    /// An image's size differs from the pipeline's.
    SizeMismatch {
        image: &'static str,
        expected_px: (u32, u32),
        found_px: (u32, u32),
    },
    /// An image's format differs from the one the pipeline was made for.
    FormatMismatch {
        image: &'static str,
        expected: vk::Format,
        found: vk::Format,
    },
    /// Frame inputs that do not fit the description (a source of another kind, normals given
    /// or missing, an output missing, an `UNDEFINED` before-layout where contents are needed).
    InvalidInput(String),
}

impl fmt::Display for PipelineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PipelineError::Vk(e) => write!(f, "AO pipeline: {e}"),
            PipelineError::Ao(e) => write!(f, "AO pipeline: {e}"),
            PipelineError::Peel(e) => write!(f, "AO pipeline: {e}"),
            PipelineError::InvalidDesc(m) => write!(f, "AO pipeline: invalid description: {m}"),
            PipelineError::SizeMismatch {
                image,
                expected_px,
                found_px,
            } => write!(
                f,
                "AO pipeline: {image} is {}x{} px, the pipeline {}x{} px",
                found_px.0, found_px.1, expected_px.0, expected_px.1
            ),
            PipelineError::FormatMismatch {
                image,
                expected,
                found,
            } => write!(
                f,
                "AO pipeline: {image} has format {found:?}, the pipeline was made for {expected:?}"
            ),
            PipelineError::InvalidInput(m) => write!(f, "AO pipeline: {m}"),
        }
    }
}

impl std::error::Error for PipelineError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PipelineError::Vk(e) => Some(e),
            PipelineError::Ao(e) => Some(e),
            PipelineError::Peel(e) => Some(e),
            _ => None,
        }
    }
}

impl From<VkError> for PipelineError {
    fn from(e: VkError) -> Self {
        PipelineError::Vk(e)
    }
}

impl From<AoError> for PipelineError {
    fn from(e: AoError) -> Self {
        match e {
            AoError::Vk(v) => PipelineError::Vk(v),
            other => PipelineError::Ao(other),
        }
    }
}

impl From<PeelError> for PipelineError {
    fn from(e: PeelError) -> Self {
        match e {
            PeelError::Vk(v) => PipelineError::Vk(v),
            other => PipelineError::Peel(other),
        }
    }
}

/// The Vulkan pipelines a description needs, made once and kept across reconfigurations.
struct Passes {
    import: Option<DepthImport>,
    peeler: Option<DepthPeeler>,
    fragments: Option<FragmentPeeler>,
    ao: AoPass,
    dual: Option<DualPass>,
    temporal: Option<TemporalPass>,
    output: Option<AoOutputPass>,
    /// One per directional output that goes into an engine image.
    directional_outputs: Vec<DirectionalOutputPass>,
}

/// One coverage buffer's state: the frame that last used it and how many layers it recorded.
#[derive(Clone, Debug, Default)]
struct CoverageSlot {
    recorded: Option<(u64, u32)>,
    /// The layer generator of that frame (whether it counted and stored, and the capacity).
    generator: Option<FrameGenerator>,
}

/// State carried from frame to frame.
#[derive(Clone, Default)]
struct FrameState {
    /// Frames recorded since the pipeline was made or resized.
    frames: u64,
    /// The layers the next frame records: for a peel from the newest coverage read back, for
    /// engine layers the last frame's count.
    layers_next: u32,
    coverage_slots: Vec<CoverageSlot>,
    /// The newest counts read back, and the frame they are of.
    coverage_px: Option<Vec<u64>>,
    coverage_frame: Option<u64>,
    /// What the newest counts read back tell of the fragments.
    fragments: generator::FragmentState,
    /// Temporal: the history slot the last frame wrote, and the camera it was seen with
    /// (`None`: no valid history).
    latest_slot: usize,
    history_camera: Option<Camera>,
    /// Frames blended into the history since it was last reset.
    history_frames: u32,
}

/// Ambient occlusion for a stream of frames; see the module documentation.
pub struct AoPipeline {
    gpu: Gpu,
    desc: PipelineDesc,
    passes: Passes,
    resources: resources::Resources,
    /// The graph the resources were made for (the last recorded frame's).
    graph: graph::FrameGraph,
    state: FrameState,
}

impl AoPipeline {
    /// Creates the Vulkan pipelines the description needs and the resources of its first frame.
    /// Refuses an invalid description ([`PipelineError::InvalidDesc`], [`PipelineError::Ao`]),
    /// a format the crate does not accept or the device cannot use that way
    /// ([`VkError::UnsupportedFormat`]), a vertex layout the peel cannot read.
    pub fn new(gpu: &Gpu, desc: &PipelineDesc) -> Result<Self, PipelineError> {
        desc.validate()?;
        checks::check_desc_formats(gpu, desc)?;
        if let InputDesc::Peel { peel, .. } = &desc.input {
            let (w, h) = desc.gbuffer_size();
            crate::peel::check_size(gpu, peel, w, h)?;
        }
        let mut passes = Passes {
            import: None,
            peeler: None,
            fragments: None,
            ao: AoPass::new(),
            dual: None,
            temporal: None,
            output: None,
            directional_outputs: Vec::new(),
        };
        prepare(gpu, desc, &mut passes)?;
        let state = FrameState {
            layers_next: desc.max_layers(),
            coverage_slots: vec![CoverageSlot::default(); desc.frames_in_flight as usize],
            ..FrameState::default()
        };
        let graph = graph::build(desc, state.layers_next, &next_generator(gpu, desc, &state));
        let mut resources = resources::Resources::default();
        resources.sync(gpu, &graph.decls, 0, desc.frames_in_flight)?;
        Ok(Self {
            gpu: gpu.clone(),
            desc: *desc,
            passes,
            resources,
            graph,
            state,
        })
    }

    /// What the pipeline is made for now.
    pub fn desc(&self) -> &PipelineDesc {
        &self.desc
    }

    /// The plan of the next frame: the passes it will record, the resources it will hold with
    /// their bytes, and what it leaves out and why. For a peel, the layer count is the one the
    /// coverage read back so far asks for.
    pub fn plan(&self) -> FramePlan {
        let generator = next_generator(&self.gpu, &self.desc, &self.state);
        let graph = graph::build(&self.desc, self.state.layers_next, &generator);
        FramePlan::from_graph(&self.desc, &graph)
    }

    /// The plan of the first frame of `desc`, before anything exists (nothing known of the
    /// scene: every layer the description allows).
    pub fn plan_for(desc: &PipelineDesc) -> Result<FramePlan, PipelineError> {
        desc.validate()?;
        Ok(FramePlan::from_graph(
            desc,
            &graph::build(
                desc,
                desc.max_layers(),
                &generator::choose(desc, desc.max_layers(), &Default::default(), u64::MAX),
            ),
        ))
    }

    /// The crate's R32F k_A image of the last recorded frame (row 0 at the top): the filtered
    /// result with temporal filtering. It is left in `SHADER_READ_ONLY_OPTIMAL` or `GENERAL`;
    /// engines that sample it themselves declare that use with [`Recorder::declare`].
    pub fn ao_image(&self) -> &Image {
        self.resources.image(record::final_ao(&self.graph, &self.state))
    }

    /// The view-space bent normals of the last recorded frame (RGBA16F: xyz the unit vector,
    /// w the length of the mean unoccluded direction; sky 0), where [`Outputs`] asks for them
    /// and the method gives them.
    pub fn bent_normal_image(&self) -> Option<&Image> {
        self.graph.directional.bent.map(|id| self.resources.image(id))
    }

    /// The SSDO radiance `L_ssdo` of the last recorded frame (RGBA16F, rgb linear; sky 0).
    pub fn ssdo_image(&self) -> Option<&Image> {
        self.graph.directional.ssdo.map(|id| self.resources.image(id))
    }

    /// Layer 0's unshadowed direct light of the last recorded frame (RGBA16F; sky 0), written
    /// with SSDO.
    pub fn direct_light_image(&self) -> Option<&Image> {
        self.graph.directional.direct.map(|id| self.resources.image(id))
    }

    /// The AO of the last recorded frame before the temporal filter (the same image as
    /// [`AoPipeline::ao_image`] without one).
    pub fn unfiltered_ao_image(&self) -> &Image {
        self.resources.image(self.graph.ao)
    }

    /// The crate's own layers of the last recorded frame (peel: its last may be the empty
    /// probe; depth import: layer 0); empty for a caller's G-buffer.
    pub fn gbuffer(&self) -> GBufferView<'_> {
        record::gbuffer_view(&self.desc, &self.graph, &self.resources)
    }

    /// Covered pixels per recorded layer of the newest frame whose counts were read back
    /// (`frames_in_flight` frames before the latest); `None` before any was.
    pub fn coverage_px(&self) -> Option<&[u64]> {
        self.state.coverage_px.as_deref()
    }

    /// The newest frame read back whose fragments outgrew its store (those pixels were left
    /// empty; [`AoPipeline::render`] records such a frame again by peeling).
    pub fn fragment_overflow(&self) -> Option<FragmentOverflow> {
        self.state.fragments.overflow
    }

    /// Fragments of the newest frame read back that counted them (the depth complexity the
    /// generator's choice and the store's size follow), `None` before any did.
    pub fn fragments_counted(&self) -> Option<u64> {
        self.state.fragments.total
    }

    /// The layer generator of the last recorded frame, and why (`None` unless peeled).
    pub fn generator(&self) -> Option<&FrameGenerator> {
        self.graph.generator.as_ref()
    }

    /// Layers the next frame will record (peel), as far as the coverage read back tells.
    pub fn layers_next(&self) -> u32 {
        self.state.layers_next
    }

    /// Whether a temporal history exists (false before the first frame, after a camera cut or
    /// a resize).
    pub fn has_history(&self) -> bool {
        self.state.history_camera.is_some()
    }

    /// The image the plan of the last recorded frame lists under `name` (a
    /// [`PlannedImage`](crate::plan::PlannedImage)'s name, e.g. `half depth layer 0`), to read
    /// an intermediate result back; `None` where that frame holds no such image.
    pub fn planned_image(&self, name: &str) -> Option<&Image> {
        self.resources.image_named(name)
    }

    /// The buffer the plan of the last recorded frame lists under `name` (e.g. `ao tile
    /// dispatch`); `None` where that frame holds no such buffer.
    pub fn planned_buffer(&self, name: &str) -> Option<&Buffer> {
        self.resources.buffer_named(name)
    }

    /// Device memory of the resources the current frame holds.
    pub fn bytes(&self) -> u64 {
        self.resources.bytes()
    }

    /// Records one frame into the engine's command buffer `cmd`.
    ///
    /// # Safety
    /// As for [`Recorder::external`]: `cmd` is a primary command buffer of the pipeline's
    /// device in the recording state, outside any rendering; every image and buffer in
    /// `frame` and the pipeline stay alive until the GPU has executed `cmd`.
    pub unsafe fn record(
        &mut self,
        cmd: vk::CommandBuffer,
        frame: &FrameInputs<'_>,
    ) -> Result<RecordedFrame, PipelineError> {
        let gpu = self.gpu.clone();
        // SAFETY: forwarded to the caller (see above).
        let mut rec = unsafe { Recorder::external(&gpu, cmd) };
        self.record_with(&mut rec, frame)
    }

    /// As [`AoPipeline::record`], into a [`Recorder`] (for example one of
    /// [`Gpu::submit_once`]). Every check is made before the first command is recorded, so a
    /// refusal leaves the command buffer untouched.
    pub fn record_with(
        &mut self,
        rec: &mut Recorder<'_>,
        frame: &FrameInputs<'_>,
    ) -> Result<RecordedFrame, PipelineError> {
        checks::check_frame(&self.desc, frame)?;
        if let Source::Geometry(g) = &frame.source {
            g.validate(&self.gpu)?;
        }
        record::record_frame(
            &self.gpu,
            rec,
            &self.desc,
            &self.passes,
            &mut self.resources,
            &mut self.graph,
            &mut self.state,
            frame,
        )
    }

    /// Records one frame into a command buffer of the crate's own, submits it and waits: the
    /// form for tools and tests that own the queue. Afterwards [`AoPipeline::coverage_px`]
    /// holds this frame's counts.
    pub fn render(&mut self, frame: &FrameInputs<'_>) -> Result<RecordedFrame, PipelineError> {
        let recorded = self.render_once(frame)?;
        if self
            .state
            .fragments
            .overflow
            .is_some_and(|o| o.frame == recorded.frame)
        {
            // Its fragments outgrew the store: peel it again, so what is returned is right
            // (the next frames get a store sized from its count).
            self.state.fragments.force_peel = true;
            let again = self.render_once(frame);
            self.state.fragments.force_peel = false;
            return again;
        }
        Ok(recorded)
    }

    fn render_once(&mut self, frame: &FrameInputs<'_>) -> Result<RecordedFrame, PipelineError> {
        let gpu = self.gpu.clone();
        let recorded = gpu.submit_with(|rec| self.record_with(rec, frame))?;
        // The wait covered every frame submitted before this one on the queue too.
        self.resources.free_retired();
        record::read_finished_coverage(&self.desc, &self.graph, &self.resources, &mut self.state)?;
        Ok(recorded)
    }

    /// A new size: every resource is replaced and the layer count and history start again.
    /// The GPU must be done with the frames recorded so far. A refused size keeps the old one.
    pub fn resize(&mut self, width: u32, height: u32) -> Result<(), PipelineError> {
        let desc = PipelineDesc {
            width,
            height,
            ..self.desc
        };
        self.replace(desc)
    }

    /// New settings of any kind (method, preset, radius, blur, tiles, layers, resolution,
    /// temporal filter, output, input): the pipelines it lacks are made, the resources follow
    /// the new plan, the history is kept where its images stay. The GPU must be done with the
    /// frames recorded so far. Refused settings keep the old ones.
    pub fn reconfigure(&mut self, desc: &PipelineDesc) -> Result<(), PipelineError> {
        self.replace(*desc)
    }

    /// Only the AO settings (the common case of a settings menu).
    pub fn set_ao(&mut self, ao: &AoSettings) -> Result<(), PipelineError> {
        self.replace(PipelineDesc { ao: *ao, ..self.desc })
    }

    /// Only the blur.
    pub fn set_blur(&mut self, blur: Option<BlurSettings>) -> Result<(), PipelineError> {
        let ao = AoSettings { blur, ..self.desc.ao };
        self.set_ao(&ao)
    }

    fn replace(&mut self, desc: PipelineDesc) -> Result<(), PipelineError> {
        desc.validate()?;
        checks::check_desc_formats(&self.gpu, &desc)?;
        if let InputDesc::Peel { peel, .. } = &desc.input {
            let (w, h) = desc.gbuffer_size();
            crate::peel::check_size(&self.gpu, peel, w, h)?;
        }
        prepare(&self.gpu, &desc, &mut self.passes)?;
        let resized = (desc.width, desc.height, desc.guard_px())
            != (self.desc.width, self.desc.height, self.desc.guard_px());
        let input_changed =
            desc.input != self.desc.input || desc.frames_in_flight != self.desc.frames_in_flight;
        let mut state = FrameState {
            layers_next: self.state.layers_next.min(desc.max_layers()),
            ..self.state.clone()
        };
        if resized || input_changed {
            state = FrameState {
                layers_next: desc.max_layers(),
                coverage_slots: vec![CoverageSlot::default(); desc.frames_in_flight as usize],
                ..FrameState::default()
            };
        }
        let graph = graph::build(
            &desc,
            state.layers_next,
            &next_generator(&self.gpu, &desc, &state),
        );
        if resized || input_changed {
            // Nothing of the old set survives: free it first, so the peak is one set (the GPU
            // is done with it, as the caller promised).
            self.resources.clear();
        }
        if let Err(e) = self.resources.sync(&self.gpu, &graph.decls, state.frames, 1) {
            // Put the old frame back (a no-op unless it was freed above); it fitted before.
            self.resources
                .sync(&self.gpu, &self.graph.decls, self.state.frames, 1)?;
            return Err(e.into());
        }
        // The GPU is done with every recorded frame (the caller's promise).
        self.resources.free_retired();
        if desc.temporal.is_none() || self.graph.history.is_none() {
            state.history_camera = None;
            state.history_frames = 0;
        }
        self.desc = desc;
        self.graph = graph;
        self.state = state;
        Ok(())
    }
}

/// The layer generator of the next frame of `desc`, from what `state` has read back.
fn next_generator(gpu: &Gpu, desc: &PipelineDesc, state: &FrameState) -> FrameGenerator {
    let range = gpu.properties().limits.max_storage_buffer_range as u64;
    generator::choose(desc, state.layers_next, &state.fragments, range)
}

/// Makes the Vulkan pipelines `desc` needs that `passes` lacks.
fn prepare(gpu: &Gpu, desc: &PipelineDesc, passes: &mut Passes) -> Result<(), PipelineError> {
    match desc.input {
        InputDesc::Depth { .. } if passes.import.is_none() => passes.import = Some(DepthImport::new(gpu)?),
        InputDesc::Peel { layout, .. } if passes.peeler.as_ref().is_none_or(|p| *p.layout() != layout) => {
            passes.peeler = Some(DepthPeeler::for_layout(gpu, &layout)?)
        }
        _ => {}
    }
    if let InputDesc::Peel { peel, layout } = desc.input {
        if peel.generator != LayerGenerator::Peel
            && passes.fragments.as_ref().is_none_or(|p| *p.layout() != layout)
        {
            passes.fragments = Some(FragmentPeeler::for_layout(gpu, &layout)?);
        }
    }
    let ssdo = directional::ssdo_active(desc);
    if ssdo {
        if let Some(peeler) = passes.peeler.as_mut() {
            peeler.prepare_albedo(gpu)?;
        }
    }
    let variant = match (directional::active(desc), ssdo) {
        (false, _) => crate::ao::Variant::Ao,
        (true, false) => crate::ao::Variant::BentNormals,
        (true, true) => crate::ao::Variant::Ssdo,
    };
    // Tile lists are prepared for every layer count the frames may reach.
    let tiles = |ao: &AoSettings, w: u32, h: u32| ao.tiles.used(w, h, desc.max_layers());
    passes
        .ao
        .prepare_variant(gpu, &desc.ao, tiles(&desc.ao, desc.width, desc.height), variant)?;
    if let Resolution::Dual(d) = desc.resolved_resolution() {
        let (hw, hh) = (
            crate::dual::half_size(desc.width),
            crate::dual::half_size(desc.height),
        );
        passes
            .ao
            .prepare_variant(gpu, &d.large_settings(&desc.ao), tiles(&desc.ao, hw, hh), variant)?;
        passes.ao.prepare_variant(
            gpu,
            &d.small_settings(&desc.ao),
            tiles(&desc.ao, desc.width, desc.height),
            variant,
        )?;
        if passes.dual.is_none() {
            passes.dual = Some(DualPass::new(gpu)?);
        }
        if let (true, Some(dual)) = (directional::active(desc), passes.dual.as_mut()) {
            dual.prepare_directional(gpu)?;
        }
    }
    if desc.temporal.is_some() && passes.temporal.is_none() {
        passes.temporal = Some(TemporalPass::new(gpu)?);
    }
    if let OutputDesc::Engine { format, mode } = desc.output {
        if passes
            .output
            .as_ref()
            .is_none_or(|o| o.format() != format || o.mode() != mode)
        {
            passes.output = Some(AoOutputPass::new(gpu, format, mode)?);
        }
    }
    for (output, target) in desc.outputs.engine.targets() {
        let made = passes
            .directional_outputs
            .iter()
            .any(|p| p.made_for() == (output, target));
        if !made {
            passes
                .directional_outputs
                .push(DirectionalOutputPass::new(gpu, output, target)?);
        }
    }
    Ok(())
}
