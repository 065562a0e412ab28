//! Provides the SPIR-V of every shader in `shaders-glsl/` as `OUT_DIR/shaders.rs`.
//!
//! The SPIR-V is committed in `shaders-spirv/` (`<name>.spv` per shader), so building the crate,
//! as a dependency too, needs no shader compiler. `shaders-spirv/manifest.txt` records a hash of
//! everything the SPIR-V was compiled from (the GLSL, the constants of `src/limits.rs`, the
//! compiler options); a build whose sources no longer match that hash fails instead of embedding
//! stale code.
//!
//! With the feature `compile-shaders` every shader is compiled fresh by `glslc` (shaderc's own
//! front end over glslang; `GLSLC` may name another copy) and the build fails where the
//! committed SPIR-V differs. `LAYERED_AO_UPDATE_SPIRV=1` (what `scripts/update-spirv` sets)
//! writes the fresh SPIR-V into `shaders-spirv/` instead.
//!
//! - The stage comes from the extension: `.comp` compute, `.vert` vertex, `.frag` fragment.
//!   Files ending in `.glsl` are headers, only reachable through `#include`.
//! - `#include "x.glsl"` resolves next to the including file first, then in
//!   `shaders-glsl/include/`, then in the generated `OUT_DIR/include/` (`limits.glsl`).
//! - Warnings are errors; a GLSL error fails the build and prints glslang's `file:line:` message.
//! - The output is `OUT_DIR/shaders.rs`: one `pub const` of `u32` words per module plus a
//!   name-indexed table, so the crate gets correctly aligned SPIR-V without any unsafe cast.
//!
//! The target is Vulkan 1.2 / SPIR-V 1.5: SPIR-V 1.6 would use `LocalSizeId`, which the
//! validation layer rejects unless `maintenance4` is enabled.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The constants the host and the shaders share, from the file the crate compiles.
#[allow(dead_code)]
mod limits {
    include!("src/limits.rs");
}

/// Every constant of `src/limits.rs`, written as a `#define` into `limits.glsl`.
const SHARED_CONSTANTS: &[(&str, u32)] = &[
    ("MAX_LAYERS", limits::MAX_LAYERS),
    ("WORKGROUP_SIZE_PX", limits::WORKGROUP_SIZE_PX),
    ("TILE_PX", limits::TILE_PX),
];

/// glslc's options besides stage, include paths and files; part of the manifest's hash, so a
/// change here marks the committed SPIR-V stale.
const GLSLC_OPTIONS: &[&str] = &["--target-env=vulkan1.2", "--target-spv=spv1.5", "-O", "-Werror"];

const SPIRV_MAGIC: u32 = 0x0723_0203;
const MANIFEST: &str = "manifest.txt";
const HASH_KEY: &str = "inputs-fnv1a64 = ";
const COMPILER_KEY: &str = "compiler = ";
const UPDATE_VAR: &str = "LAYERED_AO_UPDATE_SPIRV";

struct Shader {
    /// Path under `shaders-glsl/` with `/` separators, e.g. `roundtrip.comp`.
    name: String,
    source: PathBuf,
    stage: &'static str,
}

fn main() {
    let root = PathBuf::from(env("CARGO_MANIFEST_DIR"));
    let out_dir = PathBuf::from(env("OUT_DIR"));
    let shader_dir = root.join("shaders-glsl");
    let include_dir = shader_dir.join("include");
    let spirv_dir = root.join("shaders-spirv");
    let limits_rs = root.join("src").join("limits.rs");

    let mut files = Vec::new();
    collect_files(&shader_dir, &mut files);
    files.sort();
    // Watching the directories catches added and removed files, not only edited ones.
    for dir in [&shader_dir, &include_dir, &spirv_dir] {
        println!("cargo:rerun-if-changed={}", dir.display());
    }
    for file in &files {
        println!("cargo:rerun-if-changed={}", file.display());
    }
    println!("cargo:rerun-if-changed={}", limits_rs.display());
    println!("cargo:rerun-if-env-changed={UPDATE_VAR}");
    println!("cargo:rerun-if-env-changed=GLSLC");

    let limits_glsl = limits_header(&limits_rs);
    let generated_include = out_dir.join("include");
    create_dir(&generated_include);
    write(&generated_include.join("limits.glsl"), limits_glsl.as_bytes());

    let shaders: Vec<Shader> = files
        .iter()
        .filter_map(|file| {
            let stage = stage_of(file)?;
            Some(Shader {
                name: relative_name(file, &shader_dir),
                source: file.clone(),
                stage,
            })
        })
        .collect();
    let hash = inputs_hash(&files, &shader_dir, &limits_glsl);

    let update = std::env::var_os(UPDATE_VAR).is_some_and(|v| v == "1");
    let compile = update || std::env::var_os("CARGO_FEATURE_COMPILE_SHADERS").is_some();
    let modules = if compile {
        let fresh_dir = out_dir.join("spirv");
        let fresh = compile_all(&shaders, &include_dir, &generated_include, &fresh_dir);
        if update {
            write_committed(&spirv_dir, &shaders, &fresh, hash);
        } else {
            check_committed(&spirv_dir, &shaders, &fresh, hash);
        }
        fresh
    } else {
        load_committed(&spirv_dir, &shaders, hash)
    };

    write(
        &out_dir.join("shaders.rs"),
        generated_rust(&shaders, &modules).as_bytes(),
    );
}

