//! Dual resolution through the pipeline on lavapipe, validated: close to full resolution
//! against the reference, a downsample that copies one real texel's stack per 2x2 block, no
//! bleeding across a depth step in the upsample, odd or one-pixel-wide sizes, and the small
//! term's full radius where the radius spans a few pixels.
#![cfg(feature = "reference")]

mod common;

use common::frames::{read_ao, Mesh};
use common::Validated;
use glam::{DMat4, Vec3};
use layered_ao::ao::{AoMethod, AoSettings, Preset};
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::dual::{half_size, DualSettings};
use layered_ao::pipeline::{AoPipeline, PipelineDesc, Resolution};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{compute_reference, error_metrics, ReferenceSettings};
use layered_ao::scene::builtin::{builtin, quad_mesh};
use layered_ao::scene::{Node, Scene};
use layered_ao::vk::{Gpu, Image};

fn persp() -> Projection {
    Projection::Perspective {
        fov_y_rad: 60f32.to_radians(),
        near: 0.1,
        far: 50.0,
        depth: DepthMode::Standard,
    }
}

fn read(gpu: &Gpu, image: Option<&Image>, what: &str) -> Vec<f32> {
    let image = image.unwrap_or_else(|| panic!("{what} is planned"));
    gpu.read_image_f32(image, 0).expect("readback")
}

/// The downsample's rule, on the host: of each 2x2 block (clamped at odd edges) the texel
/// whose layer-0 linear depth is the second smallest (the smallest when the second is empty),
/// sorted as the shader sorts; every half-resolution layer is that texel's layer.
fn chosen_texels(depth0: &[f32], (w, h): (u32, u32)) -> Vec<usize> {
    let (hw, hh) = (half_size(w), half_size(h));
    let mut chosen = Vec::new();
    for hy in 0..hh {
        for hx in 0..hw {
            let mut block: Vec<(f32, usize)> = (0..4u32)
                .map(|i| {
                    let (x, y) = ((2 * hx + (i & 1)).min(w - 1), (2 * hy + (i >> 1)).min(h - 1));
                    let j = (y * w + x) as usize;
                    let s = depth0[j];
                    (
                        if s.is_infinite() || s.is_nan() {
                            f32::INFINITY
                        } else {
                            s.abs()
                        },
                        j,
                    )
                })
                .collect();
            // A stable sort: equal keys keep their order, as in the shader's bubble sort.
            block.sort_by(|a, b| a.0.total_cmp(&b.0));
            chosen.push(if block[1].0.is_infinite() {
                block[0].1
            } else {
                block[1].1
            });
        }
    }
    chosen
}

#[test]
fn dual_stays_close_to_full_resolution_and_downsamples_real_texels() {
    let v = Validated::new();
    // Odd size on purpose: the last half-resolution row and column cover one full-res pixel.
    // 161 x 121 rather than smaller: at 97 x 73 a crease is two or three pixels wide and the
    // half-resolution term's own darkening there (cornell bias -0.016) is most of the error.
    let (w, h) = (161, 121);
    for name in ["cornell", "halo"] {
        let scene = builtin(name).expect("scene");
        let flat = scene.scene.flatten();
        let reference = compute_reference(
            &flat,
            &RayCaster::new(&flat),
            &scene.camera,
            w,
            h,
            &ReferenceSettings::new(scene.radius, 256),
        )
        .expect("reference");
        let mesh = Mesh::upload(&v.gpu, &flat);
        let settings = AoSettings::new(AoMethod::SsaoNormal, Preset::High, scene.radius);
        let full_desc = PipelineDesc::for_mesh(w, h, settings, 4);
        let mut full = AoPipeline::new(&v.gpu, &full_desc).expect("full");
        full.render(&mesh.frame(&scene.camera)).expect("full frame");
        let mut dual = AoPipeline::new(
            &v.gpu,
            &PipelineDesc {
                resolution: Resolution::dual(),
                ..full_desc
            },
        )
        .expect("dual");
        let recorded = dual
            .render(&mesh.frame(&scene.camera))
            .expect("dual frame")
            .layers;
        let full_ao = read_ao(&v.gpu, &full);
        let dual_ao = read_ao(&v.gpu, &dual);
        assert!(dual_ao.iter().all(|k| k.is_finite() && (0.0..=1.0).contains(k)));
        let full_rmse = error_metrics(&full_ao, &reference).expect("metrics").rmse;
        let dual_rmse = error_metrics(&dual_ao, &reference).expect("metrics").rmse;
        eprintln!(
            "{name}: full {full_rmse:.4} dual {dual_rmse:.4} (ref stderr {:.4})",
            reference.mean_stderr
        );
        // Half resolution loses contact detail in creases: the second-nearest depth of a 2x2
        // block puts the nearer surface of a crease into the half-resolution term, which
        // darkens it (measured here: cornell 0.0351 -> 0.0447, bias +0.0024 -> -0.0100, +27%;
        // halo 0.0101 -> 0.0074, better because the half-res term sees all layers at full
        // radius). Before ssao-normal's rays ended at the radius (K > 1) its own brightness hid
        // that darkening (cornell +9% here). 1.5x bounds it with room for noise.
        assert!(
            dual_rmse <= 1.5 * full_rmse,
            "{name}: dual {dual_rmse} vs full {full_rmse}"
        );
        // The downsample copies each block's chosen texel, every layer of it, bit for bit:
        // never an average, never layers of two different view rays.
        let g = dual.gbuffer();
        assert_eq!(g.layers.len() as u32, recorded);
        let layers: Vec<Vec<f32>> = g
            .layers
            .iter()
            .map(|l| v.gpu.read_image_f32(l.depth, 0).expect("read"))
            .collect();
        let chosen = chosen_texels(&layers[0], (w, h));
        for (k, layer) in layers.iter().enumerate() {
            let half = read(
                &v.gpu,
                dual.planned_image(&format!("half depth layer {k}")),
                "half depth",
            );
            let differ = chosen
                .iter()
                .zip(&half)
                .filter(|(&j, d)| layer[j].to_bits() != d.to_bits())
                .count();
            assert_eq!(
                differ, 0,
                "{name}: half depth layer {k} differs from the chosen texels"
            );
        }
        drop((full, dual, mesh));
    }
    v.finish();
}

