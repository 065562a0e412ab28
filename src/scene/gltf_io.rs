//! glTF 2.0 import (`.gltf` with external or embedded `data:` buffers, and `.glb`) and `.glb`
//! export of a [`FlatMesh`].
//!
//! The `gltf` crate parses and validates the JSON; everything that touches untrusted bytes
//! is done here with checked arithmetic, so no input can panic, hang or allocate without
//! bound: the GLB container, buffer resolution (bounded reads, own base64 and percent
//! decoding) and accessor decoding (bounds checked before anything is allocated).
//!
//! What is loaded: every mesh instance of the default scene (else scene 0, else every root
//! node; a file with meshes but no nodes gets each mesh once, untransformed), with node
//! transforms composed down the hierarchy. Triangle lists, strips and fans are loaded
//! (strips and fans are converted to lists; their index-degenerate triangles, used as strip
//! restarts, are dropped). Points and lines are skipped with one warning that counts them.
//! Missing or unusable normals are computed: area-weighted vertex normals, which for flat
//! data (no vertex shared between triangles) are exactly the face normals.

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

use glam::{DMat4, Mat4, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use gltf::Semantic;

use super::{FlatMesh, Mesh, Node, Scene};

/// Deepest node hierarchy followed. Real assets are a few levels deep; a deeper chain is
/// almost certainly malformed, and the limit keeps the traversal's recursion small.
pub const MAX_HIERARCHY_DEPTH: usize = 64;
/// Most mesh instances (nodes with a mesh, counted along every path).
pub const MAX_INSTANCES: u64 = 1 << 20;
/// Most node visits while walking the hierarchy. Bounds the work on hierarchies that reuse
/// a node under several parents (invalid glTF, but a DAG can expand exponentially).
pub const MAX_NODE_VISITS: u64 = 1 << 22;
/// Most triangles over all instances: about 1.2 GiB of flattened positions, more than any
/// scene this crate renders.
pub const MAX_INSTANCED_TRIANGLES: u64 = 1 << 25;
/// Most elements of one accessor that has no buffer view (all zeros): such an accessor costs
/// no bytes in the file, so its count alone must be bounded.
pub const MAX_ACCESSOR_ELEMENTS: u64 = 1 << 26;
/// Largest buffer read from an external file (2 GiB): the read is bounded by the declared
/// byte length, so a device file or a huge file cannot exhaust memory.
pub const MAX_BUFFER_BYTES: u64 = 1 << 31;

/// Label used as the file name of in-memory input.
const MEMORY_LABEL: &str = "<memory>";

/// A scene read from glTF, with what was skipped or repaired on the way.
#[derive(Clone, Debug, Default)]
pub struct LoadedScene {
    pub scene: Scene,
    pub warnings: Vec<String>,
}

/// Why a glTF file could not be read or written. Every variant names the file.
#[derive(Debug)]
#[non_exhaustive]
pub enum GltfError {
    /// The file itself could not be read or written.
    Io { file: PathBuf, source: std::io::Error },
    /// Not a valid glTF 2.0 document (JSON syntax, GLB container, schema validation).
    Parse { file: PathBuf, reason: String },
    /// A buffer's data could not be found or decoded (missing file, no BIN chunk, bad URI).
    MissingBuffer {
        file: PathBuf,
        buffer: usize,
        reason: String,
    },
    /// A buffer holds fewer bytes than its declared `byteLength`.
    BufferTooShort {
        file: PathBuf,
        buffer: usize,
        declared_bytes: u64,
        actual_bytes: u64,
    },
    /// An accessor (or its buffer view) reaches outside the data it refers to.
    AccessorOutOfBounds {
        file: PathBuf,
        accessor: usize,
        reason: String,
    },
    /// An accessor has the wrong type for its use (e.g. VEC2 positions, float indices).
    WrongAccessorType {
        file: PathBuf,
        accessor: usize,
        semantic: &'static str,
        expected: &'static str,
        found: String,
    },
    /// A vertex index is not below the primitive's vertex count.
    IndexOutOfRange {
        file: PathBuf,
        mesh: usize,
        primitive: usize,
        index: u64,
        vertex_count: usize,
    },
    /// A position is NaN or infinite.
    NonFinitePosition {
        file: PathBuf,
        mesh: usize,
        primitive: usize,
        vertex: usize,
    },
    /// A node transform has a NaN or infinite entry.
    NonFiniteTransform { file: PathBuf, node: usize },
    /// The node hierarchy is deeper than [`MAX_HIERARCHY_DEPTH`].
    HierarchyTooDeep {
        file: PathBuf,
        node: usize,
        max_depth: usize,
    },
    /// A node is its own ancestor.
    HierarchyCycle { file: PathBuf, node: usize },
    /// A count exceeds one of this module's limits.
    TooLarge {
        file: PathBuf,
        what: &'static str,
        count: u64,
        limit: u64,
    },
    /// Nothing to render: no triangle in the selected scene.
    NoTriangles { file: PathBuf },
    /// Geometry given to the exporter is inconsistent (e.g. normal count differs).
    InvalidGeometry { file: PathBuf, reason: String },
}

impl GltfError {
    /// The file the error is about (`<memory>` for in-memory input).
    pub fn file(&self) -> &Path {
        match self {
            GltfError::Io { file, .. }
            | GltfError::Parse { file, .. }
            | GltfError::MissingBuffer { file, .. }
            | GltfError::BufferTooShort { file, .. }
            | GltfError::AccessorOutOfBounds { file, .. }
            | GltfError::WrongAccessorType { file, .. }
            | GltfError::IndexOutOfRange { file, .. }
            | GltfError::NonFinitePosition { file, .. }
            | GltfError::NonFiniteTransform { file, .. }
            | GltfError::HierarchyTooDeep { file, .. }
            | GltfError::HierarchyCycle { file, .. }
            | GltfError::TooLarge { file, .. }
            | GltfError::NoTriangles { file }
            | GltfError::InvalidGeometry { file, .. } => file,
        }
    }
}

impl fmt::Display for GltfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = self.file().display();
        match self {
            GltfError::Io { source, .. } => write!(f, "{file}: {source}"),
            GltfError::Parse { reason, .. } => write!(f, "{file}: not valid glTF 2.0: {reason}"),
            GltfError::MissingBuffer { buffer, reason, .. } => {
                write!(f, "{file}: buffer {buffer}: {reason}")
            }
            GltfError::BufferTooShort {
                buffer,
                declared_bytes,
                actual_bytes,
                ..
            } => write!(
                f,
                "{file}: buffer {buffer} declares {declared_bytes} bytes but has {actual_bytes}"
            ),
            GltfError::AccessorOutOfBounds { accessor, reason, .. } => {
                write!(f, "{file}: accessor {accessor}: {reason}")
            }
            GltfError::WrongAccessorType {
                accessor,
                semantic,
                expected,
                found,
                ..
            } => write!(
                f,
                "{file}: accessor {accessor} used as {semantic} must be {expected}, is {found}"
            ),
            GltfError::IndexOutOfRange {
                mesh,
                primitive,
                index,
                vertex_count,
                ..
            } => write!(
                f,
                "{file}: mesh {mesh} primitive {primitive}: index {index} is out of range \
                 ({vertex_count} vertices)"
            ),
            GltfError::NonFinitePosition {
                mesh,
                primitive,
                vertex,
                ..
            } => write!(
                f,
                "{file}: mesh {mesh} primitive {primitive}: position {vertex} is not finite"
            ),
            GltfError::NonFiniteTransform { node, .. } => {
                write!(f, "{file}: node {node} has a non-finite transform")
            }
            GltfError::HierarchyTooDeep { node, max_depth, .. } => write!(
                f,
                "{file}: node {node} is deeper than {max_depth} levels in the node hierarchy"
            ),
            GltfError::HierarchyCycle { node, .. } => {
                write!(f, "{file}: node {node} is its own ancestor (cyclic hierarchy)")
            }
            GltfError::TooLarge {
                what, count, limit, ..
            } => write!(f, "{file}: {what} is {count}, more than the limit of {limit}"),
            GltfError::NoTriangles { .. } => write!(f, "{file}: the scene has no triangles"),
            GltfError::InvalidGeometry { reason, .. } => write!(f, "{file}: {reason}"),
        }
    }
}

