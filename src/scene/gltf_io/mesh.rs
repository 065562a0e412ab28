//! glTF meshes to [`Mesh`]es: triangle lists from lists, strips and fans, normals read or
//! computed, and one mesh per albedo.

use glam::Vec3;
use gltf::mesh::Mode;
use gltf::Semantic;

use super::accessor::{read_indices, read_vec3};
use super::import::Ctx;
use super::GltfError;
use crate::scene::Mesh;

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

/// The albedo of a primitive's material (see the module docs), noting what is ignored.
fn primitive_albedo(ctx: &mut Ctx<'_>, prim: &gltf::Primitive<'_>) -> Vec3 {
    let material = prim.material();
    let pbr = material.pbr_metallic_roughness();
    if let (Some(index), Some(_)) = (material.index(), pbr.base_color_texture()) {
        ctx.ignored_textures.insert(index);
    }
    if prim.get(&Semantic::Colors(0)).is_some() {
        ctx.ignored_vertex_colours += 1;
    }
    let [r, g, b, _alpha] = pbr.base_color_factor();
    let raw = Vec3::new(r, g, b);
    // JSON cannot say NaN, but a huge literal becomes infinity as f32; clamp and say so.
    let clamped = Vec3::from_array(
        raw.to_array()
            .map(|c| if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) }),
    );
    if clamped != raw {
        ctx.clamped_albedo.insert(material.index().unwrap_or(usize::MAX));
    }
    clamped
}

/// Converts one glTF mesh into one [`Mesh`] per distinct albedo (in order of first
/// appearance), each merging the triangle primitives of that albedo.
pub(super) fn convert_mesh(ctx: &mut Ctx<'_>, mesh: &gltf::Mesh<'_>) -> Result<Vec<Mesh>, GltfError> {
    let mut meshes: Vec<Mesh> = Vec::new();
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
        let albedo = primitive_albedo(ctx, &prim);
        let slot = match meshes.iter().position(|m| m.albedo == albedo) {
            Some(k) => k,
            None => {
                meshes.push(Mesh {
                    albedo,
                    ..Mesh::default()
                });
                meshes.len() - 1
            }
        };
        append_primitive(ctx, &mut meshes[slot], positions, normals, &indices)?;
    }
    Ok(meshes)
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
