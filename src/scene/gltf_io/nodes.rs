//! The node hierarchy: transforms composed in f64 down from the roots, each mesh converted on
//! first use, with limits on depth, visits, instances and triangles.

use glam::{DMat4, Mat4};

use super::import::Ctx;
use super::mesh::convert_mesh;
use super::{GltfError, MAX_HIERARCHY_DEPTH, MAX_INSTANCED_TRIANGLES, MAX_INSTANCES, MAX_NODE_VISITS};
use crate::scene::{Node, Scene};

/// Walks the node hierarchy and instantiates meshes.
struct Walker<'c, 'f> {
    ctx: &'c mut Ctx<'f>,
    /// glTF mesh index -> its slots in `scene.meshes` (one per albedo), converted on first use.
    converted: Vec<Option<std::ops::Range<usize>>>,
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
        let slots = match self.converted.get(mesh.index()).cloned().flatten() {
            Some(slots) => slots,
            None => {
                let converted = convert_mesh(self.ctx, mesh)?;
                let first = self.scene.meshes.len();
                self.scene.meshes.extend(converted);
                let slots = first..self.scene.meshes.len();
                if let Some(entry) = self.converted.get_mut(mesh.index()) {
                    *entry = Some(slots.clone());
                }
                slots
            }
        };
        for slot in slots {
            let triangles = (self.scene.meshes[slot].indices.len() / 3) as u64;
            if triangles == 0 {
                continue;
            }
            self.instances += 1;
            self.triangles += triangles;
            self.check_limits()?;
            self.scene.nodes.push(Node {
                mesh: slot,
                world_from_object: world,
            });
        }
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

pub(super) fn build_scene(doc: &gltf::Document, ctx: &mut Ctx<'_>) -> Result<Scene, GltfError> {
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
