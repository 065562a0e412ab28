//! The foundation: a compute round trip, the validation monitor catching a sync hazard,
//! timestamps, device selection errors, and no leaks. Runs validated (sync validation on).

mod common;

use common::{f16_to_f32, Validated};
use layered_ao::vk::ash::vk;
use layered_ao::vk::{
    Access, BindingKind, Bound, Buffer, ComputePipeline, DeviceChoice, Gpu, GpuOptions, GpuTimer, Image,
    ImageDesc, MemoryLocation, Use, VkError,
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

fn groups(size: u32, local: u32) -> u32 {
    size.div_ceil(local)
}

fn ivec2_bytes(x: i32, y: i32) -> Vec<u8> {
    [x.to_le_bytes(), y.to_le_bytes()].concat()
}

#[test]
fn compute_round_trip_is_exact_in_three_formats() {
    let v = Validated::new();
    // Odd sizes so that partial workgroups and row pitch are exercised.
    let (w, h) = (37u32, 23u32);
    let r32 = storage_image(&v.gpu, vk::Format::R32_SFLOAT, w, h);
    let rg16 = storage_image(&v.gpu, vk::Format::R16G16_SFLOAT, w, h);
    let r8 = storage_image(&v.gpu, vk::Format::R8_UNORM, w, h);
    let pipeline = ComputePipeline::new(
        &v.gpu,
        "roundtrip.comp",
        &[
            BindingKind::StorageImage,
            BindingKind::StorageImage,
            BindingKind::StorageImage,
        ],
        8,
    )
    .expect("pipeline");
    let set = pipeline
        .descriptor_set(&[
            Bound::StorageImage(&r32),
            Bound::StorageImage(&rg16),
            Bound::StorageImage(&r8),
        ])
        .expect("set");
    v.gpu
        .submit_once(|rec| {
            rec.declare(&[
                Use::Image(&r32, Access::COMPUTE_STORAGE_WRITE),
                Use::Image(&rg16, Access::COMPUTE_STORAGE_WRITE),
                Use::Image(&r8, Access::COMPUTE_STORAGE_WRITE),
            ]);
            rec.dispatch(
                &pipeline,
                &set,
                &ivec2_bytes(w as i32, h as i32),
                [groups(w, 8), groups(h, 8), 1],
            )
        })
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
/// first wrote; it declares its uses only when `declare_second` is set, so without it no
/// barrier orders the read after the write.
fn producer_then_consumer(v: &Validated, declare_second: bool) {
    let desc = ImageDesc {
        format: vk::Format::R32_SFLOAT,
        width: 16,
        height: 16,
        layers: 1,
        usage: vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::TRANSFER_DST,
    };
    let a = Image::new(&v.gpu, &desc, "a").expect("image a");
    let b = Image::new(&v.gpu, &desc, "b").expect("image b");
    let pipeline =
        ComputePipeline::new(&v.gpu, "copyimage.comp", &[BindingKind::StorageImage; 2], 8).expect("pipeline");
    let a_to_b = pipeline
        .descriptor_set(&[Bound::StorageImage(&a), Bound::StorageImage(&b)])
        .expect("set");
    let b_to_a = pipeline
        .descriptor_set(&[Bound::StorageImage(&b), Bound::StorageImage(&a)])
        .expect("set");
    let push = ivec2_bytes(16, 16);
    v.gpu
        .submit_once(|rec| {
            rec.clear_color(&a, [1.0; 4]);
            rec.declare(&[
                Use::Image(&a, Access::COMPUTE_STORAGE_READ),
                Use::Image(&b, Access::COMPUTE_STORAGE_WRITE),
            ]);
            rec.dispatch(&pipeline, &a_to_b, &push, [2, 2, 1])?;
            if declare_second {
                rec.declare(&[
                    Use::Image(&b, Access::COMPUTE_STORAGE_READ),
                    Use::Image(&a, Access::COMPUTE_STORAGE_WRITE),
                ]);
            }
            rec.dispatch(&pipeline, &b_to_a, &push, [2, 2, 1])
        })
        .expect("submit");
}

#[test]
fn monitor_catches_a_missing_barrier_and_stays_silent_with_it() {
    let v = Validated::new();
    producer_then_consumer(&v, false);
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
    producer_then_consumer(&v, true);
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
    let pipeline =
        ComputePipeline::new(&v.gpu, "busywork.comp", &[BindingKind::StorageBuffer], 8).expect("pipeline");
    let set = pipeline
        .descriptor_set(&[Bound::StorageBuffer(&buffer)])
        .expect("set");
    let timer = GpuTimer::new(&v.gpu, 4).expect("timer");
    // 1 vs 2000 hash iterations per invocation: three orders of magnitude apart, so noise on a
    // shared machine cannot swap them.
    let small = [count.to_le_bytes(), 1u32.to_le_bytes()].concat();
    let large = [count.to_le_bytes(), 2000u32.to_le_bytes()].concat();
    v.gpu
        .submit_once(|rec| {
            rec.fill_buffer(&buffer, 0);
            rec.begin_region(&timer, "small")?;
            rec.declare(&[Use::Buffer(&buffer, Access::COMPUTE_STORAGE_READ_WRITE)]);
            rec.dispatch(&pipeline, &set, &small, [groups(count, 64), 1, 1])?;
            rec.end_region(&timer, "small")?;
            rec.begin_region(&timer, "large")?;
            rec.declare(&[Use::Buffer(&buffer, Access::COMPUTE_STORAGE_READ_WRITE)]);
            rec.dispatch(&pipeline, &set, &large, [groups(count, 64), 1, 1])?;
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
    // lavapipe lacks shaderStorageImageReadWithoutFormat (DESIGN.md §11); elsewhere the loop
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
        ComputePipeline::new(&v.gpu, "nope.comp", &[], 0),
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
    let p =
        ComputePipeline::new(&v.gpu, "roundtrip.comp", &[BindingKind::StorageImage; 3], 8).expect("pipeline");
    let r = p.descriptor_set(&[
        Bound::StorageImage(&sampled_only),
        Bound::StorageImage(&sampled_only),
        Bound::StorageImage(&sampled_only),
    ]);
    assert!(matches!(r, Err(VkError::InvalidArgument(_))));
    // Wrong push-constant size is refused at record time.
    let img = storage_image(&v.gpu, vk::Format::R32_SFLOAT, 4, 4);
    let set = p.descriptor_set(&[
        Bound::StorageImage(&img),
        Bound::StorageImage(&img),
        Bound::StorageImage(&img),
    ]);
    // Three bindings of the same image with three formats would mismatch the shader; only the
    // size check is exercised here, so nothing is dispatched.
    let set = set.expect("set");
    assert!(matches!(
        v.gpu
            .submit_once(|rec| rec.dispatch(&p, &set, &[0u8; 4], [1, 1, 1])),
        Err(VkError::InvalidArgument(_))
    ));
    drop(set);
    drop((p, img, sampled_only));
    v.finish();
}
