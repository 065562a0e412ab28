//! Vulkan values in serialized files (`plan.json`) by their Vulkan names (`R32_SFLOAT`), as
//! the plan's text prints them: a reader greps the same name in both and in the spec.

use ash::vk;
use serde::{Serialize, Serializer};

/// A format by its Vulkan name.
pub fn format<S: Serializer>(format: &vk::Format, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(&format_args!("{format:?}"))
}

/// An optional (format, byte offset) pair, as `{"format": name, "offset_bytes": n}` or null.
pub fn format_at<S: Serializer>(value: &Option<(vk::Format, u32)>, s: S) -> Result<S::Ok, S::Error> {
    #[derive(Serialize)]
    struct At {
        #[serde(serialize_with = "format")]
        format: vk::Format,
        offset_bytes: u32,
    }
    match value {
        Some((format, offset_bytes)) => s.serialize_some(&At {
            format: *format,
            offset_bytes: *offset_bytes,
        }),
        None => s.serialize_none(),
    }
}

/// An optional format by its Vulkan name, or null.
pub fn optional_format<S: Serializer>(value: &Option<vk::Format>, s: S) -> Result<S::Ok, S::Error> {
    match value {
        Some(f) => s.collect_str(&format_args!("{f:?}")),
        None => s.serialize_none(),
    }
}
