//! One validated frame through layered-ao's public API, built as a dependency: peel a built-in
//! scene, run GTAO on it, read the AO back, and fail on any validation message or leaked
//! allocation. Uses only what the crate offers without its default features.

use layered_ao::ao::{AoMethod, AoPass, AoSettings, Preset};
use layered_ao::peel::{DepthPeeler, GpuMesh, PeelSettings};
use layered_ao::scene::builtin::builtin;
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
    let peeler = DepthPeeler::new(&gpu)?;
    let settings = PeelSettings {
        max_layers: 2,
        ..Default::default()
    };
    let gbuffer = peeler.peel(&gpu, &mesh, &scene.camera, width, height, &settings)?;
    let pass = AoPass::new(&gpu)?;
    let ao_settings = AoSettings::new(AoMethod::Gtao, Preset::Low, scene.radius);
    let output = pass.run(&gpu, &gbuffer, &scene.camera, &ao_settings)?;
    let ao = gpu.read_image_f32(&output.image, 0)?;

    // k_A is in [0, 1]; a room with blocks has open floor (near 1) and creases (clearly below).
    if ao.len() != (width * height) as usize || !ao.iter().all(|k| (0.0..=1.0).contains(k)) {
        return Err("AO values outside [0, 1] or of the wrong size".into());
    }
    let occluded = ao.iter().filter(|&&k| k < 0.9).count();
    if occluded == 0 || occluded == ao.len() {
        return Err(format!("{occluded} of {} pixels below 0.9: not an AO image", ao.len()).into());
    }
    println!(
        "dependent: {width}x{height} GTAO on {} ({} layers): {occluded} pixels below 0.9, mean {:.3}",
        gpu.device_name(),
        gbuffer.layers.len(),
        ao.iter().sum::<f32>() / ao.len() as f32
    );

    drop((output, pass, gbuffer, peeler, mesh));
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
