//! The validation monitor: counts what the Khronos validation layer reports.
//!
//! The debug-utils callback runs inside the driver, in an `extern "system"` function, where a
//! panic would abort the process. So it never panics and never asserts: it counts errors and
//! warnings and keeps the first messages, and tests check the counts afterwards (see
//! [`ValidationMonitor::assert_clean`]).

use ash::vk;
use std::ffi::CStr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Message IDs that are known false positives, with the reason. Only ever filter by ID, never
/// by text, and only with a reason that names the layer bug or the spec rule.
const IGNORED_MESSAGE_IDS: &[(i32, &str)] = &[];

/// How many messages are kept verbatim; the counters keep counting past this.
const KEPT_MESSAGES: usize = 64;

/// What the validation layer said, shared between the callback and the owner.
#[derive(Debug, Default)]
pub struct ValidationMonitor {
    errors: AtomicU64,
    warnings: AtomicU64,
    messages: Mutex<Vec<String>>,
}

/// A snapshot of the counters.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ValidationCounts {
    pub errors: u64,
    pub warnings: u64,
}

impl ValidationCounts {
    pub fn total(&self) -> u64 {
        self.errors + self.warnings
    }
}

impl ValidationMonitor {
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }

    pub fn counts(&self) -> ValidationCounts {
        ValidationCounts {
            errors: self.errors.load(Ordering::SeqCst),
            warnings: self.warnings.load(Ordering::SeqCst),
        }
    }

    /// The first messages received (at most 64), each prefixed with its severity.
    pub fn messages(&self) -> Vec<String> {
        self.messages
            .lock()
            .map(|m| m.clone())
            .unwrap_or_else(|poisoned| poisoned.into_inner().clone())
    }

    /// Forgets every message so far (used by tests that provoke a message on purpose).
    pub fn reset(&self) {
        self.errors.store(0, Ordering::SeqCst);
        self.warnings.store(0, Ordering::SeqCst);
        match self.messages.lock() {
            Ok(mut m) => m.clear(),
            Err(poisoned) => poisoned.into_inner().clear(),
        }
    }

    /// Panics with every kept message if any error or warning arrived. For tests.
    #[track_caller]
    pub fn assert_clean(&self) {
        let c = self.counts();
        assert!(
            c.total() == 0,
            "validation reported {} error(s) and {} warning(s):\n{}",
            c.errors,
            c.warnings,
            self.messages().join("\n")
        );
    }

    /// True if any kept message contains `needle` (used to check that a hazard was caught).
    pub fn any_message_contains(&self, needle: &str) -> bool {
        self.messages().iter().any(|m| m.contains(needle))
    }

    fn record(&self, severity: vk::DebugUtilsMessageSeverityFlagsEXT, id: i32, text: String) {
        if IGNORED_MESSAGE_IDS.iter().any(|(ignored, _)| *ignored == id) {
            return;
        }
        let label = if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
            self.errors.fetch_add(1, Ordering::SeqCst);
            "error"
        } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING) {
            self.warnings.fetch_add(1, Ordering::SeqCst);
            "warning"
        } else {
            return;
        };
        let mut kept = match self.messages.lock() {
            Ok(m) => m,
            Err(poisoned) => poisoned.into_inner(),
        };
        if kept.len() < KEPT_MESSAGES {
            kept.push(format!("[{label}] {text}"));
        }
    }
}

/// The severities the monitor asks for: warnings and errors only. Info and verbose messages
/// are not defects and would only cost time.
pub(crate) fn severities() -> vk::DebugUtilsMessageSeverityFlagsEXT {
    vk::DebugUtilsMessageSeverityFlagsEXT::WARNING | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
}

pub(crate) fn message_types() -> vk::DebugUtilsMessageTypeFlagsEXT {
    vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
        | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
        | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE
}

/// The debug-utils callback. `user_data` is a pointer obtained from `Arc::as_ptr` of the
/// monitor, kept alive by the instance wrapper for as long as the messenger exists.
pub(crate) unsafe extern "system" fn callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user_data: *mut std::ffi::c_void,
) -> vk::Bool32 {
    // Unwinding out of an `extern "system"` function aborts; contain anything that goes wrong.
    let _ = std::panic::catch_unwind(|| {
        if user_data.is_null() || data.is_null() {
            return;
        }
        // SAFETY: `user_data` is the `Arc<ValidationMonitor>` pointer that the instance wrapper
        // registered and keeps alive until after the messenger is destroyed; `data` is valid
        // for the duration of the callback per the Vulkan spec.
        let (monitor, data) = unsafe { (&*(user_data as *const ValidationMonitor), &*data) };
        let id = data.message_id_number;
        // SAFETY: the strings, when non-null, are NUL-terminated and live for the callback.
        let name = unsafe { cstr_or_empty(data.p_message_id_name) };
        let text = unsafe { cstr_or_empty(data.p_message) };
        monitor.record(severity, id, format!("{name} (0x{id:08x}): {text}"));
    });
    vk::FALSE
}

/// # Safety
/// `p` must be null or point to a NUL-terminated string that outlives the call.
unsafe fn cstr_or_empty(p: *const std::ffi::c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// A counting debug messenger attached to an engine's instance (see
/// [`attach_validation_monitor`]). Destroys the messenger on drop: drop it after the engine's
/// device (so that object-tracking reports at device destruction are counted) and before the
/// instance.
pub struct ValidationAttachment {
    loader: ash::ext::debug_utils::Instance,
    messenger: vk::DebugUtilsMessengerEXT,
    monitor: Arc<ValidationMonitor>,
}

impl ValidationAttachment {
    /// The counters; clone the `Arc` to read them after the attachment is gone.
    pub fn monitor(&self) -> &Arc<ValidationMonitor> {
        &self.monitor
    }
}

/// Attaches a messenger that counts warnings and errors into a [`ValidationMonitor`] to an
/// engine's instance, which must have been created with `VK_EXT_debug_utils` enabled (and the
/// validation layer, with synchronization validation through `VK_EXT_validation_features`,
/// for there to be anything to count).
///
/// # Safety
/// `instance` is live, was created from `entry` with `VK_EXT_debug_utils` enabled, and outlives
/// the returned attachment.
pub unsafe fn attach_validation_monitor(
    entry: &ash::Entry,
    instance: &ash::Instance,
) -> Result<ValidationAttachment, crate::vk::VkError> {
    let monitor = ValidationMonitor::new();
    let loader = ash::ext::debug_utils::Instance::new(entry, instance);
    let info = super::instance::messenger_info(Arc::as_ptr(&monitor) as *mut std::ffi::c_void);
    // SAFETY: the caller promises the instance is live with debug_utils enabled; the monitor
    // the callback points to is kept alive by the attachment until after the messenger is gone.
    let messenger = unsafe { loader.create_debug_utils_messenger(&info, None) }.map_err(|result| {
        crate::vk::VkError::Api {
            call: "vkCreateDebugUtilsMessengerEXT",
            result,
        }
    })?;
    Ok(ValidationAttachment {
        loader,
        messenger,
        monitor,
    })
}

impl Drop for ValidationAttachment {
    fn drop(&mut self) {
        // SAFETY: the messenger was created from this loader's instance, which the caller of
        // attach_validation_monitor keeps alive past the attachment.
        unsafe { self.loader.destroy_debug_utils_messenger(self.messenger, None) };
    }
}
