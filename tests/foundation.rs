//! The foundation: a compute round trip, the validation monitor catching a sync hazard,
//! timestamps, device selection errors, and no leaks. Runs validated (sync validation on).

mod common;

use common::{f16_to_f32, Validated};
use layered_ao::vk::ash::vk;
use layered_ao::vk::{
    Bound, Buffer, ComputePipeline, DeviceChoice, ExternalState, GlslField, Gpu, GpuBlock, GpuOptions,
    GpuTimer, HostMember, Image, ImageDesc, MemoryLocation, VkError,
};

fn storage_image(gpu: &Gpu, format: vk::Format, width: u32, height: u32) -> Image {
    let desc = ImageDesc {
        format,
        width,
        height,
        layers: 1,
        usage: vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::TRANSFER_SRC,
    };
    Image::new(gpu, &desc, "test image").expect("image")
}

/// Push constants of roundtrip.comp and copyimage.comp: the image size.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct SizePush {
    size_px: [i32; 2],
}

impl GpuBlock for SizePush {
    const MEMBERS: &'static [HostMember] = &[HostMember {
        name: "size_px",
        offset_bytes: 0,
        ty: <[i32; 2] as GlslField>::TYPE,
    }];
}

/// Push constants of busywork.comp.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct BusyworkPush {
    count: u32,
    iterations: u32,
}

impl GpuBlock for BusyworkPush {
    const MEMBERS: &'static [HostMember] = &[
        HostMember {
            name: "count",
            offset_bytes: 0,
            ty: <u32 as GlslField>::TYPE,
        },
        HostMember {
            name: "iterations",
            offset_bytes: 4,
            ty: <u32 as GlslField>::TYPE,
        },
    ];
}

fn size_push(w: u32, h: u32) -> SizePush {
    SizePush {
        size_px: [w as i32, h as i32],
    }
}

#[test]
fn compute_round_trip_is_exact_in_three_formats() {
    let v = Validated::new();
    // Odd sizes so that partial workgroups and row pitch are exercised.
    let (w, h) = (37u32, 23u32);
    let r32 = storage_image(&v.gpu, vk::Format::R32_SFLOAT, w, h);
    let rg16 = storage_image(&v.gpu, vk::Format::R16G16_SFLOAT, w, h);
    let r8 = storage_image(&v.gpu, vk::Format::R8_UNORM, w, h);
    let pipeline = ComputePipeline::<SizePush>::new(&v.gpu, "testing/roundtrip.comp").expect("pipeline");
    let set = pipeline
        .descriptor_set(&[
            Bound::StorageImage(&r32),
            Bound::StorageImage(&rg16),
            Bound::StorageImage(&r8),
        ])
        .expect("set");
    v.gpu
        .submit_once(|rec| rec.dispatch(&pipeline, &set, &size_push(w, h), [w, h]))
        .expect("submit");

    let got32 = v.gpu.read_image_f32(&r32, 0).expect("read r32f");
    let got16 = v.gpu.read_image_layer(&rg16, 0).expect("read rg16f");
    let got8 = v.gpu.read_image_layer(&r8, 0).expect("read r8");
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            // The same formulas as shaders-glsl/roundtrip.comp; all exactly representable.
            assert_eq!(got32[i], (x * 1000 + y) as f32, "r32f at {x},{y}");
            let rx = f16_to_f32(u16::from_le_bytes([got16[4 * i], got16[4 * i + 1]]));
            let ry = f16_to_f32(u16::from_le_bytes([got16[4 * i + 2], got16[4 * i + 3]]));
            assert_eq!((rx, ry), (x as f32 * 0.5, -(y as f32)), "rg16f at {x},{y}");
            // UNORM stores n/255 as exactly n.
            assert_eq!(got8[i] as u32, (x * 7 + y * 3) % 256, "r8 at {x},{y}");
        }
    }
    drop(set);
    drop((pipeline, r32, rg16, r8));
    v.finish();
}

/// Records two dispatches of `copyimage.comp`: a -> b, then b -> a. The second reads what the
/// first wrote. Binding a resource declares its use, so the recorder places the barrier
/// between them; with `hide_the_write`, `b`'s tracked state is overwritten in between (as an
/// engine does with `set_external_state`) to say nothing wrote it, so no barrier orders the
/// read after the write.
fn producer_then_consumer(v: &Validated, hide_the_write: bool) {
    let desc = ImageDesc {
        format: vk::Format::R32_SFLOAT,
        width: 16,
        height: 16,
        layers: 1,
        usage: vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::TRANSFER_DST,
    };
    let a = Image::new(&v.gpu, &desc, "a").expect("image a");
    let b = Image::new(&v.gpu, &desc, "b").expect("image b");
    let pipeline = ComputePipeline::<SizePush>::new(&v.gpu, "testing/copyimage.comp").expect("pipeline");
    let a_to_b = pipeline
        .descriptor_set(&[Bound::StorageImage(&a), Bound::StorageImage(&b)])
        .expect("set");
    let b_to_a = pipeline
        .descriptor_set(&[Bound::StorageImage(&b), Bound::StorageImage(&a)])
        .expect("set");
    let push = size_push(16, 16);
    v.gpu
        .submit_once(|rec| {
            rec.clear_color(&a, [1.0; 4]);
            rec.dispatch(&pipeline, &a_to_b, &push, [16, 16])?;
            if hide_the_write {
                b.set_external_state(ExternalState::new(
                    vk::ImageLayout::GENERAL,
                    vk::PipelineStageFlags2::NONE,
                    vk::AccessFlags2::NONE,
                ));
            }
            rec.dispatch(&pipeline, &b_to_a, &push, [16, 16])
        })
        .expect("submit");
}

