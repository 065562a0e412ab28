//! Reading a document: the container, the version, validation by the gltf crate, the buffers,
//! and the walk that turns the default scene into a [`Scene`](crate::scene::Scene).

use std::borrow::Cow;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::nodes::build_scene;
use super::{uri, GltfError, LoadOptions, LoadedScene, MAX_BUFFER_BYTES};

/// Everything the loader needs while walking one document.
pub(super) struct Ctx<'a> {
    pub file: &'a Path,
    pub buffers: Vec<Vec<u8>>,
    pub warnings: Vec<String>,
    pub skipped_non_triangle: usize,
    pub skipped_no_position: usize,
    /// Materials (by index) whose base-colour texture was ignored, each reported once.
    pub ignored_textures: BTreeSet<usize>,
    /// Primitives whose `COLOR_0` was ignored.
    pub ignored_vertex_colours: usize,
    /// Materials whose baseColorFactor had to be clamped into 0..=1.
    pub clamped_albedo: BTreeSet<usize>,
    /// `KHR_mesh_quantization` is declared: integer POSITION and NORMAL components are legal.
    pub quantization: bool,
}

impl Ctx<'_> {
    pub fn file(&self) -> PathBuf {
        self.file.to_path_buf()
    }
}

/// Reads one document (glTF JSON or GLB) whose external files lie relative to `base`; `file`
/// names it in errors and warnings.
pub(super) fn load(
    bytes: &[u8],
    base: Option<&Path>,
    file: &Path,
    options: &LoadOptions,
) -> Result<LoadedScene, GltfError> {
    let parse_err = |reason: String| GltfError::Parse {
        file: file.to_path_buf(),
        reason,
    };
    let (json, bin) = if bytes.starts_with(b"glTF") {
        let glb = split_glb(bytes).map_err(parse_err)?;
        (glb.json, glb.bin)
    } else {
        (Cow::Borrowed(bytes), None)
    };
    let mut root = gltf::json::Root::from_slice(&json).map_err(|e| parse_err(format!("JSON: {e}")))?;
    check_version(&root.asset, file)?;
    let quantization = root
        .extensions_used
        .iter()
        .chain(&root.extensions_required)
        .any(|e| e == MESH_QUANTIZATION);
    prepare_for_validation(&mut root).map_err(parse_err)?;
    let doc = gltf::Document::from_json(root).map_err(|e| parse_err(describe_gltf_error(&e)))?;

    let mut ctx = Ctx {
        file,
        buffers: Vec::new(),
        warnings: Vec::new(),
        skipped_non_triangle: 0,
        skipped_no_position: 0,
        ignored_textures: BTreeSet::new(),
        ignored_vertex_colours: 0,
        clamped_albedo: BTreeSet::new(),
        quantization,
    };
    ctx.buffers = resolve_buffers(&doc, base, bin.as_deref(), file, options)?;
    let scene = build_scene(&doc, &mut ctx)?;
    if ctx.skipped_non_triangle > 0 {
        ctx.warnings.push(format!(
            "{}: skipped {} non-triangle primitive(s) (points or lines)",
            file.display(),
            ctx.skipped_non_triangle
        ));
    }
    if ctx.skipped_no_position > 0 {
        ctx.warnings.push(format!(
            "{}: skipped {} primitive(s) without POSITION",
            file.display(),
            ctx.skipped_no_position
        ));
    }
    if !ctx.ignored_textures.is_empty() {
        ctx.warnings.push(format!(
            "{}: material(s) {:?}: base colour texture ignored: albedo is baseColorFactor",
            file.display(),
            ctx.ignored_textures
        ));
    }
    if ctx.ignored_vertex_colours > 0 {
        ctx.warnings.push(format!(
            "{}: COLOR_0 of {} primitive(s) ignored: albedo is baseColorFactor",
            file.display(),
            ctx.ignored_vertex_colours
        ));
    }
    if !ctx.clamped_albedo.is_empty() {
        ctx.warnings.push(format!(
            "{}: material(s) {:?}: baseColorFactor outside 0..=1, clamped",
            file.display(),
            ctx.clamped_albedo
        ));
    }
    let triangles: usize = scene
        .nodes
        .iter()
        .filter_map(|n| scene.meshes.get(n.mesh))
        .map(|m| m.indices.len() / 3)
        .sum();
    if triangles == 0 {
        return Err(GltfError::NoTriangles {
            file: file.to_path_buf(),
        });
    }
    Ok(LoadedScene {
        scene,
        warnings: ctx.warnings,
    })
}

/// The extension that allows integer vertex positions and normals; this loader decodes them.
const MESH_QUANTIZATION: &str = "KHR_mesh_quantization";

/// `major.minor` of a glTF version string, if it is one.
fn parse_version(v: &str) -> Option<(u32, u32)> {
    let (major, minor) = v.split_once('.')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !digits(major) || !digits(minor) {
        return None;
    }
    Some((major.parse().ok()?, minor.parse().ok()?))
}

