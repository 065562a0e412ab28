//! Instance creation: Vulkan 1.3 requested (1.2 accepted), the Khronos validation layer with
//! synchronization validation when asked for, and a debug messenger feeding the monitor.

use super::error::{Check, VkError, VkResult};
use super::validation::{self, ValidationMonitor};
use ash::vk;
use std::ffi::CStr;
use std::sync::Arc;

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Environment variable that turns validation on for any program using the crate
/// (`LAYERED_AO_VALIDATION=1`), so examples can be run validated without a flag of their own.
pub const VALIDATION_ENV: &str = "LAYERED_AO_VALIDATION";

/// Whether the environment asks for validation.
pub fn validation_requested_by_env() -> bool {
    std::env::var(VALIDATION_ENV).is_ok_and(|v| !v.is_empty() && v != "0")
}

/// An instance with its optional debug messenger. Destroys both on drop (messenger first),
/// unless it is an engine's instance borrowed by [`Instance::borrowed`].
pub(crate) struct Instance {
    /// Never read, but owning it keeps libvulkan loaded for as long as the instance exists;
    /// `None` for an engine's instance (the engine keeps its own loader alive).
    #[allow(dead_code)]
    pub entry: Option<ash::Entry>,
    pub raw: ash::Instance,
    pub api_version: u32,
    /// False for an engine's instance: the crate never destroys what it did not create.
    owned: bool,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    /// Keeps the callback's `user_data` alive while the messenger exists.
    pub monitor: Option<Arc<ValidationMonitor>>,
}

impl Instance {
    pub fn new(app_name: &CStr, validation: bool) -> VkResult<Self> {
        // SAFETY: loading libvulkan runs its initialisers; nothing else in the process depends
        // on it being unloaded while the entry is alive, and `Entry` keeps it loaded.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| VkError::Loader(e.to_string()))?;
        // SAFETY: plain query; a 1.0 loader returns None here.
        let loader_version = unsafe { entry.try_enumerate_instance_version() }
            .check("vkEnumerateInstanceVersion")?
            .unwrap_or(vk::API_VERSION_1_0);
        if loader_version < vk::API_VERSION_1_2 {
            return Err(VkError::VersionTooOld {
                found: version_string(loader_version),
                needed: "1.2",
            });
        }
        let api_version = loader_version.min(vk::API_VERSION_1_3);

        let mut layers = Vec::new();
        let mut extensions = Vec::new();
        if validation {
            // SAFETY: plain query.
            let available = unsafe { entry.enumerate_instance_layer_properties() }
                .check("vkEnumerateInstanceLayerProperties")?;
            let found = available
                .iter()
                .any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == VALIDATION_LAYER));
            if !found {
                return Err(VkError::MissingLayer("VK_LAYER_KHRONOS_validation"));
            }
            layers.push(VALIDATION_LAYER.as_ptr());
            extensions.push(ash::ext::debug_utils::NAME.as_ptr());
            extensions.push(ash::ext::validation_features::NAME.as_ptr());
        }

        let app = vk::ApplicationInfo::default()
            .application_name(app_name)
            .engine_name(c"layered-ao")
            .api_version(api_version);
        // Synchronization validation is off by default in the layer; without it hazards such as
        // a missing barrier between two dispatches go unreported (verified by removing one).
        let enabled_features = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut features =
            vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled_features);
        let monitor = validation.then(ValidationMonitor::new);
        let user_data = monitor
            .as_ref()
            .map_or(std::ptr::null_mut(), |m| Arc::as_ptr(m) as *mut std::ffi::c_void);
        // This create-info is chained into the instance create-info so that instance creation and
        // destruction are covered too; the long-lived messenger gets a create-info of its own.
        let mut instance_messenger = messenger_info(user_data);
        let mut info = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layers)
            .enabled_extension_names(&extensions);
        if validation {
            info = info.push_next(&mut features).push_next(&mut instance_messenger);
        }
        // SAFETY: every pointer in `info` refers to locals that outlive the call.
        let raw = unsafe { entry.create_instance(&info, None) }.check("vkCreateInstance")?;

        let debug = if validation {
            let loader = ash::ext::debug_utils::Instance::new(&entry, &raw);
            let info = messenger_info(user_data);
            // SAFETY: the instance is valid and was created with VK_EXT_debug_utils enabled.
            match unsafe { loader.create_debug_utils_messenger(&info, None) } {
                Ok(m) => Some((loader, m)),
                Err(result) => {
                    // SAFETY: nothing else was created from this instance yet.
                    unsafe { raw.destroy_instance(None) };
                    return Err(VkError::Api {
                        call: "vkCreateDebugUtilsMessengerEXT",
                        result,
                    });
                }
            }
        } else {
            None
        };

        Ok(Self {
            entry: Some(entry),
            raw,
            api_version,
            owned: true,
            debug,
            monitor,
        })
    }

    /// An engine's instance, used but never destroyed. `api_version` is the `apiVersion` the
    /// engine created it with; the engine owns validation and its messenger.
    pub fn borrowed(raw: ash::Instance, api_version: u32) -> Self {
        Self {
            entry: None,
            raw,
            api_version,
            owned: false,
            debug: None,
            monitor: None,
        }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if !self.owned {
            return;
        }
        // SAFETY: the owner (GpuShared) destroys every child object first; the messenger goes
        // before the instance, and the monitor it points to outlives both (held in `self`).
        unsafe {
            if let Some((loader, messenger)) = self.debug.take() {
                loader.destroy_debug_utils_messenger(messenger, None);
            }
            self.raw.destroy_instance(None);
        }
    }
}

pub(crate) fn messenger_info(
    user_data: *mut std::ffi::c_void,
) -> vk::DebugUtilsMessengerCreateInfoEXT<'static> {
    let mut info = vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(validation::severities())
        .message_type(validation::message_types())
        .pfn_user_callback(Some(validation::callback));
    info.p_user_data = user_data;
    info
}

pub(crate) fn version_string(v: u32) -> String {
    format!(
        "{}.{}.{}",
        vk::api_version_major(v),
        vk::api_version_minor(v),
        vk::api_version_patch(v)
    )
}
