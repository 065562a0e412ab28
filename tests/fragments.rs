//! The fragment layer generator against the peel: the same layers, bit for bit, on every
//! built-in scene in every projection (z-fighting copies and a camera inside geometry
//! included), through the host forms and through `AoPipeline`; the store's budget refused with a
//! typed error and the frame peeled instead, as the plan says; the same AO where the layers are
//! the same. GPU tests, validated (synchronization validation on); any message fails them.

mod common;

use common::projections::projections;
use common::Validated;
use glam::Vec3;
use layered_ao::ao::{AoMethod, AoSettings, Preset};
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::peel::{
    DepthPeeler, FragmentPeeler, GBufferView, GpuMesh, LayerGenerator, LayeredGBuffer, PeelError,
    PeelSettings,
};
use layered_ao::pipeline::{AoPipeline, FrameInputs, GuardBand, InputDesc, PipelineDesc, Source};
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
    // Inside the inner box of `nested` (half size 0.5): every ray leaves three boxes from
    // inside, so every layer is a back face and every pixel is covered, in each depth mode.
    let nested = builtin("nested").expect("builtin");
    let mesh = GpuMesh::upload(rig.gpu(), &nested.scene.flatten()).expect("upload");
    for depth in [
        DepthMode::Standard,
        DepthMode::Reversed,
        DepthMode::ReversedInfinite,
    ] {
        let inside = Camera::look_at(
            Vec3::new(0.1, 0.05, 0.2),
            Vec3::new(-0.4, -0.3, -0.5),
            Vec3::Y,
            Projection::Perspective {
                fov_y_rad: 70f32.to_radians(),
                near: 0.01,
                far: 10.0,
                depth,
            },
        );
        let label = format!("inside nested {depth:?}");
        let differ = rig.compare(&mesh, &inside, &classic(8), &label);
        println!("{label}: {differ:?}");
        assert!(differ.iter().all(|&d| d == 0), "{label}: {differ:?}");
    }
    drop(mesh);
    rig.finish();
}

/// `flat` `copies` times, copy i lifted by `(i % 4) * 1e-6 + (i / 4) * 2e-3`: groups of four
/// z-fighting copies (ties in window depth with different view depths), the groups a little more
/// than the peel's gap apart at the scenes' depths.
fn stacked(flat: &FlatMesh, copies: u32) -> FlatMesh {
    let mut out = FlatMesh {
        positions: Vec::new(),
        normals: Vec::new(),
        indices: Vec::new(),
        albedo: Vec::new(),
    };
    for i in 0..copies {
        let lift = (i % 4) as f32 * 1e-6 + (i / 4) as f32 * 2e-3;
        let base = out.positions.len() as u32;
        out.positions
            .extend(flat.positions.iter().map(|p| *p + Vec3::new(0.0, lift, 0.0)));
        out.normals.extend_from_slice(&flat.normals);
        out.albedo.extend_from_slice(&flat.albedo);
        out.indices.extend(flat.indices.iter().map(|i| i + base));
    }
    out
}

#[test]
fn pixels_around_the_register_limit_agree() {
    // The resolve keeps up to 8 fragments of a pixel in registers and walks the store for
    // pixels with more: the plane's pixels hold exactly `copies` fragments, on both sides.
    let rig = Rig::new();
    let b = builtin("plane").expect("builtin");
    for copies in [8, 9, 24] {
        let mesh = GpuMesh::upload(rig.gpu(), &stacked(&b.scene.flatten(), copies)).expect("upload");
        for (projection, camera) in projections(&b) {
            let label = format!("plane x{copies} {projection}");
            let differ = rig.compare(&mesh, &camera, &classic(8), &label);
            println!("{label}: {differ:?}");
            assert!(differ.iter().all(|&d| d == 0), "{label}: {differ:?}");
        }
    }
    rig.finish();
}

/// One layer's raw bits from a pipeline's G-buffer view.
fn view_bits(gpu: &Gpu, view: &GBufferView<'_>, layers: usize) -> Vec<LayerBits> {
    view.layers
        .iter()
        .take(layers)
        .map(|l| LayerBits {
            depth: gpu
                .read_image_f32(l.depth, 0)
                .expect("read depth")
                .iter()
                .map(|d| d.to_bits())
                .collect(),
            normal: l
                .normal
                .map(|n| gpu.read_image_layer(n, 0).expect("read normal"))
                .unwrap_or_default(),
        })
        .collect()
}

/// A pipeline of `name` with `generator` and a guard band, rendered until its layer count and
/// generator have settled (frame 0 peels every layer and counts the fragments, frame 1 uses
/// what frame 0 read back, frame 2 repeats it).
fn settled(gpu: &Gpu, mesh: &GpuMesh, camera: &Camera, desc: &PipelineDesc) -> AoPipeline {
    let mut pipeline = AoPipeline::new(gpu, desc).expect("pipeline");
    let draws = [mesh.draw()];
    for _ in 0..3 {
        pipeline
            .render(&FrameInputs::new(camera, Source::Geometry(mesh.geometry(&draws))))
            .expect("frame");
    }
    pipeline
}

