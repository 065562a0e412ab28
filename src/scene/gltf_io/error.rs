//! The loader's and the exporter's typed errors.

use std::fmt;
use std::path::{Path, PathBuf};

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
    /// The node hierarchy is deeper than [`super::MAX_HIERARCHY_DEPTH`].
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
    /// `asset.version` (or `asset.minVersion`) names a glTF version this loader does not read:
    /// another major version than 2, a minimum above 2.0, or no `major.minor` number at all.
    UnsupportedVersion {
        file: PathBuf,
        version: String,
        min_version: Option<String>,
    },
    /// A POSITION or NORMAL accessor has an integer component type, which only
    /// `KHR_mesh_quantization` allows, and the file does not declare that extension.
    QuantizedWithoutExtension {
        file: PathBuf,
        accessor: usize,
        name: Option<String>,
        semantic: &'static str,
        /// The glTF name of the component type, e.g. `UNSIGNED_BYTE`.
        component_type: &'static str,
    },
    /// An external file's URI resolves outside the folders the loader may read (by default the
    /// asset's own folder; see [`super::LoadOptions`]).
    OutsideAssetDir {
        file: PathBuf,
        buffer: usize,
        uri: String,
    },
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
            | GltfError::InvalidGeometry { file, .. }
            | GltfError::UnsupportedVersion { file, .. }
            | GltfError::QuantizedWithoutExtension { file, .. }
            | GltfError::OutsideAssetDir { file, .. } => file,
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
            GltfError::UnsupportedVersion {
                version, min_version, ..
            } => {
                let min = min_version
                    .as_ref()
                    .map(|m| format!(" (minVersion {m:?})"))
                    .unwrap_or_default();
                write!(
                    f,
                    "{file}: glTF version {version:?}{min} is not supported; this loader reads 2.x assets \
                     that need at most 2.0"
                )
            }
            GltfError::QuantizedWithoutExtension {
                accessor,
                name,
                semantic,
                component_type,
                ..
            } => {
                let name = name.as_ref().map(|n| format!(" ({n:?})")).unwrap_or_default();
                write!(
                    f,
                    "{file}: accessor {accessor}{name} used as {semantic} has component type \
                     {component_type}, which needs KHR_mesh_quantization in extensionsUsed"
                )
            }
            GltfError::OutsideAssetDir { buffer, uri, .. } => write!(
                f,
                "{file}: buffer {buffer}: URI {uri:?} resolves outside the asset's folder; refused \
                 (LoadOptions can allow other folders)"
            ),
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
