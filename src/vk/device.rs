//! Physical-device selection and logical-device creation with the features the crate needs.

use super::error::{Check, VkError, VkResult};
use super::instance::version_string;
use ash::vk;

/// Which physical device to use.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum DeviceChoice {
    /// The best suitable device: discrete > integrated > virtual > CPU > other.
    #[default]
    Auto,
    /// The first suitable device whose name contains this text (case-insensitive).
    NameContains(String),
    /// The device at this index of `vkEnumeratePhysicalDevices`.
    Index(usize),
}

impl DeviceChoice {
    /// Parses a command-line value: a number is an index, anything else a name substring,
    /// empty or "auto" the automatic choice.
    pub fn parse(s: &str) -> Self {
        match s.trim() {
            "" | "auto" => DeviceChoice::Auto,
            t => t
                .parse::<usize>()
                .map(DeviceChoice::Index)
                .unwrap_or_else(|_| DeviceChoice::NameContains(t.to_string())),
        }
    }
}

/// One feature the crate needs: its Vulkan name, and where to read/set it.
struct Required {
    name: &'static str,
    get: fn(&Features) -> bool,
    set: fn(&mut Features),
}

/// The features the crate needs, in one table so that the check and the enable cannot drift.
const REQUIRED: &[Required] = &[
    Required {
        name: "synchronization2",
        get: |f| f.synchronization2,
        set: |f| f.synchronization2 = true,
    },
    Required {
        name: "dynamicRendering",
        get: |f| f.dynamic_rendering,
        set: |f| f.dynamic_rendering = true,
    },
    Required {
        // Timestamp and occlusion queries are reset from the host, outside command buffers.
        name: "hostQueryReset",
        get: |f| f.host_query_reset,
        set: |f| f.host_query_reset = true,
    },
    Required {
        // Depth peeling counts covered pixels exactly to know when to stop.
        name: "occlusionQueryPrecise",
        get: |f| f.core.occlusion_query_precise == vk::TRUE,
        set: |f| f.core.occlusion_query_precise = vk::TRUE,
    },
    Required {
        // The fragment layer generator counts and stores every fragment from the fragment
        // stage (atomics and stores to storage buffers).
        name: "fragmentStoresAndAtomics",
        get: |f| f.core.fragment_stores_and_atomics == vk::TRUE,
        set: |f| f.core.fragment_stores_and_atomics = vk::TRUE,
    },
];

/// The features the crate reads or enables, as plain values (the Vulkan structs with their
/// `p_next` chains are built only around the calls).
#[derive(Default, Clone, Copy)]
struct Features {
    core: vk::PhysicalDeviceFeatures,
    host_query_reset: bool,
    synchronization2: bool,
    dynamic_rendering: bool,
}

/// What a chosen device looks like.
pub(crate) struct Chosen {
    pub physical: vk::PhysicalDevice,
    pub name: String,
    pub api_version: u32,
    pub queue_family: u32,
    pub properties: vk::PhysicalDeviceProperties,
    pub timestamp_valid_bits: u32,
}

pub(crate) fn choose(instance: &ash::Instance, choice: &DeviceChoice) -> VkResult<Chosen> {
    // SAFETY: plain query on a valid instance.
    let physicals = unsafe { instance.enumerate_physical_devices() }.check("vkEnumeratePhysicalDevices")?;
    let mut described = Vec::new();
    let mut candidates = Vec::new();
    for (index, &pd) in physicals.iter().enumerate() {
        // SAFETY: `pd` comes from the instance.
        let props = unsafe { instance.get_physical_device_properties(pd) };
        let name = props
            .device_name_as_c_str()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|_| "<unnamed>".into());
        let verdict = suitability(instance, pd, &props);
        described.push(format!(
            "[{index}] {name} ({:?}, Vulkan {}){}",
            props.device_type,
            version_string(props.api_version),
            match &verdict {
                Ok(_) => String::new(),
                Err(why) => format!(": unsuitable, {why}"),
            }
        ));
        let wanted = match choice {
            DeviceChoice::Auto => true,
            DeviceChoice::NameContains(s) => name.to_lowercase().contains(&s.to_lowercase()),
            DeviceChoice::Index(i) => *i == index,
        };
        if let (true, Ok((queue_family, timestamp_valid_bits))) = (wanted, verdict) {
            candidates.push(Chosen {
                physical: pd,
                name,
                api_version: props.api_version,
                queue_family,
                properties: props,
                timestamp_valid_bits,
            });
        }
    }
    candidates.sort_by_key(|c| type_rank(c.properties.device_type));
    candidates
        .into_iter()
        .next()
        .ok_or_else(|| VkError::NoSuitableDevice {
            request: format!("{choice:?}"),
            devices: described,
        })
}

