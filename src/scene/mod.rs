//! The scene model: triangle meshes under node transforms.
//!
//! Everything that consumes geometry (the depth-peeling pass, the CPU ray caster, the glTF
//! exporter) works from [`Scene::flatten`], the world-space triangle soup, so that the
//! rasteriser and the reference see bit-identical vertices.

use glam::{DMat4, DVec3, Vec3};

pub mod builtin;
pub mod clip;
pub mod corpus;
#[cfg(feature = "gltf")]
pub mod gltf_io;

pub use clip::ClipPlanes;

/// One triangle mesh in its own object space. `normals` is either empty (use face normals) or
/// has one entry per position.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    /// Triangle list; every index is `< positions.len()`.
    pub indices: Vec<u32>,
    /// Diffuse reflectance of the whole mesh, linear RGB, each channel in 0..=1 (what glTF's
    /// `baseColorFactor.rgb` holds). Ambient occlusion ignores it; directional occlusion and
    /// indirect light scale by it. [`Mesh::default`] has [`Mesh::DEFAULT_ALBEDO`].
    pub albedo: Vec3,
}

impl Mesh {
    /// Albedo of a mesh that states none: a light grey, 0.8 per channel. It is the usual
    /// "untextured clay" of modelling tools (Blender's default base colour), bright enough that
    /// bounced light is visible, and below 1 because no real diffuse surface reflects
    /// everything; a white default would overstate every interreflection.
    pub const DEFAULT_ALBEDO: Vec3 = Vec3::splat(0.8);
}

impl Default for Mesh {
    fn default() -> Self {
        Self {
            positions: Vec::new(),
            normals: Vec::new(),
            indices: Vec::new(),
            albedo: Self::DEFAULT_ALBEDO,
        }
    }
}

/// A mesh placed in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// Index into [`Scene::meshes`].
    pub mesh: usize,
    /// f64, so that a hierarchy composed far from the origin (a glTF node chain, an engine's
    /// world placement at 1e7 units) keeps each placement exact to well below a unit; vertices
    /// are rounded to f32 only after the transform (see [`Scene::flatten_relative`]).
    pub world_from_object: DMat4,
}

/// Axis-aligned bounding box in world units. An empty box has `min > max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    /// Length of the diagonal; 0 for an empty box.
    pub fn diagonal(&self) -> f32 {
        if self.is_empty() {
            0.0
        } else {
            (self.max - self.min).length()
        }
    }
}

/// A set of meshes placed by nodes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    pub meshes: Vec<Mesh>,
    pub nodes: Vec<Node>,
}

/// World-space triangles with one normal per vertex (face normals already expanded where the
/// mesh had none), ready for upload or ray casting.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlatMesh {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub indices: Vec<u32>,
    /// Linear-RGB albedo per vertex: [`Scene::flatten`] repeats each mesh's
    /// [`Mesh::albedo`] over its vertices. Per vertex rather than per mesh so that a peel pass
    /// can read it as a vertex attribute next to the normal. Either one per position or empty
    /// (geometry built by hand): empty means [`Mesh::DEFAULT_ALBEDO`] everywhere, see
    /// [`FlatMesh::albedo_at`].
    pub albedo: Vec<Vec3>,
}

impl FlatMesh {
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// The three world-space corners of triangle `t`.
    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        let i = &self.indices[3 * t..3 * t + 3];
        [
            self.positions[i[0] as usize],
            self.positions[i[1] as usize],
            self.positions[i[2] as usize],
        ]
    }

    pub fn bounds(&self) -> Aabb {
        let mut b = Aabb::EMPTY;
        for &p in &self.positions {
            b.grow(p);
        }
        b
    }

    /// Albedo of vertex `vertex`: its entry in [`FlatMesh::albedo`], or
    /// [`Mesh::DEFAULT_ALBEDO`] where the list does not reach it (empty for hand-built geometry).
    pub fn albedo_at(&self, vertex: usize) -> Vec3 {
        self.albedo.get(vertex).copied().unwrap_or(Mesh::DEFAULT_ALBEDO)
    }

    /// A content hash of the geometry (FNV-1a 64 over the bit patterns of positions, normals
    /// and indices). Stable across runs, platforms and compiler versions, unlike `std`'s hasher,
    /// because it keys the on-disk reference cache.
    ///
    /// Albedo is left out on purpose: ambient occlusion does not depend on colour, so
    /// recolouring a scene keeps its cached AO reference. Anything whose result does depend on
    /// colour (a directional-occlusion or bounce reference) keys on this hash *and*
    /// [`FlatMesh::albedo_hash`].
    pub fn content_hash(&self) -> u64 {
        let mut h = Fnv1a::default();
        h.write_u64(self.positions.len() as u64);
        for p in &self.positions {
            for c in p.to_array() {
                h.write_u32(c.to_bits());
            }
        }
        h.write_u64(self.normals.len() as u64);
        for n in &self.normals {
            for c in n.to_array() {
                h.write_u32(c.to_bits());
            }
        }
        h.write_u64(self.indices.len() as u64);
        for &i in &self.indices {
            h.write_u32(i);
        }
        h.finish()
    }

    /// A hash of every vertex's albedo as [`FlatMesh::albedo_at`] resolves it (FNV-1a 64 over
    /// the bit patterns, stable like [`FlatMesh::content_hash`]), so an empty list and an
    /// explicit list of defaults hash alike. A cache of colour-dependent results keys on the
    /// pair (`content_hash`, `albedo_hash`).
    pub fn albedo_hash(&self) -> u64 {
        let mut h = Fnv1a::default();
        h.write_u64(self.positions.len() as u64);
        for v in 0..self.positions.len() {
            for c in self.albedo_at(v).to_array() {
                h.write_u32(c.to_bits());
            }
        }
        h.finish()
    }
}

