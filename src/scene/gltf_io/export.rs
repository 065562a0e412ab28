//! `.glb` export of a [`FlatMesh`], written as `gltf::json` values and a `gltf::Glb`.

use std::path::Path;

use glam::Vec3;
use gltf::json;
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::buffer::Target;
use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::Checked::Valid;

use super::{GltfError, MEMORY_LABEL};
use crate::scene::{Aabb, FlatMesh};

/// Writes `flat` as a binary glTF 2.0 file: one mesh under one identity node, with one
/// triangle-list primitive (POSITION, NORMAL, u32 indices) per run of consecutive triangles
/// of one albedo, and one material per albedo (`baseColorFactor`, not metallic).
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
    if !flat.albedo.is_empty() && flat.albedo.len() != flat.positions.len() {
        return Err(invalid(format!(
            "{} albedo values for {} positions",
            flat.albedo.len(),
            flat.positions.len()
        )));
    }
    // glTF's baseColorFactor is within 0..=1 (and JSON has no NaN).
    if let Some(bad) = flat
        .albedo
        .iter()
        .find(|a| !a.to_array().iter().all(|c| (0.0..=1.0).contains(c)))
    {
        return Err(invalid(format!("albedo {bad} is not within 0..=1")));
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

/// One exported primitive: a run of consecutive triangles of one albedo (a triangle's albedo
/// is its first corner's), with the vertices it uses in their original order.
struct Run {
    albedo: Vec3,
    /// Indices into the flat mesh's vertices, ascending.
    vertices: Vec<u32>,
    /// Triangle list into `vertices`.
    indices: Vec<u32>,
}

/// Splits `flat` into [`Run`]s. Runs keep the triangle order, and for geometry from
/// [`crate::scene::Scene::flatten`] (each mesh's vertices contiguous, one albedo per mesh) the
/// runs' vertices concatenate back to the original vertex order.
fn albedo_runs(flat: &FlatMesh) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    let mut start = 0;
    let triangles = flat.indices.chunks_exact(3).collect::<Vec<_>>();
    let colour = |t: &[u32]| flat.albedo_at(t[0] as usize);
    // Old vertex index -> index within the current run; only the current run's entries are read.
    let mut local = vec![0u32; flat.positions.len()];
    while start < triangles.len() {
        let albedo = colour(triangles[start]);
        let end = (start..triangles.len())
            .find(|&t| colour(triangles[t]) != albedo)
            .unwrap_or(triangles.len());
        let mut vertices: Vec<u32> = triangles[start..end]
            .iter()
            .flat_map(|t| t.iter().copied())
            .collect();
        vertices.sort_unstable();
        vertices.dedup();
        for (k, &v) in vertices.iter().enumerate() {
            local[v as usize] = k as u32;
        }
        let indices = triangles[start..end]
            .iter()
            .flat_map(|t| t.iter().map(|&v| local[v as usize]))
            .collect();
        runs.push(Run {
            albedo,
            vertices,
            indices,
        });
        start = end;
    }
    runs
}

