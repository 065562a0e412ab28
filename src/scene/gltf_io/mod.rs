//! glTF 2.0 import (`.gltf` with external or embedded `data:` buffers, and `.glb`) and `.glb`
//! export of a [`FlatMesh`](super::FlatMesh).
//!
//! The `gltf` crate parses and validates the JSON, splits GLB containers and writes the
//! export's JSON and container; `base64` and `percent-encoding` decode `data:` and file URIs.
//! What touches untrusted bytes beyond that is done here with checked arithmetic, so no input
//! can panic, hang or allocate without bound: the GLB header's length (checked before the
//! container is split), buffer resolution (bounded reads) and accessor decoding (bounds
//! checked before anything is allocated).
//!
//! Untrusted files are also held to what they may ask for: only glTF 2.x (`asset.version`,
//! `asset.minVersion`); integer positions and normals only where `KHR_mesh_quantization`
//! is declared; external files only from inside the asset's folder unless [`LoadOptions`]
//! widens it. Every refusal is a typed [`GltfError`] naming what was refused.
//!
//! What is loaded: every mesh instance of the default scene (else scene 0, else every root
//! node; a file with meshes but no nodes gets each mesh once, untransformed), with node
//! transforms composed down the hierarchy. Triangle lists, strips and fans are loaded
//! (strips and fans are converted to lists; their index-degenerate triangles, used as strip
//! restarts, are dropped). Points and lines are skipped with one warning that counts them.
//! Missing or unusable normals are computed: area-weighted vertex normals, which for flat
//! data (no vertex shared between triangles) are exactly the face normals.
//!
//! Colour: each primitive's albedo is its material's `pbrMetallicRoughness.baseColorFactor`
//! RGB (linear in glTF; a primitive without material gets the spec's default material,
//! white). Primitives of one glTF mesh with the same albedo become one [`Mesh`](super::Mesh), so a mesh of
//! several materials becomes several. Base-colour textures and `COLOR_0` are not sampled: a
//! file that has them loads with a warning. The exporter writes one material per albedo.

use std::path::{Path, PathBuf};

mod accessor;
mod error;
mod export;
mod import;
mod mesh;
mod nodes;
mod uri;

pub use error::GltfError;
pub use export::{export_glb, export_glb_bytes};
pub use mesh::area_weighted_normals;

use super::Scene;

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

/// Where external files named by a document's URIs may be read from. The default reads only
/// inside the asset's own folder (and its subfolders): a file from an untrusted source cannot
/// pull other files of the machine into its geometry, through `..`, an absolute path or a
/// symbolic link that points out. Image URIs are never read (textures are not sampled).
#[derive(Clone, Debug, Default)]
#[non_exhaustive]
pub struct LoadOptions {
    /// Further folders (and their subfolders) external files may come from.
    pub allowed_roots: Vec<PathBuf>,
    /// Read external files from wherever the URI points: for trusted input only.
    pub allow_paths_outside_asset_dir: bool,
}

impl LoadOptions {
    /// These options with `dir` added to [`LoadOptions::allowed_roots`].
    pub fn with_allowed_root(mut self, dir: impl Into<PathBuf>) -> Self {
        self.allowed_roots.push(dir.into());
        self
    }

    /// These options with [`LoadOptions::allow_paths_outside_asset_dir`] set.
    pub fn allowing_paths_outside_asset_dir(mut self) -> Self {
        self.allow_paths_outside_asset_dir = true;
        self
    }
}

/// Loads a `.gltf` (external files are resolved next to it, and only there) or `.glb` file.
/// The format is told by the content (the GLB magic), not by the extension.
pub fn load_gltf(path: &Path) -> Result<LoadedScene, GltfError> {
    load_gltf_with(path, &LoadOptions::default())
}

/// [`load_gltf`] with the places external files may come from widened by `options`.
pub fn load_gltf_with(path: &Path, options: &LoadOptions) -> Result<LoadedScene, GltfError> {
    let bytes = std::fs::read(path).map_err(|source| GltfError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    // A bare file name has the empty path as its parent: the current folder.
    let base = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| Path::new("."));
    import::load(&bytes, Some(base), path, options)
}

/// Loads glTF JSON or GLB from memory. External buffer files are resolved against
/// `base_dir`, and only inside it; with `None`, only embedded (`data:` or GLB BIN) buffers
/// can be used.
pub fn load_gltf_bytes(bytes: &[u8], base_dir: Option<&Path>) -> Result<LoadedScene, GltfError> {
    load_gltf_bytes_with(bytes, base_dir, &LoadOptions::default())
}

/// [`load_gltf_bytes`] with the places external files may come from widened by `options`.
pub fn load_gltf_bytes_with(
    bytes: &[u8],
    base_dir: Option<&Path>,
    options: &LoadOptions,
) -> Result<LoadedScene, GltfError> {
    import::load(bytes, base_dir, Path::new(MEMORY_LABEL), options)
}

/// Loads a GLB from memory (the same as [`load_gltf_bytes`], which also accepts GLB; this
/// name documents the intent at call sites).
pub fn load_glb_bytes(bytes: &[u8]) -> Result<LoadedScene, GltfError> {
    import::load(bytes, None, Path::new(MEMORY_LABEL), &LoadOptions::default())
}
