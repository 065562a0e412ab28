//! GPU self-check: creates a context (validated when LAYERED_AO_VALIDATION=1), runs the
//! round-trip kernel at 1920x1080, checks the result, and prints its median GPU time over
//! 20 frames after 3 warm-up frames.
//!
//! `cargo run --release --example selfcheck -- [--device NAME|INDEX]`

use layered_ao::vk::ash::vk;
use layered_ao::vk::{
    Access, BindingKind, Bound, ComputePipeline, DeviceChoice, Gpu, GpuOptions, GpuTimer, Image, ImageDesc,
    Use,
};
use std::process::ExitCode;

const WARMUP_FRAMES: usize = 3;
const TIMED_FRAMES: usize = 20;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("selfcheck: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut device = DeviceChoice::Auto;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--device" => device = DeviceChoice::parse(&args.next().ok_or("--device needs a value")?),
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let gpu = Gpu::new(&GpuOptions {
        validation: false,
        device,
    })?;
    println!("device: {}", gpu.device_name());
    let (w, h) = (1920u32, 1080u32);
    let make = |format| {
        Image::new(
            &gpu,
            &ImageDesc {
                format,
                width: w,
                height: h,
                layers: 1,
                usage: vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::TRANSFER_SRC,
            },
            "selfcheck",
        )
    };
    let (a, b, c) = (
        make(vk::Format::R32_SFLOAT)?,
        make(vk::Format::R16G16_SFLOAT)?,
        make(vk::Format::R8_UNORM)?,
    );
    let pipeline = ComputePipeline::new(&gpu, "roundtrip.comp", &[BindingKind::StorageImage; 3], 8)?;
    let set = pipeline.descriptor_set(&[
        Bound::StorageImage(&a),
        Bound::StorageImage(&b),
        Bound::StorageImage(&c),
    ])?;
    let push = [(w as i32).to_le_bytes(), (h as i32).to_le_bytes()].concat();
    let timer = GpuTimer::new(&gpu, 1)?;
    let mut times_ms = Vec::new();
    for frame in 0..WARMUP_FRAMES + TIMED_FRAMES {
        timer.reset();
        gpu.submit_once(|rec| {
            rec.begin_region(&timer, "roundtrip")?;
            rec.declare(&[
                Use::Image(&a, Access::COMPUTE_STORAGE_WRITE),
                Use::Image(&b, Access::COMPUTE_STORAGE_WRITE),
                Use::Image(&c, Access::COMPUTE_STORAGE_WRITE),
            ]);
            let wg = layered_ao::limits::WORKGROUP_SIZE_PX;
            rec.dispatch(&pipeline, &set, &push, [w.div_ceil(wg), h.div_ceil(wg), 1])?;
            rec.end_region(&timer, "roundtrip")
        })?;
        if frame >= WARMUP_FRAMES {
            times_ms.push(timer.read()?[0].ms);
        }
    }
    let values = gpu.read_image_f32(&a, 0)?;
    let wrong = (0..w * h)
        .filter(|&i| values[i as usize] != ((i % w) * 1000 + i / w) as f32)
        .count();
    times_ms.sort_by(f64::total_cmp);
    println!(
        "round trip {w}x{h}: {wrong} wrong texels, median GPU time {:.3} ms over {TIMED_FRAMES} frames",
        times_ms[TIMED_FRAMES / 2]
    );
    if let Some(m) = gpu.validation() {
        println!(
            "validation: {} error(s), {} warning(s)",
            m.counts().errors,
            m.counts().warnings
        );
    }
    if wrong > 0 {
        return Err(format!("{wrong} texels differ from the expected values").into());
    }
    Ok(())
}