fn env(name: &str) -> std::ffi::OsString {
    std::env::var_os(name).unwrap_or_else(|| panic!("cargo sets {name} for build scripts"))
}

/// `limits.glsl`: a `#define` per constant, after checking that the list above names every
/// constant the file declares (one added there and not here would silently not reach GLSL).
fn limits_header(limits_rs: &Path) -> String {
    let text = read_text(limits_rs);
    for line in text.lines() {
        let Some(rest) = line.trim_start().strip_prefix("pub const ") else {
            continue;
        };
        let name = rest.split(':').next().unwrap_or_default().trim();
        if !SHARED_CONSTANTS.iter().any(|(n, _)| *n == name) {
            panic!(
                "src/limits.rs declares `{name}`: add it to SHARED_CONSTANTS in build.rs so the \
                 shaders get it"
            );
        }
    }
    let mut glsl = String::from(
        "// Generated by build.rs from src/limits.rs (which says why each value is what it is).\n\
         #ifndef LAYERED_AO_LIMITS_GLSL\n\
         #define LAYERED_AO_LIMITS_GLSL\n",
    );
    for (name, value) in SHARED_CONSTANTS {
        // Plain literals, as the ones they replace, so the SPIR-V stays the same: NAME is an int
        // (layout qualifiers, int arithmetic), NAME_U a uint (uint(NAME) would add a conversion).
        let _ = writeln!(glsl, "#define {name} {value}\n#define {name}_U {value}u");
    }
    glsl.push_str("#endif\n");
    glsl
}

/// FNV-1a over every input of the compile: each file under `shaders-glsl/` by name and content
/// (line endings normalised, so a checkout with CRLF hashes the same), the generated header and
/// the options. Detects staleness, nothing more: it needs no compiler and no dependency.
fn inputs_hash(files: &[PathBuf], shader_dir: &Path, limits_glsl: &str) -> u64 {
    let mut h = Fnv::new();
    for file in files {
        h.field(relative_name(file, shader_dir).as_bytes());
        h.field(read_text(file).replace("\r\n", "\n").as_bytes());
    }
    h.field(b"include/limits.glsl (generated)");
    h.field(limits_glsl.as_bytes());
    for option in GLSLC_OPTIONS {
        h.field(option.as_bytes());
    }
    h.0
}

struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    /// Length first, so that field boundaries are part of the hash.
    fn field(&mut self, bytes: &[u8]) {
        for b in (bytes.len() as u64).to_le_bytes().iter().chain(bytes) {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

fn glslc() -> std::ffi::OsString {
    std::env::var_os("GLSLC").unwrap_or_else(|| "glslc".into())
}

/// Compiles every shader with glslc, all at once (one process each), and returns their words.
fn compile_all(
    shaders: &[Shader],
    include_dir: &Path,
    generated_include: &Path,
    out: &Path,
) -> Vec<Vec<u32>> {
    let spawned: Vec<_> = shaders
        .iter()
        .map(|shader| {
            let output = out.join(format!("{}.spv", shader.name));
            if let Some(parent) = output.parent() {
                create_dir(parent);
            }
            let child = Command::new(glslc())
                .args(GLSLC_OPTIONS)
                .arg(format!("-fshader-stage={}", shader.stage))
                .arg("-I")
                .arg(include_dir)
                .arg("-I")
                .arg(generated_include)
                .arg("-o")
                .arg(&output)
                .arg(&shader.source)
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap_or_else(|e| {
                    panic!(
                        "feature `compile-shaders` runs glslc, which could not be started ({e}): install it \
                         (Debian/Ubuntu: `apt-get install glslc`; it also comes with the Vulkan SDK) or \
                         set GLSLC to its path"
                    )
                });
            (child, output)
        })
        .collect();

    let mut failures = 0;
    let mut modules = Vec::new();
    for ((child, output), shader) in spawned.into_iter().zip(shaders) {
        let result = child
            .wait_with_output()
            .unwrap_or_else(|e| panic!("glslc on {}: {e}", shader.name));
        // glslang's messages, `file:line: error: ...`; with -Werror a warning is a failure too.
        eprint!("{}", String::from_utf8_lossy(&result.stderr));
        eprint!("{}", String::from_utf8_lossy(&result.stdout));
        if !result.status.success() {
            failures += 1;
            continue;
        }
        let bytes =
            std::fs::read(&output).unwrap_or_else(|e| panic!("cannot read {}: {e}", output.display()));
        modules.push(words(&bytes).unwrap_or_else(|e| panic!("glslc's {}: {e}", output.display())));
    }
    if failures > 0 {
        panic!("{failures} GLSL file(s) failed to compile; glslang's messages above give file and line");
    }
    modules
}

fn compiler_version() -> String {
    let output = Command::new(glslc()).arg("--version").output();
    let Ok(output) = output else {
        return "unknown".into();
    };
    // shaderc, spirv-tools and glslang versions, up to the first blank line.
    let text = String::from_utf8_lossy(&output.stdout).into_owned();
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .take_while(|l| !l.is_empty())
        .collect();
    lines.join(", ")
}

fn committed_path(spirv_dir: &Path, shader: &Shader) -> PathBuf {
    spirv_dir.join(format!("{}.spv", shader.name))
}

/// What `manifest.txt` says: the inputs' hash and the compiler that produced the files.
fn read_manifest(spirv_dir: &Path) -> (Option<u64>, String) {
    let text = std::fs::read_to_string(spirv_dir.join(MANIFEST)).unwrap_or_default();
    let field = |key: &str| text.lines().find_map(|l| l.strip_prefix(key)).map(str::trim);
    let hash = field(HASH_KEY).and_then(|h| u64::from_str_radix(h, 16).ok());
    (hash, field(COMPILER_KEY).unwrap_or("unknown").to_string())
}

fn load_committed(spirv_dir: &Path, shaders: &[Shader], hash: u64) -> Vec<Vec<u32>> {
    let (committed_hash, _) = read_manifest(spirv_dir);
    if committed_hash != Some(hash) {
        panic!(
            "shaders-spirv/ was compiled from other sources than shaders-glsl/ and src/limits.rs hold now: \
             run `bash scripts/update-spirv` (needs glslc) and commit shaders-spirv/"
        );
    }
    shaders
        .iter()
        .map(|shader| {
            let path = committed_path(spirv_dir, shader);
            let bytes = std::fs::read(&path).unwrap_or_else(|e| {
                panic!(
                    "cannot read {} ({e}): run `bash scripts/update-spirv`",
                    path.display()
                )
            });
            words(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        })
        .collect()
}

/// Fails the build, listing every difference, unless the committed SPIR-V equals the fresh one.
fn check_committed(spirv_dir: &Path, shaders: &[Shader], fresh: &[Vec<u32>], hash: u64) {
    let mut problems = Vec::new();
    for (shader, words_now) in shaders.iter().zip(fresh) {
        let path = committed_path(spirv_dir, shader);
        match std::fs::read(&path).map(|b| words(&b)) {
            Ok(Ok(committed)) if committed == *words_now => {}
            Ok(Ok(_)) => problems.push(format!("{}.spv differs from a fresh compile", shader.name)),
            Ok(Err(e)) => problems.push(format!("{}.spv: {e}", shader.name)),
            Err(e) => problems.push(format!("{}.spv: {e}", shader.name)),
        }
    }
    for extra in committed_files(spirv_dir) {
        if !shaders.iter().any(|s| format!("{}.spv", s.name) == extra) {
            problems.push(format!("{extra} has no source in shaders-glsl/"));
        }
    }
    let (committed_hash, committed_compiler) = read_manifest(spirv_dir);
    if committed_hash != Some(hash) {
        problems.push(format!("{MANIFEST}: the hash of the sources differs"));
    }
    if !problems.is_empty() {
        panic!(
            "shaders-spirv/ does not match a fresh compile of shaders-glsl/:\n  {}\n\
             Run `bash scripts/update-spirv` and commit shaders-spirv/. (This glslc: {}; the committed \
             files: {committed_compiler}.)",
            problems.join("\n  "),
            compiler_version()
        );
    }
}

/// Replaces the committed SPIR-V with the fresh compile (`scripts/update-spirv`).
fn write_committed(spirv_dir: &Path, shaders: &[Shader], fresh: &[Vec<u32>], hash: u64) {
    for extra in committed_files(spirv_dir) {
        if !shaders.iter().any(|s| format!("{}.spv", s.name) == extra) {
            let path = spirv_dir.join(&extra);
            std::fs::remove_file(&path).unwrap_or_else(|e| panic!("cannot remove {}: {e}", path.display()));
        }
    }
    for (shader, module) in shaders.iter().zip(fresh) {
        let path = committed_path(spirv_dir, shader);
        if let Some(parent) = path.parent() {
            create_dir(parent);
        }
        let bytes: Vec<u8> = module.iter().flat_map(|w| w.to_le_bytes()).collect();
        write(&path, &bytes);
    }
    let manifest = format!(
        "# Written by scripts/update-spirv. build.rs embeds the .spv files beside this one only while\n\
         # the hash of their sources (shaders-glsl/, src/limits.rs, glslc's options) matches.\n\
         {HASH_KEY}{hash:016x}\n\
         {COMPILER_KEY}{}\n",
        compiler_version()
    );
    write(&spirv_dir.join(MANIFEST), manifest.as_bytes());
}

/// The `.spv` files under `shaders-spirv/`, as paths relative to it.
fn committed_files(spirv_dir: &Path) -> Vec<String> {
    if !spirv_dir.is_dir() {
        return Vec::new();
    }
    let mut files = Vec::new();
    collect_files(spirv_dir, &mut files);
    files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "spv"))
        .map(|f| relative_name(f, spirv_dir))
        .collect()
}

/// Little-endian SPIR-V bytes as words (the committed files and glslc's output on the hosts
/// this builds on); the magic number rejects anything else.
fn words(bytes: &[u8]) -> Result<Vec<u32>, String> {
    if !bytes.len().is_multiple_of(4) || bytes.len() < 20 {
        return Err(format!("{} bytes is not a SPIR-V module", bytes.len()));
    }
    let words: Vec<u32> = bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if words[0] != SPIRV_MAGIC {
        return Err(format!(
            "first word 0x{:08x} is not the SPIR-V magic number",
            words[0]
        ));
    }
    Ok(words)
}

fn generated_rust(shaders: &[Shader], modules: &[Vec<u32>]) -> String {
    let mut generated = String::from(
        "// Generated by build.rs from shaders-spirv/ (compiled from shaders-glsl/). Do not edit.\n\
         /// Every compiled module, by its file name (for example `roundtrip.comp`).\n",
    );
    let mut table = String::from("pub static ALL: &[(&str, &[u32])] = &[\n");
    for (shader, words) in shaders.iter().zip(modules) {
        let name = &shader.name;
        let ident = const_name(name);
        let _ = writeln!(generated, "/// SPIR-V of `shaders-glsl/{name}`.");
        let _ = write!(generated, "pub const {ident}: &[u32] = &[");
        for (i, w) in words.iter().enumerate() {
            if i % 8 == 0 {
                generated.push_str("\n    ");
            }
            let _ = write!(generated, "0x{w:08x}, ");
        }
        generated.push_str("\n];\n");
        let _ = writeln!(table, "    (\"{name}\", {ident}),");
    }
    table.push_str("];\n");
    generated.push_str(&table);
    generated
}

fn collect_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries =
        std::fs::read_dir(dir).unwrap_or_else(|e| panic!("cannot read directory {}: {e}", dir.display()));
    for entry in entries {
        let path = entry
            .unwrap_or_else(|e| panic!("cannot read directory {}: {e}", dir.display()))
            .path();
        if path.is_dir() {
            collect_files(&path, out);
        } else {
            out.push(path);
        }
    }
}

fn relative_name(path: &Path, dir: &Path) -> String {
    path.strip_prefix(dir)
        .unwrap_or_else(|_| panic!("{} is not under {}", path.display(), dir.display()))
        .to_string_lossy()
        .replace('\\', "/")
}

/// glslc's `-fshader-stage` value for a source file, `None` for headers and anything else.
fn stage_of(path: &Path) -> Option<&'static str> {
    match path.extension()?.to_str()? {
        "comp" => Some("compute"),
        "vert" => Some("vertex"),
        "frag" => Some("fragment"),
        _ => None,
    }
}

/// `roundtrip.comp` -> `ROUNDTRIP_COMP`; `sub/x-y.frag` -> `SUB_X_Y_FRAG`.
fn const_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect()
}

fn read_text(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

fn create_dir(path: &Path) {
    std::fs::create_dir_all(path).unwrap_or_else(|e| panic!("cannot create {}: {e}", path.display()));
}