#[test]
fn monitor_catches_a_missing_barrier_and_stays_silent_with_it() {
    let v = Validated::new();
    producer_then_consumer(&v, true);
    let caught = v.monitor.counts();
    assert!(
        caught.total() > 0,
        "the missing barrier between two dispatches was not reported"
    );
    assert!(
        v.monitor.any_message_contains("SYNC-HAZARD-READ-AFTER-WRITE"),
        "expected a synchronization hazard, got: {:?}",
        v.monitor.messages()
    );
    v.monitor.reset();
    producer_then_consumer(&v, false);
    v.finish();
}

#[test]
fn timestamps_order_small_and_large_work() {
    let v = Validated::new();
    let count = 64 * 1024u32;
    let buffer = Buffer::new(
        &v.gpu,
        count as u64 * 4,
        vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
        MemoryLocation::GpuOnly,
        "acc",
    )
    .expect("buffer");
    let pipeline = ComputePipeline::<BusyworkPush>::new(&v.gpu, "testing/busywork.comp").expect("pipeline");
    let set = pipeline
        .descriptor_set(&[Bound::StorageBuffer(&buffer)])
        .expect("set");
    let timer = GpuTimer::new(&v.gpu, 4).expect("timer");
    // 1 vs 2000 hash iterations per invocation: three orders of magnitude apart, so noise on a
    // shared machine cannot swap them.
    let small = BusyworkPush { count, iterations: 1 };
    let large = BusyworkPush {
        count,
        iterations: 2000,
    };
    v.gpu
        .submit_once(|rec| {
            rec.fill_buffer(&buffer, 0);
            rec.begin_region(&timer, "small")?;
            rec.dispatch(&pipeline, &set, &small, [count, 1])?;
            rec.end_region(&timer, "small")?;
            rec.begin_region(&timer, "large")?;
            rec.dispatch(&pipeline, &set, &large, [count, 1])?;
            rec.end_region(&timer, "large")
        })
        .expect("submit");
    let times = timer.read().expect("timestamps");
    assert_eq!(
        times.iter().map(|t| t.name.as_str()).collect::<Vec<_>>(),
        ["small", "large"]
    );
    assert!(times[0].ms > 0.0 && times[1].ms > 0.0, "{times:?}");
    assert!(times[1].ms > times[0].ms, "large work was not slower: {times:?}");
    // An unclosed region and an unknown region are errors, not panics.
    timer.reset();
    assert!(matches!(
        v.gpu.submit_once(|rec| rec.end_region(&timer, "never opened")),
        Err(VkError::InvalidArgument(_))
    ));
    drop(set);
    drop((pipeline, buffer, timer));
    v.finish();
}

#[test]
fn impossible_device_requests_are_errors() {
    for choice in [
        DeviceChoice::NameContains("no-such-device-anywhere".into()),
        DeviceChoice::Index(9999),
    ] {
        match Gpu::new(&GpuOptions {
            validation: false,
            device: choice.clone(),
        }) {
            Err(VkError::NoSuitableDevice { devices, .. }) => {
                assert!(!devices.is_empty(), "the error lists the devices that exist");
                let text = VkError::NoSuitableDevice {
                    request: "x".into(),
                    devices,
                }
                .to_string();
                assert!(text.contains("[0]"), "{text}");
            }
            Err(e) => panic!("{choice:?}: unexpected error {e}"),
            Ok(g) => panic!("{choice:?} chose {}", g.device_name()),
        }
    }
    assert_eq!(DeviceChoice::parse("1"), DeviceChoice::Index(1));
    assert_eq!(
        DeviceChoice::parse("llvmpipe"),
        DeviceChoice::NameContains("llvmpipe".into())
    );
    assert_eq!(DeviceChoice::parse("auto"), DeviceChoice::Auto);
}

#[test]
fn feature_checks_name_what_is_missing() {
    let v = Validated::new();
    // An unknown name is a caller error, not a missing feature.
    assert!(matches!(
        v.gpu.require_features(&["noSuchFeature"]),
        Err(VkError::InvalidArgument(_))
    ));
    // The crate's own requirements hold on the device it created.
    v.gpu
        .require_features(&["synchronization2", "dynamicRendering", "hostQueryReset"])
        .expect("own requirements");
    // Whatever the device lacks is refused with the feature named.
    let mut refused = 0;
    for name in [
        "geometryShader",
        "shaderFloat64",
        "sparseBinding",
        "shaderStorageImageReadWithoutFormat",
    ] {
        match v.gpu.require_features(&[name]) {
            Ok(()) => {}
            Err(VkError::MissingFeature { feature, .. }) => {
                assert_eq!(feature, name);
                refused += 1;
            }
            Err(e) => panic!("{name}: {e}"),
        }
    }
    // lavapipe lacks shaderStorageImageReadWithoutFormat; elsewhere the loop
    // above still checked that supported features are accepted.
    if v.gpu.device_name().contains("llvmpipe") {
        assert!(
            refused >= 1,
            "lavapipe should lack shaderStorageImageReadWithoutFormat"
        );
    }
    v.finish();
}