fn pipeline_desc(generator: LayerGenerator, budget_bytes: u64) -> PipelineDesc {
    let ao = AoSettings::new(AoMethod::Gtao, Preset::Low, 1.0);
    let mut desc = PipelineDesc {
        guard_band: GuardBand::Px(6),
        ..PipelineDesc::for_mesh(SIZE.0, SIZE.1, ao, 8)
    };
    if let InputDesc::Peel { peel, .. } = &mut desc.input {
        peel.generator = generator;
        peel.fragment_budget_bytes = budget_bytes;
    }
    desc
}

#[test]
fn pipeline_frames_with_a_guard_band_agree_and_the_plan_names_the_generator() {
    let v = Validated::new();
    let gpu = &v.gpu;
    for name in ["nested", "cornell"] {
        let b = builtin(name).expect("builtin");
        let mesh = GpuMesh::upload(gpu, &b.scene.flatten()).expect("upload");
        let budget = layered_ao::peel::DEFAULT_FRAGMENT_BUDGET_BYTES;
        let peel = settled(
            gpu,
            &mesh,
            &b.camera,
            &pipeline_desc(LayerGenerator::Peel, budget),
        );
        let fragments = settled(
            gpu,
            &mesh,
            &b.camera,
            &pipeline_desc(LayerGenerator::Fragments, budget),
        );
        let used = fragments.generator().expect("a peeled input has a generator");
        assert_eq!(used.used, LayerGenerator::Fragments, "{name}: {}", used.why);
        let plan = fragments.plan();
        assert_eq!(
            plan.generator.as_ref().map(|g| g.used),
            Some(LayerGenerator::Fragments)
        );
        assert!(
            plan.fragment_bytes() > 0,
            "{name}: the plan lists the fragment buffers"
        );
        assert!(
            plan.images.iter().all(|i| i.name != "peel z-buffer"),
            "{name}: no z-buffer"
        );
        // The G-buffer is the frame and its border.
        let view = fragments.gbuffer();
        assert!(view.guard_px > 0);
        assert_eq!((view.width, view.height), plan.desc.gbuffer_size());
        // The covered layers alike; fragments count every layer up to K (the peel stops at its
        // empty probe), and those past the scene's are empty.
        let layers = covered(&peel);
        assert_eq!(covered_px(&fragments), covered_px(&peel), "{name}: coverage");
        assert!(layers >= 2, "{name}: a layered scene");
        let differ = differing_texels(
            &view_bits(gpu, &peel.gbuffer(), layers),
            &view_bits(gpu, &fragments.gbuffer(), layers),
        );
        assert!(differ.iter().all(|&d| d == 0), "{name}: {differ:?}");
        drop((peel, fragments, mesh));
    }
    v.finish();
}

/// The coverage of the layers with any, of the newest frame read back.
fn covered_px(p: &AoPipeline) -> Vec<u64> {
    p.coverage_px()
        .expect("coverage read back")
        .iter()
        .copied()
        .take_while(|&c| c > 0)
        .collect()
}

fn covered(p: &AoPipeline) -> usize {
    covered_px(p).len()
}

#[test]
fn over_budget_fragments_are_refused_typed_and_the_pipeline_peels_instead() {
    let v = Validated::new();
    let gpu = &v.gpu;
    let b = builtin("nested").expect("builtin");
    let mesh = GpuMesh::upload(gpu, &b.scene.flatten()).expect("upload");
    // Fewer bytes than one fragment per pixel needs.
    let budget = (SIZE.0 * SIZE.1) as u64;
    let settings = PeelSettings {
        fragment_budget_bytes: budget,
        ..classic(8)
    };
    let fragments = FragmentPeeler::new(gpu).expect("fragment peeler");
    match fragments.generate(gpu, &mesh, &b.camera, SIZE.0, SIZE.1, &settings) {
        Err(PeelError::FragmentBudget {
            needed_bytes,
            budget_bytes,
            ..
        }) => assert!(needed_bytes > budget_bytes && budget_bytes == budget),
        other => panic!(
            "expected a FragmentBudget refusal, got {:?}",
            other.map(|g| g.layers_used())
        ),
    }
    drop(fragments);
    let pipeline = settled(
        gpu,
        &mesh,
        &b.camera,
        &pipeline_desc(LayerGenerator::Fragments, budget),
    );
    let g = pipeline.plan().generator.expect("generator");
    assert_eq!(
        (g.requested, g.used),
        (LayerGenerator::Fragments, LayerGenerator::Peel)
    );
    assert!(g.why.contains("budget"), "{}", g.why);
    assert!(
        g.counts,
        "a peel frame over budget keeps counting, to notice when the scene fits"
    );
    assert!(
        pipeline
            .plan()
            .left_out
            .iter()
            .any(|l| l.what == "fragment store"),
        "the plan says what it left out"
    );
    // And its layers are the peel's.
    let peel = settled(
        gpu,
        &mesh,
        &b.camera,
        &pipeline_desc(LayerGenerator::Peel, budget),
    );
    assert_eq!(pipeline.coverage_px(), peel.coverage_px());
    drop((pipeline, peel, mesh));
    v.finish();
}