impl Scene {
    /// Transforms every node's mesh into world space. Normals go through the inverse transpose
    /// (correct under non-uniform scale) and are renormalised; meshes without normals get the
    /// face normal of each triangle, which needs unshared vertices.
    ///
    /// The transform is applied in f64 and each world position rounded to f32 once: exact
    /// enough within ~1e4 units of the origin. Far from it use [`Scene::flatten_relative`].
    pub fn flatten(&self) -> FlatMesh {
        self.flatten_with(|m, p| m.transform_point3(p.as_dvec3()).as_vec3())
    }

    /// [`Scene::flatten`] in coordinates relative to `origin` (world point `p` becomes
    /// `p - origin`), for large worlds: each vertex goes through its node transform and has
    /// the origin subtracted in f64, and is rounded to f32 only then, so the rounding is
    /// relative to the vertex's distance from `origin`, not from the world origin. Pass the
    /// camera's eye as `origin` and render with [`crate::camera::WorldCamera::relative_to`]
    /// of the same origin (see "Large worlds" in [`crate::camera`]).
    ///
    /// The node transforms are f64 ([`Node::world_from_object`]), so a placement at 1e7 units
    /// keeps about 1e-9 relative precision: the only rounding is of the final relative position.
    pub fn flatten_relative(&self, origin: DVec3) -> FlatMesh {
        self.flatten_with(|m, p| (m.transform_point3(p.as_dvec3()) - origin).as_vec3())
    }

    /// The shared body of the two flattens: `place` maps an object-space point through a node
    /// transform to the output coordinates; normals do not depend on the origin.
    fn flatten_with(&self, place: impl Fn(&DMat4, Vec3) -> Vec3) -> FlatMesh {
        let mut out = FlatMesh::default();
        for node in &self.nodes {
            let Some(mesh) = self.meshes.get(node.mesh) else {
                continue;
            };
            let m = node.world_from_object;
            let normal_m = m.inverse().transpose().as_mat4();
            // A mirroring transform flips the winding; face normals must follow the geometry.
            let base = out.positions.len() as u32;
            if mesh.normals.len() == mesh.positions.len() {
                out.positions.extend(mesh.positions.iter().map(|&p| place(&m, p)));
                out.normals.extend(
                    mesh.normals
                        .iter()
                        .map(|&n| normal_m.transform_vector3(n).normalize_or_zero()),
                );
                out.indices.extend(mesh.indices.iter().map(|&i| base + i));
                out.albedo
                    .extend(std::iter::repeat_n(mesh.albedo, mesh.positions.len()));
            } else {
                for tri in mesh.indices.chunks_exact(3) {
                    let p = [tri[0], tri[1], tri[2]].map(|i| place(&m, mesh.positions[i as usize]));
                    let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
                    let first = out.positions.len() as u32;
                    out.positions.extend_from_slice(&p);
                    out.normals.extend_from_slice(&[n, n, n]);
                    out.indices.extend_from_slice(&[first, first + 1, first + 2]);
                    out.albedo.extend_from_slice(&[mesh.albedo; 3]);
                }
            }
        }
        out
    }

    /// World-space bounds of every node's mesh.
    pub fn bounds(&self) -> Aabb {
        self.flatten().bounds()
    }
}

