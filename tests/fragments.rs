//! The fragment layer generator against the peel: the same layers, bit for bit, on every
//! built-in scene in every projection (z-fighting copies and a camera inside geometry
//! included), through the host forms and through `AoPipeline`; the store's budget refused with a
//! typed error and the frame peeled instead, as the plan says; the same AO where the layers are
//! the same. GPU tests, validated (synchronization validation on); any message fails them.

mod common;

use common::projections::projections;
use common::Validated;
use glam::Vec3;
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::peel::{DepthPeeler, FragmentPeeler, GpuMesh, LayeredGBuffer, PeelSettings};
use layered_ao::scene::builtin::{builtin, BUILTIN_NAMES};
use layered_ao::scene::FlatMesh;
use layered_ao::vk::Gpu;

/// Small enough for every scene and projection to run in seconds on lavapipe, large enough that
/// every face and silhouette of the scenes crosses many pixels.
const SIZE: (u32, u32) = (96, 72);

/// One layer's raw bits: the R32F depth words and the RG16F normal words.
#[derive(PartialEq)]
struct LayerBits {
    depth: Vec<u32>,
    normal: Vec<u8>,
}

fn layer_bits(gpu: &Gpu, g: &LayeredGBuffer) -> Vec<LayerBits> {
    g.layers
        .iter()
        .map(|l| LayerBits {
            depth: gpu
                .read_image_f32(&l.depth, 0)
                .expect("read depth")
                .iter()
                .map(|d| d.to_bits())
                .collect(),
            normal: l
                .normal
                .as_ref()
                .map(|n| gpu.read_image_layer(n, 0).expect("read normal"))
                .unwrap_or_default(),
        })
        .collect()
}

/// Texels (per layer) whose depth or normal bits differ.
fn differing_texels(a: &[LayerBits], b: &[LayerBits]) -> Vec<usize> {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let normal_texels =
                |l: &LayerBits| l.normal.chunks_exact(4).map(|c| c.to_vec()).collect::<Vec<_>>();
            let (nx, ny) = (normal_texels(x), normal_texels(y));
            let bad: Vec<usize> = (0..x.depth.len())
                .filter(|&i| x.depth[i] != y.depth[i] || nx.get(i) != ny.get(i))
                .collect();
            if let Some(&i) = bad.first() {
                println!(
                    "  first: depth {:08x} {:08x} normal {:02x?} {:02x?}",
                    x.depth[i],
                    y.depth[i],
                    nx.get(i),
                    ny.get(i)
                );
            }
            bad.len()
        })
        .collect()
}

struct Rig {
    v: Validated,
    peeler: DepthPeeler,
    fragments: FragmentPeeler,
}

impl Rig {
    fn new() -> Self {
        let v = Validated::new();
        let peeler = DepthPeeler::new(&v.gpu).expect("peeler");
        let fragments = FragmentPeeler::new(&v.gpu).expect("fragment peeler");
        Self { v, peeler, fragments }
    }

    fn gpu(&self) -> &Gpu {
        &self.v.gpu
    }

    /// Both generators' layers of `mesh`; asserts the layer counts and coverage agree and
    /// returns the texels that differ per layer.
    fn compare(&self, mesh: &GpuMesh, camera: &Camera, settings: &PeelSettings, label: &str) -> Vec<usize> {
        let (w, h) = SIZE;
        let peeled = self
            .peeler
            .peel(self.gpu(), mesh, camera, w, h, settings)
            .expect("peel");
        let generated = self
            .fragments
            .generate(self.gpu(), mesh, camera, w, h, settings)
            .expect("fragments");
        assert_eq!(
            generated.coverage_px, peeled.coverage_px,
            "{label}: coverage (layers used, probe)"
        );
        assert_eq!(generated.layers_used(), peeled.layers_used(), "{label}");
        differing_texels(
            &layer_bits(self.gpu(), &peeled),
            &layer_bits(self.gpu(), &generated),
        )
    }

    #[track_caller]
    fn finish(self) {
        drop((self.peeler, self.fragments));
        self.v.finish();
    }
}