fn glb_bytes(flat: &FlatMesh, file: &Path) -> Result<Vec<u8>, GltfError> {
    check_exportable(flat, file)?;
    let runs = albedo_runs(flat);
    // Binary layout: all positions, all normals, all indices, run after run within each; every
    // element is 4-byte sized, so every view and accessor starts 4-byte aligned as required.
    let vertex_count: usize = runs.iter().map(|r| r.vertices.len()).sum();
    let index_count: usize = runs.iter().map(|r| r.indices.len()).sum();
    let mut bin = Vec::with_capacity(vertex_count * 24 + index_count * 4);
    for attribute in [&flat.positions, &flat.normals] {
        for run in &runs {
            for &v in &run.vertices {
                for c in attribute[v as usize].to_array() {
                    bin.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
    }
    for run in &runs {
        for &i in &run.indices {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    // Vertices shared between runs are written once per run, so the size is checked again.
    if bin.len() as u64 > u32::MAX as u64 / 2 {
        return Err(GltfError::TooLarge {
            file: file.to_path_buf(),
            what: "the binary size of the mesh in bytes",
            count: bin.len() as u64,
            limit: u32::MAX as u64 / 2,
        });
    }

    let mut root = json::Root {
        asset: json::Asset {
            generator: Some(format!("layered-ao {}", env!("CARGO_PKG_VERSION"))),
            ..json::Asset::default()
        },
        ..json::Root::default()
    };
    let buffer = root.push(json::Buffer {
        byte_length: bin.len().into(),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let vec3_bytes = vertex_count * 12;
    let mut view = |offset: usize, length: usize, target: Target| {
        root.push(json::buffer::View {
            buffer,
            byte_length: length.into(),
            byte_offset: Some(offset.into()),
            byte_stride: None,
            name: None,
            target: Some(Valid(target)),
            extensions: None,
            extras: Default::default(),
        })
    };
    let positions = view(0, vec3_bytes, Target::ArrayBuffer);
    let normals = view(vec3_bytes, vec3_bytes, Target::ArrayBuffer);
    let indices = view(2 * vec3_bytes, index_count * 4, Target::ElementArrayBuffer);

    // One material per distinct albedo; metallic 0 and roughness 1 make it the plain diffuse
    // surface the albedo describes (glTF's default material is metallic).
    let mut materials: Vec<(Vec3, json::Index<json::Material>)> = Vec::new();
    let mut primitives = Vec::new();
    let (mut vertex_at, mut index_at) = (0usize, 0usize);
    for run in &runs {
        let material = match materials.iter().find(|(albedo, _)| *albedo == run.albedo) {
            Some(&(_, index)) => index,
            None => {
                let index = root.push(diffuse_material(run.albedo));
                materials.push((run.albedo, index));
                index
            }
        };
        let mut bounds = Aabb::EMPTY;
        for &v in &run.vertices {
            bounds.grow(flat.positions[v as usize]);
        }
        let (vc, ic) = (run.vertices.len(), run.indices.len());
        // POSITION must state its bounds.
        let position = root.push(json::Accessor {
            min: Some(vec3_value(bounds.min)),
            max: Some(vec3_value(bounds.max)),
            ..accessor(positions, vertex_at * 12, vc, ComponentType::F32, Type::Vec3)
        });
        let normal = root.push(accessor(
            normals,
            vertex_at * 12,
            vc,
            ComponentType::F32,
            Type::Vec3,
        ));
        let index = root.push(accessor(
            indices,
            index_at * 4,
            ic,
            ComponentType::U32,
            Type::Scalar,
        ));
        primitives.push(json::mesh::Primitive {
            attributes: [
                (Valid(Semantic::Positions), position),
                (Valid(Semantic::Normals), normal),
            ]
            .into(),
            indices: Some(index),
            material: Some(material),
            mode: Valid(Mode::Triangles),
            targets: None,
            extensions: None,
            extras: Default::default(),
        });
        vertex_at += vc;
        index_at += ic;
    }
    let mesh = root.push(json::Mesh {
        primitives,
        weights: None,
        name: None,
        extensions: None,
        extras: Default::default(),
    });
    let node = root.push(json::Node {
        mesh: Some(mesh),
        ..json::Node::default()
    });
    let scene = root.push(json::Scene {
        nodes: vec![node],
        name: None,
        extensions: None,
        extras: Default::default(),
    });
    root.scene = Some(scene);

    let json = root.to_vec().map_err(|e| GltfError::InvalidGeometry {
        file: file.to_path_buf(),
        reason: format!("glTF JSON: {e}"),
    })?;
    let glb = gltf::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            // Glb::to_vec computes the length itself.
            length: 0,
        },
        json: json.into(),
        bin: Some(bin.into()),
    };
    glb.to_vec().map_err(|e| GltfError::InvalidGeometry {
        file: file.to_path_buf(),
        reason: format!("GLB: {e}"),
    })
}

/// A tightly packed, non-normalised accessor of `count` elements at `offset` in `view`.
fn accessor(
    view: json::Index<json::buffer::View>,
    offset: usize,
    count: usize,
    component: ComponentType,
    type_: Type,
) -> json::Accessor {
    json::Accessor {
        buffer_view: Some(view),
        byte_offset: Some(offset.into()),
        count: count.into(),
        component_type: Valid(json::accessor::GenericComponentType(component)),
        type_: Valid(type_),
        min: None,
        max: None,
        name: None,
        normalized: false,
        sparse: None,
        extensions: None,
        extras: Default::default(),
    }
}

/// The plain diffuse material of `albedo`: not metallic, fully rough.
fn diffuse_material(albedo: Vec3) -> json::Material {
    json::Material {
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor(albedo.extend(1.0).to_array()),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(1.0),
            ..Default::default()
        },
        ..Default::default()
    }
}

/// A JSON array of three numbers, each parsing back to the same f32.
fn vec3_value(v: Vec3) -> json::Value {
    json::Value::from(v.to_array().map(f64::from).to_vec())
}
