//! Validated frames through layered-ao's public API, built as a dependency: an `AoPipeline`
//! peels a built-in scene into two layers and runs GTAO at dual resolution with the temporal
//! filter, twice; the AO is read back and the run fails on any validation message or leaked
//! allocation. Uses only what the crate offers without its default features.

use layered_ao::ao::{AoMethod, AoSettings, Preset};
use layered_ao::dual::DualSettings;
use layered_ao::pipeline::{AoPipeline, FrameInputs, PipelineDesc, Resolution, Source};
use layered_ao::scene::builtin::builtin;
use layered_ao::temporal::TemporalSettings;
use layered_ao::peel::GpuMesh;
use layered_ao::vk::{Gpu, GpuOptions};
use std::process::ExitCode;

fn main() -> ExitCode {
    match frame() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dependent: {e}");
            ExitCode::FAILURE
        }
    }
}

fn frame() -> Result<(), Box<dyn std::error::Error>> {
    let gpu = Gpu::new(&GpuOptions {
        validation: true,
        ..Default::default()
    })?;
    let monitor = gpu.validation().ok_or("validation was requested but is not on")?;
    let scene = builtin("cornell").ok_or("no built-in scene `cornell`")?;
    let (width, height) = (64, 48);
    let mesh = GpuMesh::upload(&gpu, &scene.scene.flatten())?;
    let draws = [mesh.draw()];
    let ao_settings = AoSettings::new(AoMethod::Gtao, Preset::Low, scene.radius);
    let desc = PipelineDesc {
        resolution: Resolution::Dual(DualSettings::default()),
        temporal: Some(TemporalSettings::default()),
        ..PipelineDesc::for_mesh(width, height, ao_settings, 2)
    };
    let mut pipeline = AoPipeline::new(&gpu, &desc)?;
    let mut layers = 0;
    for _ in 0..2 {
        let frame = FrameInputs::new(&scene.camera, Source::Geometry(mesh.geometry(&draws)));
        layers = pipeline.render(&frame)?.layers;
    }
    let ao = gpu.read_image_f32(pipeline.ao_image(), 0)?;

    // k_A is in [0, 1]; a room with blocks has open floor (near 1) and creases (clearly below).
    if ao.len() != (width * height) as usize || !ao.iter().all(|k| (0.0..=1.0).contains(k)) {
        return Err("AO values outside [0, 1] or of the wrong size".into());
    }
    let occluded = ao.iter().filter(|&&k| k < 0.9).count();
    if occluded == 0 || occluded == ao.len() {
        return Err(format!("{occluded} of {} pixels below 0.9: not an AO image", ao.len()).into());
    }
    println!(
        "dependent: {width}x{height} dual-resolution temporal GTAO on {} ({} layers): {occluded} pixels below 0.9, mean {:.3}",
        gpu.device_name(),
        layers,
        ao.iter().sum::<f32>() / ao.len() as f32
    );

    drop((pipeline, mesh));
    let live = gpu.live_allocations();
    // Dropping the device is when the layer reports objects still alive.
    drop(gpu);
    let counts = monitor.counts();
    if live != 0 || counts.total() != 0 {
        for m in monitor.messages() {
            eprintln!("{m}");
        }
        return Err(format!("{live} live allocation(s), {} validation message(s)", counts.total()).into());
    }
    Ok(())
}