/// Two screen-filling quads side by side: the left half at depth 2, the right half at depth 4.
fn step_scene() -> (Scene, Camera) {
    let near = quad_mesh(
        Vec3::new(-2.0, 0.0, -2.0),
        Vec3::new(2.0, 0.0, 0.0),
        Vec3::new(0.0, 3.0, 0.0),
    );
    let far = quad_mesh(
        Vec3::new(4.0, 0.0, -4.0),
        Vec3::new(4.0, 0.0, 0.0),
        Vec3::new(0.0, 6.0, 0.0),
    );
    let scene = Scene {
        meshes: vec![near, far],
        nodes: vec![
            Node {
                mesh: 0,
                world_from_object: DMat4::IDENTITY,
            },
            Node {
                mesh: 1,
                world_from_object: DMat4::IDENTITY,
            },
        ],
    };
    (scene, Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, persp()))
}

#[test]
fn upsample_keeps_each_side_of_a_depth_step() {
    let v = Validated::new();
    let (scene, camera) = step_scene();
    let mesh = Mesh::upload(&v.gpu, &scene.flatten());
    // Odd width: the step falls inside a 2x2 block, the case where averaging would bleed. A
    // radius that reaches from the far quad to the near quad's edge, 2 in front of it: the far
    // side is occluded along the step, the near side is not.
    let (w, h) = (63, 40);
    let desc = PipelineDesc {
        resolution: Resolution::dual(),
        ..PipelineDesc::for_mesh(w, h, AoSettings::new(AoMethod::Gtao, Preset::Medium, 3.0), 1)
    };
    let mut p = AoPipeline::new(&v.gpu, &desc).expect("pipeline");
    p.render(&mesh.frame(&camera)).expect("frame");
    let (hw, hh) = (half_size(w), half_size(h));
    let depth = v
        .gpu
        .read_image_f32(p.gbuffer().layers[0].depth, 0)
        .expect("read");
    let half_depth = read(&v.gpu, p.planned_image("half depth layer 0"), "half depth");
    let half_ao = read(&v.gpu, p.planned_image("half ao"), "half ao");
    let small = read(&v.gpu, p.planned_image("small-radius ao"), "small-radius ao");
    let out = read_ao(&v.gpu, &p);
    // Each full-resolution pixel blends its 2x2 nearest half-resolution texels (upsample.comp).
    // Across the step the depth weight is exp(-(relative gap 0.5..1) / 0.02) < 1e-10, so the
    // large-radius term of a pixel lies between the values of the texels on its own side, and
    // the output, min(large, small), accordingly: a blend across the step would leave that
    // range wherever the two sides differ.
    let (mut near_px, mut far_px, mut telling) = (0, 0, 0);
    let mut worst = 0.0f32;
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let d = depth[i].abs();
            if !d.is_finite() {
                continue;
            }
            let (hx, hy) = ((x as f32 + 0.5) * 0.5 - 0.5, (y as f32 + 0.5) * 0.5 - 0.5);
            let (h0x, h0y) = (hx.floor() as i64, hy.floor() as i64);
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            let (mut other_lo, mut other_hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for (ox, oy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let tx = (h0x + ox).clamp(0, hw as i64 - 1) as u32;
                let ty = (h0y + oy).clamp(0, hh as i64 - 1) as u32;
                let j = (ty * hw + tx) as usize;
                let value = half_ao[j];
                if (half_depth[j].abs() - d).abs() / d < 0.1 {
                    (lo, hi) = (lo.min(value), hi.max(value));
                } else {
                    (other_lo, other_hi) = (other_lo.min(value), other_hi.max(value));
                }
            }
            if d < 3.0 {
                near_px += 1;
            } else {
                far_px += 1;
            }
            if !lo.is_finite() {
                // No texel kept this pixel's surface: the closest depth decides (not checked).
                continue;
            }
            let (expect_lo, expect_hi) = (lo.min(small[i]), hi.min(small[i]));
            let off = (expect_lo - out[i]).max(out[i] - expect_hi).max(0.0);
            worst = worst.max(off);
            assert!(
                off < 1e-5,
                "pixel {x},{y} at depth {d}: {} outside its side's [{expect_lo}, {expect_hi}]",
                out[i]
            );
            // A pixel where a blend across the step would show.
            let other = [other_lo, other_hi].map(|o| o.min(small[i]));
            if other_lo.is_finite()
                && other
                    .iter()
                    .any(|o| (o - expect_lo).abs().min((o - expect_hi).abs()) > 0.05)
            {
                telling += 1;
            }
        }
    }
    println!(
        "step: {near_px} near px, {far_px} far px, {telling} px where a blend would show, worst {worst:e}"
    );
    assert!(near_px > 0 && far_px > 0, "both sides are on screen");
    assert!(
        telling >= h as usize,
        "the sides differ along the whole step: {telling} px"
    );
    drop((p, mesh));
    v.finish();
}