#[test]
fn bad_resource_requests_are_errors_and_leak_nothing() {
    let v = Validated::new();
    let zero = ImageDesc {
        format: vk::Format::R32_SFLOAT,
        width: 0,
        height: 4,
        layers: 1,
        usage: vk::ImageUsageFlags::STORAGE,
    };
    assert!(matches!(
        Image::new(&v.gpu, &zero, "zero"),
        Err(VkError::InvalidArgument(_))
    ));
    let huge = ImageDesc {
        width: 1 << 20,
        height: 1 << 20,
        ..zero
    };
    assert!(matches!(
        Image::new(&v.gpu, &huge, "huge"),
        Err(VkError::InvalidArgument(_))
    ));
    assert!(matches!(
        Buffer::new(
            &v.gpu,
            0,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuOnly,
            "empty"
        ),
        Err(VkError::InvalidArgument(_))
    ));
    assert!(matches!(
        ComputePipeline::<()>::new(&v.gpu, "nope.comp"),
        Err(VkError::UnknownShader(_))
    ));
    // A storage binding given an image without STORAGE usage is refused before Vulkan sees it.
    let sampled_only = Image::new(
        &v.gpu,
        &ImageDesc {
            width: 4,
            usage: vk::ImageUsageFlags::SAMPLED,
            ..zero
        },
        "sampled only",
    )
    .expect("image");
    let p = ComputePipeline::<SizePush>::new(&v.gpu, "testing/roundtrip.comp").expect("pipeline");
    let r = p.descriptor_set(&[
        Bound::StorageImage(&sampled_only),
        Bound::StorageImage(&sampled_only),
        Bound::StorageImage(&sampled_only),
    ]);
    assert!(matches!(r, Err(VkError::InvalidArgument(_))));
    // A host push block that does not mirror the shader's is refused when the pipeline is
    // made: roundtrip.comp's block is an ivec2, not two uints.
    assert!(matches!(
        ComputePipeline::<BusyworkPush>::new(&v.gpu, "testing/roundtrip.comp"),
        Err(VkError::InvalidArgument(_))
    ));
    // The same image in three storage slots is one use with the accesses merged ...
    let img = storage_image(&v.gpu, vk::Format::R32_SFLOAT, 4, 4);
    let set = p.descriptor_set(&[
        Bound::StorageImage(&img),
        Bound::StorageImage(&img),
        Bound::StorageImage(&img),
    ]);
    let set = set.expect("one use");
    // A set is the only way to give a dispatch resources, and it is checked against the
    // reflected layout: a resource the shader has no binding for, or one of another kind, is
    // refused, so no dispatch can bind what its barriers did not see.
    assert!(matches!(
        p.descriptor_set(&[
            Bound::StorageImage(&img),
            Bound::StorageImage(&img),
            Bound::StorageImage(&img),
            Bound::StorageImage(&img),
        ]),
        Err(VkError::InvalidArgument(_))
    ));
    assert!(matches!(
        p.descriptor_set(&[Bound::StorageImage(&img), Bound::StorageImage(&img)]),
        Err(VkError::InvalidArgument(_))
    ));
    let sampled_and_storage = Image::new(
        &v.gpu,
        &ImageDesc {
            format: vk::Format::R32_SFLOAT,
            width: 4,
            height: 4,
            layers: 1,
            usage: vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::SAMPLED,
        },
        "sampled and storage",
    )
    .expect("image");
    assert!(matches!(
        p.descriptor_set(&[
            Bound::StorageImage(&img),
            Bound::SampledImage(&sampled_and_storage),
            Bound::StorageImage(&img),
        ]),
        Err(VkError::InvalidArgument(_))
    ));
    drop(sampled_and_storage);
    // ... but one image bound as sampled and as storage in one dispatch would have to be in
    // two layouts at once: refused (blur.comp samples its input and stores its output).
    let both = Image::new(
        &v.gpu,
        &ImageDesc {
            width: 4,
            usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::STORAGE,
            ..zero
        },
        "sampled and storage",
    )
    .expect("image");
    let blur = ComputePipeline::<layered_ao::ao::blur::BlurParams>::new(&v.gpu, "blur.comp").expect("blur");
    assert!(matches!(
        blur.descriptor_set(&[
            Bound::SampledImage(&both),
            Bound::StorageImage(&both),
            Bound::SampledImage(&both),
            Bound::SampledImage(&both),
        ]),
        Err(VkError::InvalidArgument(_))
    ));
    drop((blur, both));
    drop(set);
    drop((p, img, sampled_only));
    v.finish();
}
