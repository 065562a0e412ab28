//! The frame plan (DESIGN.md §6): what a frame will record and allocate, derived from the
//! settings and what the scene showed last frame, before anything is allocated — and what is
//! left out, with the reason.
//!
//! The passes allocate exactly the images listed here (`tests/plan.rs` checks the bytes against
//! the allocator), so the plan is also the memory report of the benchmark and `render`.

use crate::ao::{AoMethod, AoSettings};
use crate::dual::{half_size, DualSettings};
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
        match r.resolution {
            Resolution::Full => {
                plan.pass("ao", ao_shader, (w, h), 1);
                plan.image("ao", vk::Format::R32_SFLOAT, w, h, "ao", false);
                plan.left_out.push(LeftOut {
                    what: "half-resolution targets".into(),
                    why: "dual resolution is off".into(),
                });
            }
            Resolution::Dual(_) => {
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
                plan.pass("ao (large radius, half resolution)", ao_shader, (hw, hh), 1);
                plan.image("half ao", vk::Format::R32_SFLOAT, hw, hh, "ao", true);
                plan.pass("ao (small radius, full resolution)", ao_shader, (w, h), 1);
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

    /// Bytes of every image the frame holds at its peak (scratch included).
    pub fn total_bytes(&self) -> u64 {
        self.images.iter().map(|i| i.bytes).sum()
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