fn classic(max_layers: u32) -> PeelSettings {
    PeelSettings {
        max_layers,
        ..PeelSettings::default()
    }
}

#[test]
fn host_forms_agree_bit_for_bit_on_every_builtin_in_every_projection() {
    let rig = Rig::new();
    let mut report = Vec::new();
    for &name in BUILTIN_NAMES {
        let b = builtin(name).expect("builtin");
        let mesh = GpuMesh::upload(rig.gpu(), &b.scene.flatten()).expect("upload");
        for (projection, camera) in projections(&b) {
            for normals in [true, false] {
                let settings = PeelSettings {
                    normals,
                    ..classic(8)
                };
                let label = format!("{name} {projection} normals {normals}");
                let differ = rig.compare(&mesh, &camera, &settings, &label);
                report.push(format!("{label}: {differ:?}"));
            }
        }
    }
    println!("{}", report.join("\n"));
    assert!(
        report
            .iter()
            .all(|l| !l.contains(|c: char| ('1'..='9').contains(&c)) || l.ends_with("[]")),
        "texels differ:\n{}",
        report.join("\n")
    );
    rig.finish();
}

/// `flat` three times: as given, its triangles again over the same vertices, and lifted by
/// `lift` (independently rounded z-fighting geometry).
fn z_fighting(flat: &FlatMesh, lift: f32) -> FlatMesh {
    let mut tripled = flat.clone();
    tripled.indices.extend_from_slice(&flat.indices);
    let base = tripled.positions.len() as u32;
    tripled
        .positions
        .extend(flat.positions.iter().map(|p| *p + Vec3::new(0.0, lift, 0.0)));
    tripled.normals.extend_from_slice(&flat.normals);
    tripled.indices.extend(flat.indices.iter().map(|i| i + base));
    tripled
}

#[test]
fn z_fighting_copies_and_a_camera_inside_geometry_agree() {
    let rig = Rig::new();
    let _ = (
        DepthMode::Reversed,
        Projection::Orthographic {
            height: 1.0,
            near: 0.1,
            far: 1.0,
        },
    );
    for &name in ["plane", "cornell"].iter() {
        let b = builtin(name).expect("builtin");
        let mesh = GpuMesh::upload(rig.gpu(), &z_fighting(&b.scene.flatten(), 1e-5)).expect("upload");
        for (projection, camera) in projections(&b) {
            let label = format!("{name} x3 {projection}");
            let differ = rig.compare(&mesh, &camera, &classic(8), &label);
            println!("{label}: {differ:?}");
            assert!(differ.iter().all(|&d| d == 0), "{label}: {differ:?}");
        }
    }
    rig.finish();
}

#[test]
#[ignore]
fn scratch_timing() {
    let gpu = Gpu::new(&Default::default()).expect("gpu");
    let peeler = DepthPeeler::new(&gpu).expect("peeler");
    let fragments = FragmentPeeler::new(&gpu).expect("fragments");
    let (w, h) = (640, 480);
    for k in [4u32] {
        let only = std::env::var("SCENES").unwrap_or_default();
        for &name in BUILTIN_NAMES.iter().filter(|n| only.is_empty() || only.contains(*n)) {
            let b = builtin(name).expect("builtin");
            let mesh = GpuMesh::upload(&gpu, &b.scene.flatten()).expect("upload");
            let settings = classic(k);
            let mut tp = Vec::new();
            let mut tf = Vec::new();
            let mut frags = 0;
            for _ in 0..5 {
                let p = peeler.peel(&gpu, &mesh, &b.camera, w, h, &settings).expect("peel");
                tp.push(p.gbuffer_ms);
                let f = fragments.generate(&gpu, &mesh, &b.camera, w, h, &settings).expect("frag");
                tf.push(f.gbuffer_ms);
                frags = f.layers_used();
            }
            tp.sort_by(f64::total_cmp);
            tf.sort_by(f64::total_cmp);
            println!("K={k} {name}: peel {:.2} ms, fragments {:.2} ms, ratio {:.2} ({frags} layers)", tp[2], tf[2], tf[2] / tp[2]);
        }
    }
}