/// Refuses assets of another major version than 2, and assets whose `minVersion` asks for
/// more than 2.0 (minor versions add features a 2.0 reader may ignore, unless the asset says
/// it needs them).
fn check_version(asset: &gltf::json::Asset, file: &Path) -> Result<(), GltfError> {
    let refuse = || GltfError::UnsupportedVersion {
        file: file.to_path_buf(),
        version: asset.version.clone(),
        min_version: asset.min_version.clone(),
    };
    let (major, _) = parse_version(&asset.version).ok_or_else(refuse)?;
    if major != 2 {
        return Err(refuse());
    }
    if let Some(min) = &asset.min_version {
        if parse_version(min).is_none_or(|needed| needed > (2, 0)) {
            return Err(refuse());
        }
    }
    Ok(())
}

/// Makes the document safe and lenient to validate. The gltf crate's validation indexes the
/// accessor list with each primitive's POSITION index before checking it (a bad index would
/// panic), so that is checked here first. It also requires POSITION `min`/`max`, which this
/// loader never uses (bounds come from the data): they are replaced by placeholders so that
/// files without them load, and so that a wrongly typed POSITION accessor is reported as
/// such by the reader rather than as a `min`/`max` mismatch. It also drops
/// `KHR_mesh_quantization` from `extensionsRequired`.
fn prepare_for_validation(root: &mut gltf::json::Root) -> Result<(), String> {
    use gltf::json::mesh::Semantic as JsonSemantic;
    use gltf::json::validation::Checked;
    // The gltf crate refuses every required extension it does not implement itself; this one
    // is implemented here (integer attributes are decoded by `read_vec3`).
    root.extensions_required.retain(|e| e != MESH_QUANTIZATION);
    let mut position_accessors = Vec::new();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if let Some(index) = prim.attributes.get(&Checked::Valid(JsonSemantic::Positions)) {
                if index.value() >= root.accessors.len() {
                    return Err(format!(
                        "meshes[{m}].primitives[{p}].attributes.POSITION: accessor {} does not \
                         exist ({} accessors)",
                        index.value(),
                        root.accessors.len()
                    ));
                }
                position_accessors.push(index.value());
            }
        }
    }
    let placeholder = || gltf::json::Value::from(vec![0.0f32; 3]);
    for index in position_accessors {
        if let Some(acc) = root.accessors.get_mut(index) {
            acc.min = Some(placeholder());
            acc.max = Some(placeholder());
        }
    }
    Ok(())
}

/// The gltf crate's error, as one line (validation errors list their JSON paths).
fn describe_gltf_error(e: &gltf::Error) -> String {
    match e {
        gltf::Error::Validation(list) => {
            // A handful is enough to find the problem; a broken file can have thousands.
            let shown: Vec<String> = list
                .iter()
                .take(5)
                .map(|(path, err)| format!("{path}: {err}"))
                .collect();
            let more = list.len().saturating_sub(shown.len());
            let tail = if more > 0 {
                format!(" (and {more} more)")
            } else {
                String::new()
            };
            format!("validation: {}{tail}", shown.join("; "))
        }
        other => other.to_string(),
    }
}

/// Splits a GLB container into its JSON chunk and optional BIN chunk with `gltf::Glb`, once
/// the header's length is checked: the crate subtracts the header size from it unchecked (a
/// length under 12 overflows) and reads on past it, so it is given exactly the declared bytes.
fn split_glb(bytes: &[u8]) -> Result<gltf::Glb<'_>, String> {
    const HEADER_BYTES: usize = 12;
    let length = bytes
        .get(8..HEADER_BYTES)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        .ok_or_else(|| format!("GLB truncated: {} bytes, header needs 12", bytes.len()))?;
    if length < HEADER_BYTES || length > bytes.len() {
        return Err(format!(
            "GLB truncated or corrupt: header says {length} bytes, the data has {}",
            bytes.len()
        ));
    }
    gltf::Glb::from_slice(&bytes[..length]).map_err(|e| format!("GLB: {e}"))
}

/// The bytes of every buffer of the document, in order.
fn resolve_buffers(
    doc: &gltf::Document,
    base: Option<&Path>,
    bin: Option<&[u8]>,
    file: &Path,
    options: &LoadOptions,
) -> Result<Vec<Vec<u8>>, GltfError> {
    let mut out = Vec::new();
    for buffer in doc.buffers() {
        let index = buffer.index();
        let declared = buffer.length() as u64;
        if declared > MAX_BUFFER_BYTES {
            return Err(GltfError::TooLarge {
                file: file.to_path_buf(),
                what: "a buffer's byteLength",
                count: declared,
                limit: MAX_BUFFER_BYTES,
            });
        }
        let missing = |reason: String| GltfError::MissingBuffer {
            file: file.to_path_buf(),
            buffer: index,
            reason,
        };
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => bin
                .map(<[u8]>::to_vec)
                .ok_or_else(|| missing("refers to the GLB BIN chunk, which is absent".into()))?,
            gltf::buffer::Source::Uri(uri) => match uri::read(uri, base, declared, options) {
                Ok(data) => data,
                Err(uri::UriError::Outside) => {
                    return Err(GltfError::OutsideAssetDir {
                        file: file.to_path_buf(),
                        buffer: index,
                        uri: uri.to_string(),
                    })
                }
                Err(uri::UriError::Unreadable(reason)) => return Err(missing(reason)),
            },
        };
        if (data.len() as u64) < declared {
            return Err(GltfError::BufferTooShort {
                file: file.to_path_buf(),
                buffer: index,
                declared_bytes: declared,
                actual_bytes: data.len() as u64,
            });
        }
        out.push(data);
    }
    Ok(out)
}
