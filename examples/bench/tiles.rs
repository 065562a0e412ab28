//! `bench --tiles`: what tile lists save, measured. On `plane` with one small box floating
//! above it (a second and third layer on a few percent of the screen), each method's AO time
//! with K = 4 against K = 1, with and without tile lists, in one submission that interleaves
//! the three variants frame by frame, so that the machine's noise hits them alike. Each variant
//! is a pipeline on the layers of a peel pipeline (K = 1 or K = 4).

use crate::cli::BenchArgs;
use crate::gbuffer::{layers_desc, Frames, Peeled, Request};
use crate::sweep::BoxError;
use layered_ao::ao::tile_classify::{read_dispatch, tile_grid};
use layered_ao::ao::{AoSettings, Preset, TileLists};
use layered_ao::peel::{GBufferView, GpuMesh};
use layered_ao::pipeline::{AoPipeline, FrameInputs, GuardBand, Resolution, Source};
use layered_ao::scene::builtin::plane_with_floating_box;
use layered_ao::timing::median;
use layered_ao::vk::{Gpu, GpuOptions, GpuTimer};
use std::fmt::Write as _;

pub fn run(args: &BenchArgs) -> Result<(), BoxError> {
    let gpu = Gpu::new(&GpuOptions {
        validation: false,
        device: args.device.clone(),
    })?;
    let monitor = gpu.validation();
    let scene = plane_with_floating_box();
    let mesh = GpuMesh::upload(&gpu, &scene.scene.flatten())?;
    let (w, h) = (args.width, args.height);
    let preset = args.presets.first().copied().unwrap_or(Preset::Medium);
    let mut md = String::new();
    writeln!(
        md,
        "# Tile lists: K = 4 against K = 1\n\n`plane` with a floating box, {w}x{h}, preset {}, on {}; \
         AO GPU time (median of {} frames after {} warm-up, the three variants interleaved frame \
         by frame in one submission; the tiled time includes the two classification dispatches \
         and the second kernel dispatch).\n",
        preset.name(),
        gpu.device_name(),
        args.frames,
        args.warmup
    )?;
    writeln!(
        md,
        "| method | layers | multi-layer tiles | K=1 ms | K=4 whole ms | K=4 tiled ms | whole/K=1 | tiled/K=1 |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|")?;
    let frames = Frames {
        warmup: args.warmup,
        timed: args.frames,
    };
    for &method in &args.methods {
        let peel = |k| {
            let request = Request {
                size: (w, h),
                k,
                method,
                frames,
                // Tile lists are about the visible pixels; a border would only add to both.
                guard_band: GuardBand::Off,
            };
            Peeled::new(&gpu, &scene.camera, scene.radius, &mesh, request)
        };
        let (g1, g4) = (peel(1)?, peel(4)?);
        let (v1, v4) = (g1.view(), g4.view());
        let whole = AoSettings {
            tiles: TileLists::Off,
            ..AoSettings::new(method, preset, scene.radius)
        };
        let tiled = AoSettings {
            tiles: TileLists::On,
            ..whole
        };
        let mut variants: Vec<(AoPipeline, &GBufferView<'_>)> = Vec::new();
        for (view, settings) in [(&v1, whole), (&v4, whole), (&v4, tiled)] {
            let pipeline = AoPipeline::new(&gpu, &layers_desc(view, settings, Resolution::Full))?;
            variants.push((pipeline, view));
        }
        let total = args.warmup + args.frames.max(1);
        let timer = GpuTimer::new(&gpu, (variants.len() * total) as u32)?;
        gpu.submit_with(|rec| {
            for _ in 0..total {
                for (pipeline, view) in variants.iter_mut() {
                    rec.begin_region(&timer, "variant")?;
                    let recorded =
                        pipeline.record_with(rec, &FrameInputs::new(&scene.camera, Source::Layers(view)));
                    rec.end_region(&timer, "variant")?;
                    recorded?;
                }
            }
            Ok::<_, BoxError>(())
        })?;
        // Regions in recording order: frame after frame, the variants in turn within each.
        let mut times_ms = [Vec::new(), Vec::new(), Vec::new()];
        for (i, region) in timer
            .read()?
            .iter()
            .enumerate()
            .skip(variants.len() * args.warmup)
        {
            times_ms[i % variants.len()].push(region.ms);
        }
        let [k1, whole_ms, tiled_ms] = times_ms.map(|t| median(&t));
        // The tiled variant's classification of its last frame, from the buffer its plan names.
        let multi = match variants[2].0.planned_buffer("ao tile dispatch") {
            Some(dispatch) => {
                let [_, multi] = read_dispatch(&gpu, dispatch)?;
                let (tx, ty) = tile_grid(w, h);
                format!("{} of {}", multi[0], tx * ty)
            }
            None => "no tile lists".into(),
        };
        let line = format!(
            "| {} | {} | {multi} | {k1:.2} | {whole_ms:.2} | {tiled_ms:.2} | {:.2} | {:.2} |",
            method.name(),
            g4.layers_used,
            whole_ms / k1,
            tiled_ms / k1
        );
        eprintln!("bench --tiles: {line}");
        writeln!(md, "{line}")?;
    }
    std::fs::create_dir_all(&args.out)?;
    let path = args.out.join("tiles.md");
    std::fs::write(&path, md).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    eprintln!("bench --tiles: wrote {}", path.display());
    drop((mesh, gpu));
    // Counted after the device is gone, so that objects it still held are reported too.
    if let Some(m) = monitor.filter(|m| m.counts().total() > 0) {
        return Err(format!("validation reported:\n{}", m.messages().join("\n")).into());
    }
    Ok(())
}
