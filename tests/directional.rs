//! Bent normals and SSDO through the one pipeline, on lavapipe with validation on: the
//! analytic open plane for every normal-reading method, K and resolution; every output
//! finite, unit bent normals, non-negative radiance and zero sky on cornell; the GPU against
//! the CPU directional reference on cornell; what the plan declares and leaves out.

mod common;

use common::frames::Mesh;
use common::Validated;
use glam::Vec3;
use layered_ao::ao::{AoMethod, AoSettings, Preset};
use layered_ao::camera::Camera;
use layered_ao::lighting::Lighting;
use layered_ao::pipeline::{AoPipeline, InputDesc, Outputs, PipelineDesc, PipelineError, Resolution};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{
    ao_baseline, bent_normal_metrics, compute_directional_reference, ssdo_metrics, DirectionalImage,
    DirectionalSettings,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::scene::FlatMesh;
use layered_ao::vk::Gpu;

const METHODS: [AoMethod; 3] = [AoMethod::Gtao, AoMethod::Hbao, AoMethod::SsaoNormal];

/// One frame's results on the host, row 0 at the top.
struct Directional {
    ao: Vec<f32>,
    /// World space; sky 0.
    bent: Vec<Vec3>,
    /// Length of the stored view-space vector (1 on surfaces, 0 on sky).
    bent_len: Vec<f32>,
    ssdo: Vec<Vec3>,
    /// The SSDO image's alpha: 1 on surfaces, 0 on sky.
    surface: Vec<bool>,
    direct: Vec<Vec3>,
}

fn desc(w: u32, h: u32, method: AoMethod, radius: f32, layers: u32, dual: bool) -> PipelineDesc {
    PipelineDesc {
        resolution: if dual {
            Resolution::dual()
        } else {
            Resolution::Full
        },
        outputs: Outputs::all(),
        ..PipelineDesc::for_mesh(w, h, AoSettings::new(method, Preset::High, radius), layers)
    }
}

fn render(gpu: &Gpu, desc: &PipelineDesc, flat: &FlatMesh, camera: &Camera) -> Directional {
    let mesh = Mesh::upload(gpu, flat);
    let mut pipeline = AoPipeline::new(gpu, desc).expect("pipeline");
    // Twice: the second frame peels the layers the first one counted.
    for _ in 0..2 {
        pipeline.render(&mesh.frame(camera)).expect("frame");
    }
    let read = |image: Option<&layered_ao::vk::Image>| {
        gpu.read_image_rgba16f(image.expect("asked for"), 0)
            .expect("readback")
    };
    let bent_view = read(pipeline.bent_normal_image());
    let ssdo = read(pipeline.ssdo_image());
    let direct = read(pipeline.direct_light_image());
    let world_from_view = camera.view_from_world.inverse();
    let rgb = |t: &[f32; 4]| Vec3::new(t[0], t[1], t[2]);
    Directional {
        ao: gpu.read_image_f32(pipeline.ao_image(), 0).expect("ao"),
        bent: bent_view
            .iter()
            .map(|t| world_from_view.transform_vector3(rgb(t)))
            .collect(),
        bent_len: bent_view.iter().map(|t| rgb(t).length()).collect(),
        surface: ssdo.iter().map(|t| t[3] > 0.5).collect(),
        ssdo: ssdo.iter().map(rgb).collect(),
        direct: direct.iter().map(rgb).collect(),
    }
}

/// Half floats carry 11 significant bits: a relative error up to 2^-11 per stored value.
const HALF_REL: f32 = 1.0 / 2048.0;

/// On the open plane every direction of every receiver is free: the bent normal is the normal
/// and E_sky the closed form pi L_h + (2 pi / 3)(L_z - L_h). The kernels integrate the sky
/// gradient in closed form over each slice (gtao, hbao) or take it as that closed form times
/// the visible fraction of their rays (ssao-normal), so both are exact up to the half-float
/// store (relative 2^-11, the bent normal's angle 2^-11 rad = 0.03 deg) and f32 rounding; the
/// tolerance allows 4 half-float steps. The bent normal's bound is the 0.5 degree of the brief.
#[test]
fn an_open_plane_gives_the_normal_and_the_analytic_sky_for_every_method_k_and_resolution() {
    let v = Validated::new();
    let scene = builtin("plane").expect("built-in");
    let flat = scene.scene.flatten();
    let lighting = Lighting::default();
    let rho = flat.albedo[0];
    assert!(flat.albedo.iter().all(|a| *a == rho), "the plane has one albedo");
    let expected_ssdo = rho / std::f32::consts::PI * lighting.open_sky_irradiance(Vec3::Y);
    let expected_direct = lighting.direct_radiance(rho, Vec3::Y);
    for method in METHODS {
        for layers in [1, 4] {
            for dual in [false, true] {
                let what = format!("{} K={layers} dual={dual}", method.name());
                let d = render(
                    &v.gpu,
                    &desc(64, 48, method, scene.radius, layers, dual),
                    &flat,
                    &scene.camera,
                );
                let surfaces: Vec<usize> = (0..d.ssdo.len()).filter(|&i| d.surface[i]).collect();
                assert!(surfaces.len() > 500, "{what}: {} surface pixels", surfaces.len());
                let mut worst_deg = 0.0f32;
                for &i in &surfaces {
                    worst_deg = worst_deg.max(d.bent[i].angle_between(Vec3::Y).to_degrees());
                    for (got, want, name) in [
                        (d.ssdo[i], expected_ssdo, "ssdo"),
                        (d.direct[i], expected_direct, "direct"),
                    ] {
                        let err = (got - want).abs().max_element() / want.max_element();
                        assert!(err <= 4.0 * HALF_REL, "{what}, pixel {i}: {name} {got} vs {want}");
                    }
                }
                assert!(
                    worst_deg < 0.5,
                    "{what}: bent normal {worst_deg} deg off the normal"
                );
            }
        }
    }
    v.finish();
}

/// The directional reference of cornell, small enough for a test: 64 x 48 px, 256 rays
/// (mean SSDO standard error about 0.005 at that count, well below the errors compared).
fn cornell_reference(flat: &FlatMesh, camera: &Camera, radius: f32) -> DirectionalImage {
    let caster = RayCaster::new(flat);
    compute_directional_reference(
        flat,
        &caster,
        camera,
        64,
        48,
        &DirectionalSettings::new(radius, 256),
    )
    .expect("reference")
}

/// Every output is finite; bent normals have unit length (half floats: within 4 steps) and are
/// in the hemisphere of nothing in particular but never zero on a surface; radiance and direct
/// light are non-negative; sky pixels are 0 in every image. Against the CPU reference,
/// gtao K = 4 must beat the AO-only baseline of its own k_A (SSDO RMSE below 0.8x the
/// baseline's: the targets ask 0.6x at 320 x 240; 0.8x leaves room for the coarser test image,
/// whose 64 px span only a few pixels of every wall contact) and its bent normals must lie within a mean
/// 12 degrees of the reference's (the 8 degree target at 320 x 240, plus half again for the
/// 5x coarser pixels whose kernel footprint is a few texels). Each method, full and dual.
#[test]
fn cornell_outputs_are_well_formed_and_close_to_the_reference() {
    let v = Validated::new();
    let scene = builtin("cornell").expect("built-in");
    let flat = scene.scene.flatten();
    let reference = cornell_reference(&flat, &scene.camera, scene.radius);
    for method in METHODS {
        for dual in [false, true] {
            let what = format!("{} dual={dual}", method.name());
            let d = render(
                &v.gpu,
                &desc(64, 48, method, scene.radius, 4, dual),
                &flat,
                &scene.camera,
            );
            for i in 0..d.ssdo.len() {
                assert!(
                    d.bent[i].is_finite() && d.ssdo[i].is_finite() && d.direct[i].is_finite(),
                    "{what}: pixel {i}"
                );
                if d.surface[i] {
                    assert!(
                        (d.bent_len[i] - 1.0).abs() <= 4.0 * HALF_REL,
                        "{what}: |b| = {}",
                        d.bent_len[i]
                    );
                    assert!(
                        d.ssdo[i].min_element() >= 0.0 && d.direct[i].min_element() >= 0.0,
                        "{what}: pixel {i}"
                    );
                } else {
                    assert_eq!(d.bent[i], Vec3::ZERO, "{what}: sky pixel {i}");
                    assert_eq!(d.ssdo[i], Vec3::ZERO, "{what}: sky pixel {i}");
                    assert_eq!(d.direct[i], Vec3::ZERO, "{what}: sky pixel {i}");
                }
            }
            // Where the G-buffer has no surface the reference's normal stands in (edge pixels).
            let bent: Vec<Vec3> = (0..d.bent.len())
                .map(|i| {
                    if d.surface[i] {
                        d.bent[i]
                    } else {
                        reference.normal[i]
                    }
                })
                .collect();
            let b = bent_normal_metrics(&bent, &reference).expect("bent metrics");
            let baseline = ao_baseline(&d.ao, &reference).expect("baseline");
            let s = ssdo_metrics(&d.ssdo, &baseline, &reference).expect("ssdo metrics");
            eprintln!(
                "{what}: bent mean {:.2} p95 {:.2} deg; ssdo rmse {:.4} baseline {:.4} ({:.3}x)",
                b.mean_deg,
                b.p95_deg,
                s.rmse,
                s.rmse_baseline,
                s.rmse / s.rmse_baseline
            );
            if method == AoMethod::Gtao && !dual {
                assert!(b.mean_deg < 12.0, "{what}: mean bent-normal angle {}", b.mean_deg);
                assert!(
                    s.rmse < 0.8 * s.rmse_baseline,
                    "{what}: {} vs {}",
                    s.rmse,
                    s.rmse_baseline
                );
            }
            // Every method is better than knowing nothing of directions.
            assert!(
                s.rmse < s.rmse_baseline,
                "{what}: {} vs baseline {}",
                s.rmse,
                s.rmse_baseline
            );
        }
    }
    v.finish();
}

/// The plan declares exactly what is asked for; with outputs off it declares none of it,
/// and a method without normals, or an input without albedo, is told or refused.
#[test]
fn the_plan_declares_the_outputs_asked_for_and_refuses_what_cannot_be_given() {
    let ao = AoSettings::new(AoMethod::Gtao, Preset::High, 0.5);
    let names = |d: &PipelineDesc| -> Vec<String> {
        AoPipeline::plan_for(d)
            .expect("plan")
            .images
            .iter()
            .map(|i| i.name.clone())
            .collect()
    };
    let off = PipelineDesc::for_mesh(64, 48, ao, 4);
    let n = names(&off);
    assert!(
        !n.iter()
            .any(|x| x.contains("bent") || x.contains("ssdo") || x.contains("albedo")),
        "{n:?}"
    );
    let bent = PipelineDesc {
        outputs: Outputs::parse("ao,bent-normals").expect("list"),
        ..off
    };
    let n = names(&bent);
    assert!(n.iter().any(|x| x == "bent normals"), "{n:?}");
    assert!(
        !n.iter().any(|x| x.contains("ssdo") || x.contains("albedo")),
        "{n:?}"
    );
    let all = PipelineDesc {
        outputs: Outputs::all(),
        ..off
    };
    let n = names(&all);
    for want in [
        "bent normals",
        "ssdo",
        "direct light",
        "albedo layer 0",
        "albedo layer 3",
    ] {
        assert!(n.iter().any(|x| x == want), "{want} missing from {n:?}");
    }
    let dual = PipelineDesc {
        resolution: Resolution::dual(),
        ..all
    };
    let n = names(&dual);
    for want in [
        "half bent normals",
        "half sky irradiance",
        "small-radius bounce irradiance",
        "ssdo",
    ] {
        assert!(n.iter().any(|x| x == want), "{want} missing from {n:?}");
    }
    let ssao = PipelineDesc {
        ao: AoSettings::new(AoMethod::Ssao, Preset::High, 0.5),
        ..all
    };
    let plan = AoPipeline::plan_for(&ssao).expect("plan");
    assert!(
        plan.left_out.iter().any(|l| l.what == "bent normals and SSDO"),
        "{:?}",
        plan.left_out
    );
    let layers = PipelineDesc {
        input: InputDesc::Layers {
            max_layers: 4,
            normals: true,
        },
        ..all
    };
    assert!(matches!(layers.validate(), Err(PipelineError::InvalidDesc(_))));
    assert!(Outputs::parse("ao,sdo").is_err());
}

/// One output asked for alone, at full and dual resolution, is the output of a frame that
/// computes both (the kernels' variants and the upsample's combination do not depend on
/// the other one), and the frame records without a validation message.
#[test]
fn one_output_alone_equals_that_output_of_a_frame_with_both() {
    let v = Validated::new();
    let scene = builtin("cornell").expect("built-in");
    let flat = scene.scene.flatten();
    let mesh = Mesh::upload(&v.gpu, &flat);
    let frame = |desc: &PipelineDesc| {
        let mut pipeline = AoPipeline::new(&v.gpu, desc).expect("pipeline");
        // Twice: the second frame peels the layers the first one counted.
        for _ in 0..2 {
            pipeline.render(&mesh.frame(&scene.camera)).expect("frame");
        }
        let read =
            |i: Option<&layered_ao::vk::Image>| i.map(|i| v.gpu.read_image_rgba16f(i, 0).expect("readback"));
        (read(pipeline.bent_normal_image()), read(pipeline.ssdo_image()))
    };
    for dual in [false, true] {
        let both = desc(64, 48, AoMethod::Gtao, scene.radius, 4, dual);
        let (bent, ssdo) = frame(&both);
        for (bent_normals, ssdo_on) in [(true, false), (false, true)] {
            let alone = PipelineDesc {
                outputs: Outputs {
                    bent_normals,
                    ssdo: ssdo_on,
                    ..both.outputs
                },
                ..both
            };
            let (b, s) = frame(&alone);
            let what = format!("dual={dual} bent={bent_normals} ssdo={ssdo_on}");
            assert_eq!(b.is_some(), bent_normals, "{what}: bent normal image");
            assert_eq!(s.is_some(), ssdo_on, "{what}: ssdo image");
            if bent_normals {
                assert_eq!(b, bent, "{what}: bent normals");
            } else {
                assert_eq!(s, ssdo, "{what}: ssdo");
            }
        }
    }
    drop(mesh);
    v.finish();
}