/// Lower is better.
fn type_rank(t: vk::PhysicalDeviceType) -> u32 {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => 0,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 3,
        _ => 4,
    }
}

/// Ok((queue family, its timestampValidBits)) or the reason the device cannot be used.
fn suitability(
    instance: &ash::Instance,
    pd: vk::PhysicalDevice,
    props: &vk::PhysicalDeviceProperties,
) -> Result<(u32, u32), String> {
    if props.api_version < vk::API_VERSION_1_2 {
        return Err(format!("Vulkan {} < 1.2", version_string(props.api_version)));
    }
    let exts = device_extensions(instance, pd);
    for needed in required_extensions(props.api_version) {
        if !exts.iter().any(|e| e.as_c_str() == needed) {
            return Err(format!("missing {}", needed.to_string_lossy()));
        }
    }
    if let Some(missing) = missing_feature(instance, pd) {
        return Err(format!("missing feature {missing}"));
    }
    // SAFETY: plain query.
    let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
    // One queue that does graphics (peeling) and compute (AO) avoids queue-ownership transfers.
    families
        .iter()
        .enumerate()
        .find(|(_, f)| {
            f.queue_flags
                .contains(vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE)
                && f.timestamp_valid_bits > 0
        })
        .map(|(i, f)| (i as u32, f.timestamp_valid_bits))
        .ok_or_else(|| "no queue family with graphics, compute and timestamps".to_string())
}

/// The device extensions the crate enables. Push descriptors (core only from 1.4, exposed by every
/// desktop driver and lavapipe) let a pass bind its resources inside the command buffer, so
/// recorded commands never depend on descriptor sets that a later frame could overwrite while an
/// earlier one is still in flight.
pub(crate) fn required_extensions(api_version: u32) -> Vec<&'static std::ffi::CStr> {
    let mut names = vec![ash::khr::push_descriptor::NAME];
    if api_version < vk::API_VERSION_1_3 {
        names.push(ash::khr::synchronization2::NAME);
        names.push(ash::khr::dynamic_rendering::NAME);
    }
    names
}

fn device_extensions(instance: &ash::Instance, pd: vk::PhysicalDevice) -> Vec<std::ffi::CString> {
    // SAFETY: plain query.
    unsafe { instance.enumerate_device_extension_properties(pd) }
        .unwrap_or_default()
        .iter()
        .filter_map(|e| e.extension_name_as_c_str().ok().map(|n| n.to_owned()))
        .collect()
}

fn query_features(instance: &ash::Instance, pd: vk::PhysicalDevice) -> Features {
    let mut v12 = vk::PhysicalDeviceVulkan12Features::default();
    let mut sync2 = vk::PhysicalDeviceSynchronization2Features::default();
    let mut dynr = vk::PhysicalDeviceDynamicRenderingFeatures::default();
    let mut f2 = vk::PhysicalDeviceFeatures2::default()
        .push_next(&mut v12)
        .push_next(&mut sync2)
        .push_next(&mut dynr);
    // SAFETY: the chain holds structs that outlive the call; on 1.2 devices the two 1.3 structs
    // are the KHR extension structs (same layout), which the device was checked to expose.
    unsafe { instance.get_physical_device_features2(pd, &mut f2) };
    let core = f2.features;
    Features {
        core,
        host_query_reset: v12.host_query_reset == vk::TRUE,
        synchronization2: sync2.synchronization2 == vk::TRUE,
        dynamic_rendering: dynr.dynamic_rendering == vk::TRUE,
    }
}

fn missing_feature(instance: &ash::Instance, pd: vk::PhysicalDevice) -> Option<&'static str> {
    let have = query_features(instance, pd);
    REQUIRED.iter().find(|r| !(r.get)(&have)).map(|r| r.name)
}

