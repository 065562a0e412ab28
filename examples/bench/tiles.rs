//! `bench --tiles`: the tile-list target of issue 9, measured. On `plane` with one small box
//! floating above it (a second and third layer on a few percent of the screen), each method's
//! AO time with K = 4 against K = 1, with and without tile lists, in one submission that
//! interleaves the three variants frame by frame, so that the machine's noise hits them alike.

use crate::args::BenchArgs;
use crate::sweep::BoxError;
use layered_ao::ao::{AoPass, AoSettings, AoTargets, Preset, TileLists};
use layered_ao::peel::{DepthPeeler, GpuMesh, PeelSettings, MAX_LAYERS};
use layered_ao::scene::builtin::plane_with_floating_box;
use layered_ao::timing::median;
use layered_ao::vk::{Gpu, GpuOptions, GpuTimer, VkError};
use std::fmt::Write as _;

pub fn run(args: &BenchArgs) -> Result<(), BoxError> {
    let gpu = Gpu::new(&GpuOptions {
        validation: false,
        device: args.device.clone(),
    })?;
    let peeler = DepthPeeler::new(&gpu)?;
    let pass = AoPass::new(&gpu)?;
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
    for &method in &args.methods {
        let peel = |k| PeelSettings {
            max_layers: k,
            min_separation: 0.0,
            normals: method.uses_normals(),
        };
        let g1 = peeler.peel(&gpu, &mesh, &scene.camera, w, h, &peel(1))?;
        let g4 = peeler.peel(&gpu, &mesh, &scene.camera, w, h, &peel(4))?;
        let whole_settings = AoSettings {
            tiles: TileLists::Off,
            ..AoSettings::new(method, preset, scene.radius)
        };
        let tiled_settings = AoSettings {
            tiles: TileLists::On,
            ..whole_settings
        };
        let whole_targets = AoTargets::new(&gpu, w, h, false)?;
        let tiled_targets = AoTargets::for_settings(&gpu, w, h, &tiled_settings, g4.layers_used())?;
        let variants = [
            (&g1, &whole_settings, &whole_targets),
            (&g4, &whole_settings, &whole_targets),
            (&g4, &tiled_settings, &tiled_targets),
        ];
        let total = args.warmup + args.frames.max(1);
        let timer = GpuTimer::new(&gpu, (variants.len() * total) as u32)?;
        gpu.submit_once(|rec| {
            for _ in 0..total {
                for (g, settings, targets) in variants {
                    rec.begin_region(&timer, "variant")?;
                    let recorded = pass.record(rec, g, &scene.camera, settings, MAX_LAYERS, targets);
                    rec.end_region(&timer, "variant")?;
                    recorded.map_err(|e| VkError::InvalidArgument(e.to_string()))?;
                }
            }
            Ok(())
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
        let [k1, whole, tiled] = times_ms.map(|t| median(&t));
        let multi = match tiled_targets.tiles() {
            Some(t) => {
                let [_, m] = t.read_dispatch(&gpu)?;
                format!("{} of {}", m[0], t.tile_count())
            }
            None => "no tile lists".into(),
        };
        let line = format!(
            "| {} | {} | {multi} | {k1:.2} | {whole:.2} | {tiled:.2} | {:.2} | {:.2} |",
            method.name(),
            g4.layers_used(),
            whole / k1,
            tiled / k1
        );
        eprintln!("bench --tiles: {line}");
        writeln!(md, "{line}")?;
    }
    std::fs::create_dir_all(&args.out)?;
    let path = args.out.join("tiles.md");
    std::fs::write(&path, md)?;
    eprintln!("bench --tiles: wrote {}", path.display());
    Ok(())
}