/// FNV-1a, 64-bit: tiny, deterministic, good enough to key a cache (a collision only costs a
/// recomputation, because cache entries also store and check their full key).
#[derive(Clone, Copy)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    pub fn write_u32(&mut self, v: u32) {
        self.write(&v.to_le_bytes());
    }
    pub fn write_u64(&mut self, v: u64) {
        self.write(&v.to_le_bytes());
    }
    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// Why a scene's geometry is unusable (see [`Scene::validate`]).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum GeometryError {
    /// A node refers to a mesh that does not exist.
    MissingMesh { node: usize, mesh: usize },
    /// A mesh's index count is not a multiple of 3.
    IndexCount { mesh: usize, len: usize },
    /// A mesh's index is not below its vertex count.
    IndexOutOfRange {
        mesh: usize,
        index: u32,
        vertex_count: usize,
    },
    /// A mesh has normals, but not one per position.
    NormalCount {
        mesh: usize,
        normals: usize,
        positions: usize,
    },
    /// A position is NaN or infinite.
    NonFinite { mesh: usize, vertex: usize },
    /// A node transform has a NaN or infinite entry.
    NonFiniteTransform { node: usize },
    /// A mesh's albedo has a channel outside 0..=1 or not finite.
    AlbedoOutOfRange { mesh: usize, albedo: Vec3 },
}

impl std::fmt::Display for GeometryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GeometryError::MissingMesh { node, mesh } => {
                write!(f, "node {node} refers to mesh {mesh}, which does not exist")
            }
            GeometryError::IndexCount { mesh, len } => {
                write!(f, "mesh {mesh}: {len} indices is not a multiple of 3")
            }
            GeometryError::IndexOutOfRange {
                mesh,
                index,
                vertex_count,
            } => write!(
                f,
                "mesh {mesh}: index {index} is out of range ({vertex_count} vertices)"
            ),
            GeometryError::NormalCount {
                mesh,
                normals,
                positions,
            } => write!(f, "mesh {mesh}: {normals} normals for {positions} positions"),
            GeometryError::NonFinite { mesh, vertex } => {
                write!(f, "mesh {mesh}: vertex {vertex} is not finite")
            }
            GeometryError::NonFiniteTransform { node } => {
                write!(f, "node {node} has a non-finite transform")
            }
            GeometryError::AlbedoOutOfRange { mesh, albedo } => {
                write!(f, "mesh {mesh}: albedo {albedo} is not within 0..=1")
            }
        }
    }
}

impl std::error::Error for GeometryError {}

impl Scene {
    /// Checks what [`Scene::flatten`] relies on: nodes name existing meshes, index lists are
    /// whole triangles within range, normals are absent or one per position, every position
    /// and transform is finite, and every albedo lies within 0..=1. Scenes built by hand should
    /// pass this before they are flattened.
    ///
    /// Normals are not checked for finiteness: a NaN, infinite or zero-length normal is
    /// repaired rather than refused, the same way on every path: [`Scene::flatten`] makes it
    /// zero, `GpuMesh::upload` keeps it zero, the peel replaces a zero interpolated normal by
    /// the face normal, and the reference's ray caster does the same. A bad position has no
    /// such repair (the triangle's place is unknown), so it is an error.
    pub fn validate(&self) -> Result<(), GeometryError> {
        for (node, n) in self.nodes.iter().enumerate() {
            if n.mesh >= self.meshes.len() {
                return Err(GeometryError::MissingMesh { node, mesh: n.mesh });
            }
            if !n.world_from_object.is_finite() {
                return Err(GeometryError::NonFiniteTransform { node });
            }
        }
        for (index, mesh) in self.meshes.iter().enumerate() {
            mesh.validate(index)?;
        }
        Ok(())
    }
}

impl Mesh {
    /// [`Scene::validate`] for one mesh; `index` only labels the error.
    fn validate(&self, index: usize) -> Result<(), GeometryError> {
        let mesh = index;
        if !self.indices.len().is_multiple_of(3) {
            return Err(GeometryError::IndexCount {
                mesh,
                len: self.indices.len(),
            });
        }
        if let Some(&bad) = self.indices.iter().find(|&&i| i as usize >= self.positions.len()) {
            return Err(GeometryError::IndexOutOfRange {
                mesh,
                index: bad,
                vertex_count: self.positions.len(),
            });
        }
        if !self.normals.is_empty() && self.normals.len() != self.positions.len() {
            return Err(GeometryError::NormalCount {
                mesh,
                normals: self.normals.len(),
                positions: self.positions.len(),
            });
        }
        if let Some(vertex) = self.positions.iter().position(|v| !v.is_finite()) {
            return Err(GeometryError::NonFinite { mesh, vertex });
        }
        // NaN fails both comparisons, so it is refused too.
        let in_unit_range = |c: f32| (0.0..=1.0).contains(&c);
        if !self.albedo.to_array().into_iter().all(in_unit_range) {
            return Err(GeometryError::AlbedoOutOfRange {
                mesh,
                albedo: self.albedo,
            });
        }
        Ok(())
    }
}