/// Checks a named feature list against a device; used by tests to show that an impossible
/// requirement is refused with the feature named.
pub(crate) fn check_feature_names(
    instance: &ash::Instance,
    chosen: &Chosen,
    extra: &[&'static str],
) -> VkResult<()> {
    let have = query_features(instance, chosen.physical);
    for name in extra {
        let known = REQUIRED.iter().find(|r| r.name == *name);
        let ok = match known {
            Some(r) => (r.get)(&have),
            None => core_feature(&have.core, name)
                .ok_or_else(|| VkError::InvalidArgument(format!("unknown feature name {name}")))?,
        };
        if !ok {
            return Err(VkError::MissingFeature {
                device: chosen.name.clone(),
                feature: name,
            });
        }
    }
    Ok(())
}

/// A few core features by name, for [`check_feature_names`].
fn core_feature(f: &vk::PhysicalDeviceFeatures, name: &str) -> Option<bool> {
    let v = match name {
        "geometryShader" => f.geometry_shader,
        "shaderFloat64" => f.shader_float64,
        "sparseBinding" => f.sparse_binding,
        "shaderStorageImageReadWithoutFormat" => f.shader_storage_image_read_without_format,
        "shaderStorageImageWriteWithoutFormat" => f.shader_storage_image_write_without_format,
        _ => return None,
    };
    Some(v == vk::TRUE)
}

/// Creates the logical device with one queue and the required features enabled.
pub(crate) fn create(instance: &ash::Instance, chosen: &Chosen) -> VkResult<(ash::Device, vk::Queue)> {
    let mut want = Features::default();
    for r in REQUIRED {
        (r.set)(&mut want);
    }
    let mut v12 = vk::PhysicalDeviceVulkan12Features::default().host_query_reset(want.host_query_reset);
    let mut sync2 =
        vk::PhysicalDeviceSynchronization2Features::default().synchronization2(want.synchronization2);
    let mut dynr =
        vk::PhysicalDeviceDynamicRenderingFeatures::default().dynamic_rendering(want.dynamic_rendering);
    let priorities = [1.0f32];
    let queues = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(chosen.queue_family)
        .queue_priorities(&priorities)];
    let extensions: Vec<_> = required_extensions(chosen.api_version)
        .iter()
        .map(|n| n.as_ptr())
        .collect();
    let mut f2 = vk::PhysicalDeviceFeatures2::default()
        .features(want.core)
        .push_next(&mut v12)
        .push_next(&mut sync2)
        .push_next(&mut dynr);
    let info = vk::DeviceCreateInfo::default()
        .queue_create_infos(&queues)
        .enabled_extension_names(&extensions)
        .push_next(&mut f2);
    // SAFETY: every pointer in `info` refers to locals that outlive the call; the features were
    // checked to be supported in `choose`.
    let device = unsafe { instance.create_device(chosen.physical, &info, None) }.check("vkCreateDevice")?;
    // SAFETY: family and index 0 were requested above.
    let queue = unsafe { device.get_device_queue(chosen.queue_family, 0) };
    Ok((device, queue))
}

/// The device extensions an engine must enable on its device for the crate, given the
/// device's `apiVersion` (as `vkGetPhysicalDeviceProperties` reports it, capped at the
/// instance's): `VK_KHR_push_descriptor` always, plus `VK_KHR_synchronization2` and
/// `VK_KHR_dynamic_rendering` below Vulkan 1.3.
pub fn required_device_extensions(api_version: u32) -> Vec<&'static std::ffi::CStr> {
    required_extensions(api_version)
}