impl std::error::Error for GltfError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            GltfError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Loading
// ---------------------------------------------------------------------------------------------

/// Loads a `.gltf` (external files are resolved next to it) or `.glb` file. The format is
/// told by the content (the GLB magic), not by the extension.
pub fn load_gltf(path: &Path) -> Result<LoadedScene, GltfError> {
    let bytes = std::fs::read(path).map_err(|source| GltfError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    let base = path.parent().unwrap_or_else(|| Path::new("."));
    load_impl(&bytes, Some(base), path)
}

/// Loads glTF JSON or GLB from memory. External buffer files are resolved against
/// `base_dir`; with `None`, only embedded (`data:` or GLB BIN) buffers can be used.
pub fn load_gltf_bytes(bytes: &[u8], base_dir: Option<&Path>) -> Result<LoadedScene, GltfError> {
    load_impl(bytes, base_dir, Path::new(MEMORY_LABEL))
}

/// Loads a GLB from memory (the same as [`load_gltf_bytes`], which also accepts GLB; this
/// name documents the intent at call sites).
pub fn load_glb_bytes(bytes: &[u8]) -> Result<LoadedScene, GltfError> {
    load_impl(bytes, None, Path::new(MEMORY_LABEL))
}

/// Everything the loader needs while walking one document.
struct Ctx<'a> {
    file: &'a Path,
    buffers: Vec<Vec<u8>>,
    warnings: Vec<String>,
    skipped_non_triangle: usize,
    skipped_no_position: usize,
}

impl Ctx<'_> {
    fn file(&self) -> PathBuf {
        self.file.to_path_buf()
    }
}

