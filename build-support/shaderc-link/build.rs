//! Emits the link lines for Debian/Ubuntu's static shaderc, glslang and SPIRV-Tools archives.
//!
//! Only when every archive exists in the directory that `SHADERC_LIB_DIR` names (which
//! `.cargo/config.toml` sets to the distro's library directory) are the lines emitted; anywhere
//! else nothing is added and shaderc-sys resolves shaderc its own way.

use std::path::Path;

/// In link order: a static archive must come before the archives that resolve its symbols.
/// `shaderc_combined` is listed again even though shaderc-sys links it too, because the linker
/// may see shaderc-sys's copy after these, and then nothing would pull the glslang objects.
const ARCHIVES: &[&str] = &[
    "shaderc_combined",
    "glslang",
    "MachineIndependent",
    "OSDependent",
    "GenericCodeGen",
    "OGLCompiler",
    "SPIRV",
    "SPIRV-Tools-opt",
    "SPIRV-Tools",
];

fn main() {
    println!("cargo:rerun-if-env-changed=SHADERC_LIB_DIR");
    let Some(dir) = std::env::var_os("SHADERC_LIB_DIR") else {
        return;
    };
    let dir = Path::new(&dir);
    let all_present = ARCHIVES
        .iter()
        .all(|name| dir.join(format!("lib{name}.a")).is_file());
    // Debian's libshaderc_combined.a is small because glslang is missing from it; a Vulkan SDK's
    // copy is complete and needs none of this. glslang's own archive is the tell.
    if !all_present {
        return;
    }
    println!("cargo:rustc-link-search=native={}", dir.display());
    for name in ARCHIVES {
        println!("cargo:rustc-link-lib=static={name}");
    }
    println!("cargo:rustc-link-lib=dylib=stdc++");
    println!("cargo:rustc-env=LAYERED_AO_SHADERC_DISTRO_LINK=1");
}
