//! Build-time helper for `layered-ao`.
//!
//! Debian and Ubuntu ship `libshaderc_combined.a` with only shaderc's own objects; the glslang
//! and SPIRV-Tools objects it needs live in separate static archives. This crate's build script
//! adds those archives to the link line of whatever depends on it (here: the main crate's build
//! script, which runs shaderc). It has no code of its own beyond [`linked`], which a dependent
//! calls so that the crate, and with it the link lines, is actually linked.

/// Whether the distro's static archives were found and added to the link line.
///
/// `false` means shaderc-sys is left to its own lookup (a Vulkan SDK, a system library that
/// works, or its source build).
pub fn linked() -> bool {
    option_env!("LAYERED_AO_SHADERC_DISTRO_LINK") == Some("1")
}