/// Sets, in an engine's Vulkan 1.3 feature chain, every feature the crate needs:
/// `occlusionQueryPrecise` and `fragmentStoresAndAtomics` (core; the latter for the fragment
/// layer generator, [`crate::peel::LayerGenerator::Fragments`]), `hostQueryReset` (1.2),
/// `synchronization2` and `dynamicRendering` (1.3). Features the engine already enabled stay enabled; nothing is
/// switched off. Check support first with [`check_device_support`].
pub fn enable_required_features(
    core: &mut vk::PhysicalDeviceFeatures,
    v12: &mut vk::PhysicalDeviceVulkan12Features<'_>,
    v13: &mut vk::PhysicalDeviceVulkan13Features<'_>,
) {
    let want = wanted_features();
    core.occlusion_query_precise |= want.core.occlusion_query_precise;
    core.fragment_stores_and_atomics |= want.core.fragment_stores_and_atomics;
    v12.host_query_reset |= want.host_query_reset as vk::Bool32;
    v13.synchronization2 |= want.synchronization2 as vk::Bool32;
    v13.dynamic_rendering |= want.dynamic_rendering as vk::Bool32;
}

/// The Vulkan 1.2 form of [`enable_required_features`], for devices where synchronization2 and
/// dynamic rendering come from their KHR extensions (whose feature structs these are).
pub fn enable_required_features_khr(
    core: &mut vk::PhysicalDeviceFeatures,
    v12: &mut vk::PhysicalDeviceVulkan12Features<'_>,
    sync2: &mut vk::PhysicalDeviceSynchronization2Features<'_>,
    dynamic_rendering: &mut vk::PhysicalDeviceDynamicRenderingFeatures<'_>,
) {
    let want = wanted_features();
    core.occlusion_query_precise |= want.core.occlusion_query_precise;
    core.fragment_stores_and_atomics |= want.core.fragment_stores_and_atomics;
    v12.host_query_reset |= want.host_query_reset as vk::Bool32;
    sync2.synchronization2 |= want.synchronization2 as vk::Bool32;
    dynamic_rendering.dynamic_rendering |= want.dynamic_rendering as vk::Bool32;
}

/// Every required feature set, from the one table the check also reads.
fn wanted_features() -> Features {
    let mut want = Features::default();
    for r in REQUIRED {
        (r.set)(&mut want);
    }
    want
}

/// Checks that a physical device and queue family can run the crate: Vulkan 1.2 or newer, the
/// extensions of [`required_device_extensions`] and the features of
/// [`enable_required_features`] supported, and the family able to do graphics, compute and
/// timestamps. It can only check support: Vulkan cannot be asked which features a device was
/// created with, so enabling them stays the engine's promise.
pub fn check_device_support(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
    queue_family: u32,
) -> VkResult<()> {
    external_chosen(instance, physical, queue_family).map(|_| ())
}

/// The [`Chosen`] of an engine's device, or why it cannot be used.
pub(crate) fn external_chosen(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
    queue_family: u32,
) -> VkResult<Chosen> {
    // SAFETY: `physical` comes from `instance` (the caller's promise, see Gpu::from_external).
    let props = unsafe { instance.get_physical_device_properties(physical) };
    let name = props
        .device_name_as_c_str()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|_| "<unnamed>".into());
    if props.api_version < vk::API_VERSION_1_2 {
        return Err(VkError::VersionTooOld {
            found: version_string(props.api_version),
            needed: "1.2",
        });
    }
    let exts = device_extensions(instance, physical);
    for needed in required_extensions(props.api_version) {
        if !exts.iter().any(|e| e.as_c_str() == needed) {
            return Err(VkError::MissingExtension(
                needed.to_str().unwrap_or("<extension>"),
            ));
        }
    }
    if let Some(feature) = missing_feature(instance, physical) {
        return Err(VkError::MissingFeature {
            device: name,
            feature,
        });
    }
    // SAFETY: plain query.
    let families = unsafe { instance.get_physical_device_queue_family_properties(physical) };
    let family = families.get(queue_family as usize).ok_or_else(|| {
        VkError::InvalidArgument(format!(
            "queue family {queue_family} of a device with {}",
            families.len()
        ))
    })?;
    let flags_ok = family
        .queue_flags
        .contains(vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE);
    if !flags_ok || family.timestamp_valid_bits == 0 {
        return Err(VkError::InvalidArgument(format!(
            "queue family {queue_family} ({:?}, {} timestamp bits) lacks graphics, compute or timestamps",
            family.queue_flags, family.timestamp_valid_bits
        )));
    }
    Ok(Chosen {
        physical,
        name,
        api_version: props.api_version,
        queue_family,
        properties: props,
        timestamp_valid_bits: family.timestamp_valid_bits,
    })
}