#[test]
fn odd_and_one_pixel_wide_sizes_give_finite_output() {
    let v = Validated::new();
    let scene = builtin("spheres").expect("scene");
    let mesh = Mesh::upload(&v.gpu, &scene.scene.flatten());
    let settings = AoSettings::new(AoMethod::SsaoNormal, Preset::Low, scene.radius);
    let mut p = AoPipeline::new(
        &v.gpu,
        &PipelineDesc {
            resolution: Resolution::Dual(DualSettings::default()),
            ..PipelineDesc::for_mesh(8, 8, settings, 4)
        },
    )
    .expect("pipeline");
    for (w, h) in [(641, 479), (1, 37), (37, 1), (1, 1), (3, 2)] {
        p.resize(w, h).expect("resize");
        p.render(&mesh.frame(&scene.camera)).expect("dual");
        let image = p.ao_image();
        assert_eq!((image.width, image.height), (w, h));
        let values = read_ao(&v.gpu, &p);
        assert!(
            values.iter().all(|k| k.is_finite() && (0.0..=1.0).contains(k)),
            "{w}x{h}"
        );
    }
    drop((p, mesh));
    v.finish();
}

/// Where the radius spans a few pixels (the tuning city's aerial view: about 1.5 px at
/// 320 x 240), the half-resolution term resolves nothing of it; the small term takes the whole
/// radius there, which brings dual resolution back to full resolution's error. Without that
/// rule dual resolution is far brighter than full.
#[test]
fn where_the_radius_spans_a_few_pixels_the_small_term_takes_it_whole() {
    let v = Validated::new();
    let (w, h) = (320, 240);
    let city = layered_ao::scene::corpus::by_name("city-s2").expect("a tuning scene");
    let camera = city.camera("aerial").expect("the aerial camera").camera;
    let flat = city.scene.flatten();
    let reference = compute_reference(
        &flat,
        &RayCaster::new(&flat),
        &camera,
        w,
        h,
        &ReferenceSettings::new(city.radius_world, 128),
    )
    .expect("reference");
    let mesh = Mesh::upload(&v.gpu, &flat);
    let settings = AoSettings::new(AoMethod::Hbao, Preset::High, city.radius_world);
    let full_desc = PipelineDesc::for_mesh(w, h, settings, 4);
    let rmse = |desc: &PipelineDesc| {
        let mut pipeline = AoPipeline::new(&v.gpu, desc).expect("pipeline");
        // Twice: the second frame peels the layers the first one counted.
        for _ in 0..2 {
            pipeline.render(&mesh.frame(&camera)).expect("frame");
        }
        let m = error_metrics(&read_ao(&v.gpu, &pipeline), &reference).expect("metrics");
        (m.rmse, m.bias)
    };
    let full = rmse(&full_desc);
    let dual = rmse(&PipelineDesc {
        resolution: Resolution::dual(),
        ..full_desc
    });
    let without = rmse(&PipelineDesc {
        resolution: Resolution::Dual(DualSettings {
            small_full_radius_below_px: 0.0,
            ..DualSettings::default()
        }),
        ..full_desc
    });
    eprintln!(
        "city-s2 aerial (RMSE, bias): full {full:.4?}, dual {dual:.4?}, dual without the rule {without:.4?} \
         (ref stderr {:.4})",
        reference.mean_stderr
    );
    // Measured (128 rays, stderr 0.004): full 0.0599, dual 0.0591, without the rule 0.0872
    // with bias +0.023 against dual's +0.014. The target's 10% for dual, and a third of the
    // rule's measured gain for its absence.
    assert!(dual.0 <= 1.1 * full.0, "dual {dual:?} vs full {full:?}");
    assert!(
        without.0 >= 1.2 * dual.0 && without.1 > dual.1,
        "without the rule {without:?} vs {dual:?}"
    );
    drop(mesh);
    v.finish();
}