fn load_impl(bytes: &[u8], base: Option<&Path>, file: &Path) -> Result<LoadedScene, GltfError> {
    let parse_err = |reason: String| GltfError::Parse {
        file: file.to_path_buf(),
        reason,
    };
    let (json, bin) = if bytes.starts_with(b"glTF") {
        split_glb(bytes).map_err(parse_err)?
    } else {
        (bytes, None)
    };
    let mut root = gltf::json::Root::from_slice(json).map_err(|e| parse_err(format!("JSON: {e}")))?;
    prepare_for_validation(&mut root).map_err(parse_err)?;
    let doc = gltf::Document::from_json(root).map_err(|e| parse_err(describe_gltf_error(&e)))?;

    let mut ctx = Ctx {
        file,
        buffers: Vec::new(),
        warnings: Vec::new(),
        skipped_non_triangle: 0,
        skipped_no_position: 0,
    };
    ctx.buffers = resolve_buffers(&doc, base, bin, file)?;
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

/// Makes the document safe and lenient to validate. The gltf crate's validation indexes the
/// accessor list with each primitive's POSITION index before checking it (a bad index would
/// panic), so that is checked here first. It also requires POSITION `min`/`max`, which this
/// loader never uses (bounds come from the data): they are replaced by placeholders so that
/// files without them load, and so that a wrongly typed POSITION accessor is reported as
/// such by the reader rather than as a `min`/`max` mismatch.
fn prepare_for_validation(root: &mut gltf::json::Root) -> Result<(), String> {
    use gltf::json::mesh::Semantic as JsonSemantic;
    use gltf::json::validation::Checked;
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

/// Little-endian u32 at `at`, if the bytes are there.
fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Splits a GLB container into its JSON chunk and optional BIN chunk.
fn split_glb(bytes: &[u8]) -> Result<(&[u8], Option<&[u8]>), String> {
    const HEADER_BYTES: usize = 12;
    const CHUNK_HEADER_BYTES: usize = 8;
    let (Some(version), Some(length)) = (u32_at(bytes, 4), u32_at(bytes, 8)) else {
        return Err(format!("GLB truncated: {} bytes, header needs 12", bytes.len()));
    };
    if version != 2 {
        return Err(format!("GLB version {version}, only 2 is supported"));
    }
    let length = length as usize;
    if length < HEADER_BYTES || length > bytes.len() {
        return Err(format!(
            "GLB truncated or corrupt: header says {length} bytes, the data has {}",
            bytes.len()
        ));
    }
    let data = &bytes[HEADER_BYTES..length];
    let mut pos = 0usize;
    let mut json: Option<&[u8]> = None;
    let mut bin: Option<&[u8]> = None;
    while pos < data.len() {
        let (Some(chunk_len), Some(kind)) = (u32_at(data, pos), data.get(pos + 4..pos + 8)) else {
            return Err(format!(
                "GLB chunk header truncated at byte {}",
                pos + HEADER_BYTES
            ));
        };
        let start = pos + CHUNK_HEADER_BYTES;
        let end = start
            .checked_add(chunk_len as usize)
            .filter(|&e| e <= data.len())
            .ok_or_else(|| {
                format!(
                    "GLB chunk at byte {} claims {chunk_len} bytes, past the end of the data",
                    pos + HEADER_BYTES
                )
            })?;
        let chunk = &data[start..end];
        match (kind, json.is_some()) {
            (b"JSON", false) => json = Some(chunk),
            (_, false) => return Err("GLB's first chunk is not JSON".to_string()),
            (b"BIN\0", true) if bin.is_none() => bin = Some(chunk),
            // The spec says readers ignore chunks of unknown type.
            _ => {}
        }
        pos = end;
    }
    let json = json.ok_or_else(|| "GLB has no JSON chunk".to_string())?;
    Ok((json, bin))
}

/// The bytes of every buffer of the document, in order.
fn resolve_buffers(
    doc: &gltf::Document,
    base: Option<&Path>,
    bin: Option<&[u8]>,
    file: &Path,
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
            gltf::buffer::Source::Uri(uri) => read_uri(uri, base, declared).map_err(missing)?,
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

/// Reads a buffer URI: an embedded base64 `data:` URI or a relative file path. At most
/// `declared` bytes are read from a file.
fn read_uri(uri: &str, base: Option<&Path>, declared: u64) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest
            .split_once(";base64,")
            .ok_or_else(|| "data: URI is not base64-encoded".to_string())?;
        return decode_base64(payload);
    }
    // Anything else with a scheme ("http:", "file:", ...) is not fetched.
    let scheme_end = uri.find(':');
    let first_sep = uri.find('/');
    if let Some(colon) = scheme_end {
        if first_sep.is_none_or(|slash| colon < slash) {
            return Err(format!("URI scheme of {uri:?} is not supported"));
        }
    }
    let base =
        base.ok_or_else(|| format!("external file {uri:?} cannot be resolved: input has no base directory"))?;
    let relative = percent_decode(uri)?;
    let path = base.join(relative);
    let file = std::fs::File::open(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut data = Vec::new();
    file.take(declared)
        .read_to_end(&mut data)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(data)
}

/// Decodes `%XX` escapes of a URI path into a UTF-8 string.
fn percent_decode(s: &str) -> Result<String, String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("bad percent escape in URI {s:?}"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("URI {s:?} does not decode to UTF-8"))
}

/// Standard (and URL-safe) base64, padding optional, ASCII whitespace ignored.
fn decode_base64(s: &str) -> Result<Vec<u8>, String> {
    fn value(c: u8) -> Option<u32> {
        match c {
            b'A'..=b'Z' => Some((c - b'A') as u32),
            b'a'..=b'z' => Some((c - b'a') as u32 + 26),
            b'0'..=b'9' => Some((c - b'0') as u32 + 52),
            b'+' | b'-' => Some(62),
            b'/' | b'_' => Some(63),
            _ => None,
        }
    }
    let mut out = Vec::with_capacity(s.len() / 4 * 3 + 3);
    let (mut acc, mut bits) = (0u32, 0u32);
    let mut padding_seen = false;
    for &c in s.as_bytes() {
        if c.is_ascii_whitespace() {
            continue;
        }
        if c == b'=' {
            padding_seen = true;
            continue;
        }
        let v = value(c).ok_or_else(|| format!("invalid base64 character {:?}", c as char))?;
        if padding_seen {
            return Err("base64 data continues after '=' padding".to_string());
        }
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    // 6 leftover bits cannot come from whole bytes (a single trailing character).
    if bits >= 6 {
        return Err("base64 data has a dangling character".to_string());
    }
    Ok(out)
}

// ---- accessors ------------------------------------------------------------------------------

/// Number of components and a printable name of an accessor type.
fn components(d: Dimensions) -> usize {
    match d {
        Dimensions::Scalar => 1,
        Dimensions::Vec2 => 2,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 | Dimensions::Mat2 => 4,
        Dimensions::Mat3 => 9,
        Dimensions::Mat4 => 16,
    }
}

fn component_bytes(t: DataType) -> usize {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

/// One component at the start of `b` (which holds at least its bytes) as f32, applying the
/// glTF normalisation rules for normalised integers.
fn decode_component(b: &[u8], t: DataType, normalized: bool) -> f32 {
    match t {
        DataType::I8 => {
            let v = b[0] as i8 as f32;
            if normalized {
                (v / 127.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U8 => {
            let v = b[0] as f32;
            if normalized {
                v / 255.0
            } else {
                v
            }
        }
        DataType::I16 => {
            let v = i16::from_le_bytes([b[0], b[1]]) as f32;
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U16 => {
            let v = u16::from_le_bytes([b[0], b[1]]) as f32;
            if normalized {
                v / 65535.0
            } else {
                v
            }
        }
        DataType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
        DataType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

/// A checked window onto `count` elements of `elem_bytes` each, `stride` apart, inside a
/// buffer view. Returns the bytes from the first element to the end of the last.
fn view_window<'b>(
    ctx: &'b Ctx<'_>,
    accessor: usize,
    view: &gltf::buffer::View<'_>,
    offset: usize,
    count: usize,
    elem_bytes: usize,
    stride: Option<usize>,
) -> Result<(&'b [u8], usize), GltfError> {
    let oob = |reason: String| GltfError::AccessorOutOfBounds {
        file: ctx.file(),
        accessor,
        reason,
    };
    let stride = stride.unwrap_or(elem_bytes);
    if stride < elem_bytes {
        return Err(oob(format!(
            "byteStride {stride} is smaller than an element ({elem_bytes} bytes)"
        )));
    }
    let buffer_index = view.buffer().index();
    let buffer = ctx
        .buffers
        .get(buffer_index)
        .ok_or_else(|| GltfError::MissingBuffer {
            file: ctx.file(),
            buffer: buffer_index,
            reason: "not loaded".into(),
        })?;
    let view_start = view.offset();
    let view_end = view_start
        .checked_add(view.length())
        .filter(|&e| e <= buffer.len())
        .ok_or_else(|| {
            oob(format!(
                "buffer view {} ({} bytes at {view_start}) lies outside buffer {buffer_index} \
                 ({} bytes)",
                view.index(),
                view.length(),
                buffer.len()
            ))
        })?;
    let view_bytes = &buffer[view_start..view_end];
    if count == 0 {
        return Ok((&[], stride));
    }
    let needed = (count - 1)
        .checked_mul(stride)
        .and_then(|n| n.checked_add(elem_bytes))
        .and_then(|n| n.checked_add(offset))
        .filter(|&n| n <= view_bytes.len())
        .ok_or_else(|| {
            oob(format!(
                "{count} elements of {elem_bytes} bytes, stride {stride}, at offset {offset} do \
                 not fit in buffer view {} ({} bytes)",
                view.index(),
                view_bytes.len()
            ))
        })?;
    Ok((&view_bytes[offset..needed], stride))
}

/// Decodes an accessor into `count * components` floats (sparse substitution applied).
fn read_floats(ctx: &Ctx<'_>, acc: &gltf::Accessor<'_>) -> Result<Vec<f32>, GltfError> {
    let n = components(acc.dimensions());
    let t = acc.data_type();
    let comp = component_bytes(t);
    let elem = n * comp;
    let count = acc.count();
    let mut out = match acc.view() {
        Some(view) => {
            let (bytes, stride) =
                view_window(ctx, acc.index(), &view, acc.offset(), count, elem, view.stride())?;
            decode_elements(bytes, stride, count, n, t, acc.normalized())
        }
        None => {
            if count as u64 > MAX_ACCESSOR_ELEMENTS {
                return Err(GltfError::TooLarge {
                    file: ctx.file(),
                    what: "the element count of an accessor without buffer view",
                    count: count as u64,
                    limit: MAX_ACCESSOR_ELEMENTS,
                });
            }
            vec![0.0; count * n]
        }
    };
    if let Some(sparse) = acc.sparse() {
        apply_sparse(ctx, acc, &sparse, &mut out)?;
    }
    Ok(out)
}

fn decode_elements(
    bytes: &[u8],
    stride: usize,
    count: usize,
    n: usize,
    t: DataType,
    normalized: bool,
) -> Vec<f32> {
    let comp = component_bytes(t);
    let mut out = Vec::with_capacity(count * n);
    for e in 0..count {
        for c in 0..n {
            let at = e * stride + c * comp;
            out.push(decode_component(&bytes[at..at + comp], t, normalized));
        }
    }
    out
}

/// Replaces the elements listed by a sparse accessor.
fn apply_sparse(
    ctx: &Ctx<'_>,
    acc: &gltf::Accessor<'_>,
    sparse: &gltf::accessor::sparse::Sparse<'_>,
    out: &mut [f32],
) -> Result<(), GltfError> {
    use gltf::accessor::sparse::IndexType;
    let n = components(acc.dimensions());
    let t = acc.data_type();
    let count = sparse.count();
    let indices = sparse.indices();
    let index_type = match indices.index_type() {
        IndexType::U8 => DataType::U8,
        IndexType::U16 => DataType::U16,
        IndexType::U32 => DataType::U32,
    };
    let ib = component_bytes(index_type);
    let (index_bytes, _) = view_window(
        ctx,
        acc.index(),
        &indices.view(),
        indices.offset(),
        count,
        ib,
        None,
    )?;
    let values = sparse.values();
    let elem = n * component_bytes(t);
    let (value_bytes, _) = view_window(
        ctx,
        acc.index(),
        &values.view(),
        values.offset(),
        count,
        elem,
        None,
    )?;
    let decoded = decode_elements(value_bytes, elem, count, n, t, acc.normalized());
    for k in 0..count {
        let target = decode_index(&index_bytes[k * ib..], index_type) as usize;
        let dst = out
            .get_mut(target * n..target * n + n)
            .ok_or_else(|| GltfError::AccessorOutOfBounds {
                file: ctx.file(),
                accessor: acc.index(),
                reason: format!("sparse index {target} is not below count {}", acc.count()),
            })?;
        dst.copy_from_slice(&decoded[k * n..k * n + n]);
    }
    Ok(())
}

fn decode_index(b: &[u8], t: DataType) -> u32 {
    match t {
        DataType::U8 => b[0] as u32,
        DataType::U16 => u16::from_le_bytes([b[0], b[1]]) as u32,
        _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

/// Reads a VEC3 accessor used as `semantic`.
fn read_vec3(
    ctx: &Ctx<'_>,
    acc: &gltf::Accessor<'_>,
    semantic: &'static str,
) -> Result<Vec<Vec3>, GltfError> {
    if acc.dimensions() != Dimensions::Vec3 {
        return Err(GltfError::WrongAccessorType {
            file: ctx.file(),
            accessor: acc.index(),
            semantic,
            expected: "VEC3",
            found: format!("{:?} of {:?}", acc.dimensions(), acc.data_type()),
        });
    }
    let floats = read_floats(ctx, acc)?;
    Ok(floats
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect())
}

/// Reads an index accessor: SCALAR of unsigned byte, short or int.
fn read_indices(ctx: &Ctx<'_>, acc: &gltf::Accessor<'_>) -> Result<Vec<u32>, GltfError> {
    let t = acc.data_type();
    if acc.dimensions() != Dimensions::Scalar
        || !matches!(t, DataType::U8 | DataType::U16 | DataType::U32)
        || acc.sparse().is_some()
    {
        return Err(GltfError::WrongAccessorType {
            file: ctx.file(),
            accessor: acc.index(),
            semantic: "indices",
            expected: "SCALAR of unsigned byte, short or int, not sparse",
            found: format!("{:?} of {:?}", acc.dimensions(), t),
        });
    }
    let count = acc.count();
    let Some(view) = acc.view() else {
        // No buffer view: every index is 0 (degenerate but valid). Bounded like any
        // zero-filled accessor.
        if count as u64 > MAX_ACCESSOR_ELEMENTS {
            return Err(GltfError::TooLarge {
                file: ctx.file(),
                what: "the element count of an accessor without buffer view",
                count: count as u64,
                limit: MAX_ACCESSOR_ELEMENTS,
            });
        }
        return Ok(vec![0; count]);
    };
    let ib = component_bytes(t);
    let (bytes, stride) = view_window(ctx, acc.index(), &view, acc.offset(), count, ib, view.stride())?;
    Ok((0..count)
        .map(|k| decode_index(&bytes[k * stride..], t))
        .collect())
}

// ---- meshes ---------------------------------------------------------------------------------

/// Turns the index sequence of a triangle list, strip or fan into a triangle list. Strips
/// alternate their winding so every triangle keeps the orientation of the first; triangles
/// of strips and fans that repeat an index (strip restarts) are dropped.
fn triangle_list(mode: Mode, seq: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(seq.len().saturating_sub(2) * 3);
    let mut push = |a: u32, b: u32, c: u32| {
        if a != b && b != c && a != c {
            out.extend_from_slice(&[a, b, c]);
        }
    };
    match mode {
        Mode::TriangleStrip => {
            for k in 0..seq.len().saturating_sub(2) {
                let (a, b, c) = (seq[k], seq[k + 1], seq[k + 2]);
                if k % 2 == 0 {
                    push(a, b, c)
                } else {
                    push(b, a, c)
                }
            }
        }
        Mode::TriangleFan => {
            for k in 1..seq.len().saturating_sub(1) {
                push(seq[0], seq[k], seq[k + 1]);
            }
        }
        // Triangle lists keep degenerate triangles: they are the file's data, and harmless.
        _ => out.extend_from_slice(&seq[..seq.len() / 3 * 3]),
    }
    out
}

/// Area-weighted vertex normals: each triangle adds its unnormalised face normal (twice its
/// area) to its corners. A vertex used by a single triangle (flat data) gets exactly that
/// face normal. Vertices with no area around them get +Y, so every normal is unit length.
pub fn area_weighted_normals(positions: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
    let mut sum = vec![Vec3::ZERO; positions.len()];
    for tri in indices.chunks_exact(3) {
        let [a, b, c] = [tri[0] as usize, tri[1] as usize, tri[2] as usize];
        let (Some(&pa), Some(&pb), Some(&pc)) = (positions.get(a), positions.get(b), positions.get(c)) else {
            continue;
        };
        let n = (pb - pa).cross(pc - pa);
        for i in [a, b, c] {
            sum[i] += n;
        }
    }
    sum.into_iter().map(|n| n.normalize_or(Vec3::Y)).collect()
}

/// Converts one glTF mesh (all its triangle primitives merged) into a [`Mesh`].
fn convert_mesh(ctx: &mut Ctx<'_>, mesh: &gltf::Mesh<'_>) -> Result<Mesh, GltfError> {
    let mut out = Mesh::default();
    for prim in mesh.primitives() {
        let mode = prim.mode();
        if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
            ctx.skipped_non_triangle += 1;
            continue;
        }
        let Some(pos_acc) = prim.get(&Semantic::Positions) else {
            ctx.skipped_no_position += 1;
            continue;
        };
        let (mi, pi) = (mesh.index(), prim.index());
        let positions = read_vec3(ctx, &pos_acc, "POSITION")?;
        if let Some(vertex) = positions.iter().position(|p| !p.is_finite()) {
            return Err(GltfError::NonFinitePosition {
                file: ctx.file(),
                mesh: mi,
                primitive: pi,
                vertex,
            });
        }
        let seq = match prim.indices() {
            Some(acc) => read_indices(ctx, &acc)?,
            None => (0..positions.len() as u32).collect(),
        };
        if let Some(&bad) = seq.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(GltfError::IndexOutOfRange {
                file: ctx.file(),
                mesh: mi,
                primitive: pi,
                index: bad as u64,
                vertex_count: positions.len(),
            });
        }
        if mode == Mode::Triangles && seq.len() % 3 != 0 {
            ctx.warnings.push(format!(
                "{}: mesh {mi} primitive {pi}: {} indices is not a multiple of 3; the last {} \
                 ignored",
                ctx.file.display(),
                seq.len(),
                seq.len() % 3
            ));
        }
        let indices = triangle_list(mode, &seq);
        let normals = primitive_normals(ctx, &prim, mi, &positions, &indices)?;
        append_primitive(ctx, &mut out, positions, normals, &indices)?;
    }
    Ok(out)
}

/// The primitive's own normals if usable, else computed ones (with a warning when the file
/// had normals that could not be used).
fn primitive_normals(
    ctx: &mut Ctx<'_>,
    prim: &gltf::Primitive<'_>,
    mesh_index: usize,
    positions: &[Vec3],
    indices: &[u32],
) -> Result<Vec<Vec3>, GltfError> {
    let Some(acc) = prim.get(&Semantic::Normals) else {
        return Ok(area_weighted_normals(positions, indices));
    };
    let normals = read_vec3(ctx, &acc, "NORMAL")?;
    // Unit normals are required by the spec; allow rounding (quantised data) but not zero.
    let usable = normals.len() == positions.len()
        && normals
            .iter()
            .all(|n| n.is_finite() && n.length_squared() > 1e-12);
    if usable {
        Ok(normals.into_iter().map(Vec3::normalize).collect())
    } else {
        ctx.warnings.push(format!(
            "{}: mesh {} primitive {}: NORMAL has the wrong count or non-finite/zero vectors; \
             normals recomputed",
            ctx.file.display(),
            mesh_index,
            prim.index()
        ));
        Ok(area_weighted_normals(positions, indices))
    }
}

fn append_primitive(
    ctx: &Ctx<'_>,
    out: &mut Mesh,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    indices: &[u32],
) -> Result<(), GltfError> {
    let base = out.positions.len() as u64;
    let total = base + positions.len() as u64;
    if total > u32::MAX as u64 {
        return Err(GltfError::TooLarge {
            file: ctx.file(),
            what: "the vertex count of a mesh",
            count: total,
            limit: u32::MAX as u64,
        });
    }
    let base = base as u32;
    out.positions.extend(positions);
    out.normals.extend(normals);
    out.indices.extend(indices.iter().map(|&i| base + i));
    Ok(())
}

// ---- nodes ----------------------------------------------------------------------------------

/// Walks the node hierarchy and instantiates meshes.
struct Walker<'c, 'f> {
    ctx: &'c mut Ctx<'f>,
    /// glTF mesh index -> index in `scene.meshes`, converted on first use.
    converted: Vec<Option<usize>>,
    on_path: Vec<bool>,
    visits: u64,
    instances: u64,
    triangles: u64,
    scene: Scene,
}

impl Walker<'_, '_> {
    fn visit(&mut self, node: gltf::Node<'_>, parent: DMat4, depth: usize) -> Result<(), GltfError> {
        let index = node.index();
        self.visits += 1;
        self.check_limits()?;
        if depth >= MAX_HIERARCHY_DEPTH {
            return Err(GltfError::HierarchyTooDeep {
                file: self.ctx.file(),
                node: index,
                max_depth: MAX_HIERARCHY_DEPTH,
            });
        }
        if self.on_path.get(index).copied().unwrap_or(false) {
            return Err(GltfError::HierarchyCycle {
                file: self.ctx.file(),
                node: index,
            });
        }
        // glTF stores f32; the hierarchy is composed in f64 so that deep chains far from the
        // origin do not accumulate rounding (see `Node::world_from_object`).
        let local = Mat4::from_cols_array_2d(&node.transform().matrix()).as_dmat4();
        if !local.is_finite() {
            return Err(GltfError::NonFiniteTransform {
                file: self.ctx.file(),
                node: index,
            });
        }
        let world = parent * local;
        if let Some(mesh) = node.mesh() {
            self.instantiate(&mesh, world)?;
        }
        if let Some(flag) = self.on_path.get_mut(index) {
            *flag = true;
        }
        for child in node.children() {
            self.visit(child, world, depth + 1)?;
        }
        if let Some(flag) = self.on_path.get_mut(index) {
            *flag = false;
        }
        Ok(())
    }

    fn instantiate(&mut self, mesh: &gltf::Mesh<'_>, world: DMat4) -> Result<(), GltfError> {
        let slot = match self.converted.get(mesh.index()).copied().flatten() {
            Some(slot) => slot,
            None => {
                let converted = convert_mesh(self.ctx, mesh)?;
                let slot = self.scene.meshes.len();
                self.scene.meshes.push(converted);
                if let Some(entry) = self.converted.get_mut(mesh.index()) {
                    *entry = Some(slot);
                }
                slot
            }
        };
        let triangles = (self.scene.meshes[slot].indices.len() / 3) as u64;
        if triangles == 0 {
            return Ok(());
        }
        self.instances += 1;
        self.triangles += triangles;
        self.check_limits()?;
        self.scene.nodes.push(Node {
            mesh: slot,
            world_from_object: world,
        });
        Ok(())
    }

    fn check_limits(&self) -> Result<(), GltfError> {
        let over = |what, count, limit| GltfError::TooLarge {
            file: self.ctx.file(),
            what,
            count,
            limit,
        };
        if self.visits > MAX_NODE_VISITS {
            return Err(over("the number of node visits", self.visits, MAX_NODE_VISITS));
        }
        if self.instances > MAX_INSTANCES {
            return Err(over(
                "the number of mesh instances",
                self.instances,
                MAX_INSTANCES,
            ));
        }
        if self.triangles > MAX_INSTANCED_TRIANGLES {
            return Err(over(
                "the number of instanced triangles",
                self.triangles,
                MAX_INSTANCED_TRIANGLES,
            ));
        }
        Ok(())
    }
}

/// The nodes to start from: the default scene, else scene 0, else every root node.
fn root_nodes<'d>(doc: &'d gltf::Document) -> Vec<gltf::Node<'d>> {
    if let Some(scene) = doc.default_scene().or_else(|| doc.scenes().next()) {
        return scene.nodes().collect();
    }
    let mut is_child = vec![false; doc.nodes().len()];
    for node in doc.nodes() {
        for child in node.children() {
            if let Some(flag) = is_child.get_mut(child.index()) {
                *flag = true;
            }
        }
    }
    doc.nodes().filter(|n| !is_child[n.index()]).collect()
}

fn build_scene(doc: &gltf::Document, ctx: &mut Ctx<'_>) -> Result<Scene, GltfError> {
    let mesh_count = doc.meshes().len();
    let node_count = doc.nodes().len();
    let mut walker = Walker {
        ctx,
        converted: vec![None; mesh_count],
        on_path: vec![false; node_count],
        visits: 0,
        instances: 0,
        triangles: 0,
        scene: Scene::default(),
    };
    if node_count == 0 && mesh_count > 0 {
        walker.ctx.warnings.push(format!(
            "{}: no nodes; each of the {mesh_count} mesh(es) is placed once, untransformed",
            walker.ctx.file.display()
        ));
        for mesh in doc.meshes() {
            walker.instantiate(&mesh, DMat4::IDENTITY)?;
        }
    } else {
        for root in root_nodes(doc) {
            walker.visit(root, DMat4::IDENTITY, 0)?;
        }
    }
    Ok(walker.scene)
}

// ---------------------------------------------------------------------------------------------
// Export
// ---------------------------------------------------------------------------------------------

/// Writes `flat` as a binary glTF 2.0 file: one mesh with one triangle-list primitive
/// (POSITION, NORMAL, u32 indices) under one identity node.
pub fn export_glb(flat: &FlatMesh, path: &Path) -> Result<(), GltfError> {
    let bytes = glb_bytes(flat, path)?;
    std::fs::write(path, bytes).map_err(|source| GltfError::Io {
        file: path.to_path_buf(),
        source,
    })
}

/// The bytes [`export_glb`] would write.
pub fn export_glb_bytes(flat: &FlatMesh) -> Result<Vec<u8>, GltfError> {
    glb_bytes(flat, Path::new(MEMORY_LABEL))
}

/// Checks that `flat` can be represented: something to write, matching normals, indices in
/// range, finite numbers (JSON has no NaN or infinity for the POSITION bounds).
fn check_exportable(flat: &FlatMesh, file: &Path) -> Result<(), GltfError> {
    let invalid = |reason: String| GltfError::InvalidGeometry {
        file: file.to_path_buf(),
        reason,
    };
    if flat.indices.is_empty() || flat.positions.is_empty() {
        return Err(GltfError::NoTriangles {
            file: file.to_path_buf(),
        });
    }
    if !flat.indices.len().is_multiple_of(3) {
        return Err(invalid(format!(
            "{} indices is not a multiple of 3",
            flat.indices.len()
        )));
    }
    if flat.normals.len() != flat.positions.len() {
        return Err(invalid(format!(
            "{} normals for {} positions",
            flat.normals.len(),
            flat.positions.len()
        )));
    }
    if let Some(&bad) = flat.indices.iter().find(|&&i| i as usize >= flat.positions.len()) {
        return Err(GltfError::IndexOutOfRange {
            file: file.to_path_buf(),
            mesh: 0,
            primitive: 0,
            index: bad as u64,
            vertex_count: flat.positions.len(),
        });
    }
    if let Some(vertex) = flat.positions.iter().position(|p| !p.is_finite()) {
        return Err(GltfError::NonFinitePosition {
            file: file.to_path_buf(),
            mesh: 0,
            primitive: 0,
            vertex,
        });
    }
    if flat.normals.iter().any(|n| !n.is_finite()) {
        return Err(invalid("a normal is not finite".into()));
    }
    // glTF sizes are u32 in the GLB header: the whole file must stay under 4 GiB.
    let bytes = (flat.positions.len() as u64) * 24 + (flat.indices.len() as u64) * 4;
    if bytes > u32::MAX as u64 / 2 {
        return Err(GltfError::TooLarge {
            file: file.to_path_buf(),
            what: "the binary size of the mesh in bytes",
            count: bytes,
            limit: u32::MAX as u64 / 2,
        });
    }
    Ok(())
}

/// JSON text of an f32 that parses back to the same f32 (Rust's shortest round-trip form;
/// always finite here, which JSON requires).
fn json_f32(v: f32) -> String {
    format!("{v:?}")
}

fn json_vec3(v: Vec3) -> String {
    format!("[{},{},{}]", json_f32(v.x), json_f32(v.y), json_f32(v.z))
}

fn glb_bytes(flat: &FlatMesh, file: &Path) -> Result<Vec<u8>, GltfError> {
    check_exportable(flat, file)?;
    let vertex_count = flat.positions.len();
    let index_count = flat.indices.len();
    // Binary layout: positions, normals, indices; each a multiple of 4 bytes, so every view
    // starts 4-byte aligned as the spec requires.
    let mut bin = Vec::with_capacity(vertex_count * 24 + index_count * 4);
    for p in &flat.positions {
        for c in p.to_array() {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for n in &flat.normals {
        for c in n.to_array() {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for &i in &flat.indices {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let bounds = flat.bounds();
    let vec3_bytes = vertex_count * 12;
    let index_bytes = index_count * 4;
    // 5126 = FLOAT, 5125 = UNSIGNED_INT, 34962 = ARRAY_BUFFER, 34963 = ELEMENT_ARRAY_BUFFER,
    // mode 4 = TRIANGLES.
    let json = format!(
        concat!(
            r#"{{"asset":{{"version":"2.0","generator":"layered-ao {version}"}},"#,
            r#""scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],"#,
            r#""meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1}},"#,
            r#""indices":2,"mode":4}}]}}],"#,
            r#""accessors":["#,
            r#"{{"bufferView":0,"componentType":5126,"count":{vc},"type":"VEC3","min":{min},"max":{max}}},"#,
            r#"{{"bufferView":1,"componentType":5126,"count":{vc},"type":"VEC3"}},"#,
            r#"{{"bufferView":2,"componentType":5125,"count":{ic},"type":"SCALAR"}}],"#,
            r#""bufferViews":["#,
            r#"{{"buffer":0,"byteOffset":0,"byteLength":{vb},"target":34962}},"#,
            r#"{{"buffer":0,"byteOffset":{vb},"byteLength":{vb},"target":34962}},"#,
            r#"{{"buffer":0,"byteOffset":{nb_end},"byteLength":{ib},"target":34963}}],"#,
            r#""buffers":[{{"byteLength":{total}}}]}}"#
        ),
        version = env!("CARGO_PKG_VERSION"),
        vc = vertex_count,
        ic = index_count,
        min = json_vec3(bounds.min),
        max = json_vec3(bounds.max),
        vb = vec3_bytes,
        nb_end = 2 * vec3_bytes,
        ib = index_bytes,
        total = bin.len(),
    );
    Ok(assemble_glb(json.into_bytes(), bin))
}

/// GLB container: 12-byte header, JSON chunk padded with spaces and BIN chunk padded with
/// zeros, each to a multiple of 4 bytes (the spec's alignment rule).
fn assemble_glb(mut json: Vec<u8>, mut bin: Vec<u8>) -> Vec<u8> {
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_decodes_with_and_without_padding() {
        assert_eq!(decode_base64("TWFu").as_deref(), Ok(&b"Man"[..]));
        assert_eq!(decode_base64("TWE=").as_deref(), Ok(&b"Ma"[..]));
        assert_eq!(decode_base64("TWE").as_deref(), Ok(&b"Ma"[..]));
        assert_eq!(decode_base64("TQ==").as_deref(), Ok(&b"M"[..]));
        assert!(decode_base64("TWF*").is_err());
        assert!(decode_base64("T").is_err());
        assert!(decode_base64("TQ==TQ").is_err());
    }

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("a%20b.bin").as_deref(), Ok("a b.bin"));
        assert!(percent_decode("%zz").is_err());
        assert!(percent_decode("%FF").is_err());
        assert!(percent_decode("%2").is_err());
    }

    #[test]
    fn strips_and_fans_become_lists() {
        assert_eq!(
            triangle_list(Mode::TriangleStrip, &[0, 1, 2, 3]),
            vec![0, 1, 2, 2, 1, 3]
        );
        assert_eq!(
            triangle_list(Mode::TriangleFan, &[0, 1, 2, 3]),
            vec![0, 1, 2, 0, 2, 3]
        );
        // A repeated index (strip restart) drops the degenerate triangles.
        assert_eq!(
            triangle_list(Mode::TriangleStrip, &[0, 1, 1, 2]),
            Vec::<u32>::new()
        );
        assert_eq!(triangle_list(Mode::Triangles, &[0, 1, 2, 3]), vec![0, 1, 2]);
    }

    #[test]
    fn glb_container_is_aligned_and_splits_back() {
        let glb = assemble_glb(b"{}".to_vec(), vec![1, 2, 3]);
        assert_eq!(glb.len() % 4, 0);
        let (json, bin) = split_glb(&glb).expect("own GLB");
        assert_eq!(json, b"{}  ");
        assert_eq!(bin, Some(&[1u8, 2, 3, 0][..]));
        // Every truncation is an error, never a panic.
        for cut in 0..glb.len() {
            assert!(split_glb(&glb[..cut]).is_err(), "cut at {cut}");
        }
    }
}
