//! The errors of the Vulkan layer. Every fallible driver call maps to [`VkError::Api`] with the
//! name of the call, so a failure says where it happened.

use ash::vk;
use std::fmt;

#[derive(Debug)]
#[non_exhaustive]
pub enum VkError {
    /// The Vulkan loader (libvulkan) could not be found or loaded.
    Loader(String),
    /// A Vulkan call returned an error code.
    Api { call: &'static str, result: vk::Result },
    /// The instance or device lacks the Vulkan version the crate needs.
    VersionTooOld { found: String, needed: &'static str },
    /// A requested instance layer is not installed.
    MissingLayer(&'static str),
    /// A required instance or device extension is not available.
    MissingExtension(&'static str),
    /// No physical device fits the request; `devices` lists what exists and why each was refused.
    NoSuitableDevice { request: String, devices: Vec<String> },
    /// The chosen device lacks a feature the crate needs; `feature` is its Vulkan name.
    MissingFeature { device: String, feature: &'static str },
    /// Device memory could not be allocated (or another allocator failure).
    Allocation(gpu_allocator::AllocationError),
    /// The resource does not fit the device's memory heap next to what the crate already
    /// holds; nothing was allocated and everything created before stays usable.
    OutOfDeviceMemory {
        what: String,
        requested_bytes: u64,
        live_bytes: u64,
        heap_bytes: u64,
    },
    /// No shader module of that name was compiled into the crate.
    UnknownShader(String),
    /// A call was made with arguments the layer refuses (sizes, formats, counts).
    InvalidArgument(String),
    /// The context was made from an engine's device without a queue (recording only), and the
    /// call needs to submit.
    NoQueue,
    /// An image lacks usage flags a use needs; `image` names it.
    MissingUsage {
        image: String,
        needed: vk::ImageUsageFlags,
        has: vk::ImageUsageFlags,
    },
    /// The format cannot be used the way asked: not accepted by the crate for that role, or
    /// without the format features on this device (`reason` says which).
    UnsupportedFormat {
        image: String,
        format: vk::Format,
        reason: String,
    },
}

impl fmt::Display for VkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            VkError::Loader(e) => write!(f, "cannot load the Vulkan loader: {e}"),
            VkError::Api { call, result } => write!(f, "{call} failed: {result}"),
            VkError::VersionTooOld { found, needed } => {
                write!(f, "Vulkan {found} found, {needed} or newer needed")
            }
            VkError::MissingLayer(l) => write!(
                f,
                "instance layer {l} is not installed (Debian/Ubuntu: apt-get install vulkan-validationlayers)"
            ),
            VkError::MissingExtension(e) => write!(f, "required extension {e} is not available"),
            VkError::NoSuitableDevice { request, devices } => {
                write!(f, "no Vulkan device fits {request}; devices:")?;
                if devices.is_empty() {
                    write!(f, " none (is a Vulkan driver installed?)")?;
                }
                for d in devices {
                    write!(f, "\n  {d}")?;
                }
                Ok(())
            }
            VkError::MissingFeature { device, feature } => {
                write!(f, "device {device} lacks the required feature {feature}")
            }
            VkError::Allocation(e) => write!(f, "device memory allocation failed: {e}"),
            VkError::OutOfDeviceMemory {
                what,
                requested_bytes,
                live_bytes,
                heap_bytes,
            } => write!(
                f,
                "out of device memory: {what} needs {:.1} MiB, the crate holds {:.1} MiB of the \
                 device's {:.1} MiB heap",
                *requested_bytes as f64 / MIB,
                *live_bytes as f64 / MIB,
                *heap_bytes as f64 / MIB
            ),
            VkError::UnknownShader(n) => write!(f, "no shader named {n} was compiled into the crate"),
            VkError::InvalidArgument(m) => write!(f, "invalid argument: {m}"),
            VkError::NoQueue => write!(
                f,
                "this context was made from an engine's device without a queue: it only records"
            ),
            VkError::MissingUsage { image, needed, has } => {
                write!(f, "image {image} has usage {has:?}, needs {needed:?}")
            }
            VkError::UnsupportedFormat {
                image,
                format,
                reason,
            } => {
                write!(f, "image {image}: format {format:?} {reason}")
            }
        }
    }
}

impl std::error::Error for VkError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            VkError::Allocation(e) => Some(e),
            _ => None,
        }
    }
}

impl From<gpu_allocator::AllocationError> for VkError {
    fn from(e: gpu_allocator::AllocationError) -> Self {
        VkError::Allocation(e)
    }
}

/// Maps a raw Vulkan result to [`VkError::Api`] naming the call.
pub(crate) trait Check<T> {
    fn check(self, call: &'static str) -> Result<T, VkError>;
}

impl<T> Check<T> for Result<T, vk::Result> {
    fn check(self, call: &'static str) -> Result<T, VkError> {
        self.map_err(|result| VkError::Api { call, result })
    }
}

pub type VkResult<T> = Result<T, VkError>;

const MIB: f64 = 1024.0 * 1024.0;
