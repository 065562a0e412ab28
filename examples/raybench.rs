//! Occlusion-ray throughput of the CPU ray caster on the reference's own rays, and an export of
//! the same triangles and rays so that another ray tracer can be timed on identical work
//! (`scripts/embree_compare.py` does that for Embree).
//!
//! ```text
//! cargo run --release --example raybench -- [--scene NAME] [--width W] [--height H]
//!     [--rays N] [--row-step S] [--repeat K] [--no-reference] [--export DIR]
//! ```
//!
//! Defaults: `cornell`, 256 x 256, 1024 rays per pixel (the rays of `render --scene cornell
//! --width 256 --height 256 --reference 1024`), every row, best of 3. It prints the time of the
//! whole reference (primary rays, direction generation and AO rays on all cores; left out with
//! `--no-reference`), then the AO rays of every S-th row alone, replayed from a list: on one
//! thread and on all threads. With `--export DIR` it writes
//! `triangles.f32` (9 little-endian f32 per triangle: three corners), `rays.f32` (7 f32 per
//! ray: origin, direction, t_max; hits count for 0 < t <= t_max), `occluded.u8` (this caster's
//! answer per ray, 0 or 1) and `raybench.json` (the numbers printed).
//!
//! Needs the `reference` feature (on by default).

#[path = "common/mod.rs"]
mod common;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let options = match bench::Options::try_parse() {
        Ok(o) => o,
        Err(e) => return common::usage_exit(e),
    };
    match bench::run(&options) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("raybench: {e}");
            ExitCode::FAILURE
        }
    }
}

mod bench {
    use crate::common::files::write_json;
    use crate::common::values;
    use layered_ao::raycast::RayCaster;
    use layered_ao::reference::{compute_reference, pixel_ao_rays, ReferenceSettings};
    use layered_ao::scene::builtin::builtin;
    use rayon::prelude::*;
    use std::path::PathBuf;
    use std::time::Instant;

    type Error = Box<dyn std::error::Error>;

    /// Occlusion-ray throughput of the CPU ray caster on the reference's own rays.
    #[derive(Debug, clap::Parser)]
    #[command(name = "raybench", version)]
    pub struct Options {
        /// Built-in scene
        #[arg(long, default_value = "cornell", value_parser = values::builtin_scene)]
        scene: String,
        /// Image width in pixels (256 x 256 x 1024 rays: `render --reference 1024` at that size)
        #[arg(long = "width", value_name = "W", default_value_t = 256, value_parser = values::side_px)]
        width_px: u32,
        /// Image height in pixels
        #[arg(long = "height", value_name = "H", default_value_t = 256, value_parser = values::side_px)]
        height_px: u32,
        /// AO rays per pixel
        #[arg(long = "rays", value_name = "N", default_value_t = 1024, value_parser = values::count)]
        rays_per_pixel: u32,
        /// Replay the AO rays of every S-th row only
        #[arg(long, value_name = "S", default_value_t = 1, value_parser = values::count)]
        row_step: u32,
        /// Timed runs; the best is reported (the machine is shared)
        #[arg(long, value_name = "K", default_value_t = 3, value_parser = values::count)]
        repeat: u32,
        /// Leave out the whole reference's time
        #[arg(long)]
        no_reference: bool,
        /// Also write the triangles, rays and answers for another ray tracer
        #[arg(long, value_name = "DIR", value_parser = values::path)]
        export: Option<PathBuf>,
    }

    /// raybench.json: the numbers printed, for `scripts/embree_compare.py`.
    #[derive(serde::Serialize)]
    struct Summary<'a> {
        scene: &'a str,
        width: u32,
        height: u32,
        rays_per_pixel: u32,
        row_step: u32,
        triangles: usize,
        rays: usize,
        occluded: usize,
        threads: usize,
        single_thread_rays_per_cpu_second: f64,
        single_thread_rays_per_second: f64,
        all_threads_rays_per_second: f64,
        near_field_rays_per_cpu_second: f64,
        /// `null` with `--no-reference`.
        reference_seconds: Option<f64>,
    }

    /// One AO ray: origin, direction, t_max.
    type Ray = [f32; 7];

    /// On-CPU time of the calling thread in seconds (Linux: the first field of
    /// `/proc/thread-self/schedstat`, nanoseconds), `None` where unavailable. The machines are
    /// shared: wall time counts the time other processes held the core, CPU time does not.
    fn thread_cpu_s() -> Option<f64> {
        let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
        let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
        Some(ns as f64 * 1e-9)
    }

    /// Best times of `repeat` timed runs of `f` after one untimed warm-up run: (wall seconds,
    /// this thread's CPU seconds, or wall where unavailable), and the last run's result.
    fn best_of<T>(repeat: u32, mut f: impl FnMut() -> T) -> (f64, f64, T) {
        let mut result = f();
        let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..repeat {
            let (start, start_cpu) = (Instant::now(), thread_cpu_s());
            result = f();
            let w = start.elapsed().as_secs_f64();
            wall = wall.min(w);
            cpu = cpu.min(match (start_cpu, thread_cpu_s()) {
                (Some(a), Some(b)) => b - a,
                _ => w,
            });
        }
        (wall, cpu, result)
    }

    fn occluded(caster: &RayCaster, r: &Ray) -> bool {
        use glam::Vec3;
        caster.occluded(
            Vec3::new(r[0], r[1], r[2]),
            Vec3::new(r[3], r[4], r[5]),
            0.0,
            r[6],
        )
    }

    pub fn run(o: &Options) -> Result<(), Error> {
        let scene = builtin(&o.scene).ok_or_else(|| format!("no built-in scene {:?}", o.scene))?;
        let flat = scene.scene.flatten();
        let (w, h) = (o.width_px, o.height_px);
        let settings = ReferenceSettings::new(scene.radius, o.rays_per_pixel);
        let threads = rayon::current_num_threads();

        let start = Instant::now();
        let caster = RayCaster::new(&flat);
        let build_s = start.elapsed().as_secs_f64();
        println!(
            "{}: {} triangles ({} in the BVH), BVH build {:.1} ms, radius {}",
            o.scene,
            flat.triangle_count(),
            caster.triangle_count(),
            1e3 * build_s,
            scene.radius
        );

        let mut reference_s = None;
        if !o.no_reference {
            let image = compute_reference(&flat, &caster, &scene.camera, w, h, &settings)?;
            reference_s = Some(image.seconds);
            println!(
                "reference {w}x{h} x {} rays: {:.2} s on {threads} threads, {:.2} M rays/s (primary rays \
                 and direction generation included)",
                o.rays_per_pixel,
                image.seconds,
                image.rays_per_second / 1e6
            );
        }

        let rows: Result<Vec<Vec<Ray>>, _> = (0..h)
            .into_par_iter()
            .filter(|y| y % o.row_step == 0)
            .map(|y| {
                let mut row = Vec::new();
                for x in 0..w {
                    if let Some((s, dirs)) = pixel_ao_rays(&caster, &scene.camera, (x, y), (w, h), &settings)?
                    {
                        let p = s.origin;
                        row.extend(
                            dirs.iter()
                                .map(|d| [p.x, p.y, p.z, d.x, d.y, d.z, settings.radius]),
                        );
                    }
                }
                Ok::<_, layered_ao::reference::ReferenceError>(row)
            })
            .collect();
        let rays: Vec<Ray> = rows?.concat();

        let (single_s, single_cpu_s, hits) = best_of(o.repeat, || {
            rays.iter()
                .map(|r| occluded(&caster, r) as u8)
                .collect::<Vec<u8>>()
        });
        let (parallel_s, _, parallel_hits) = best_of(o.repeat, || {
            rays.par_iter()
                .map(|r| occluded(&caster, r) as u8)
                .collect::<Vec<u8>>()
        });
        // The same list as streams: each pixel's rays share an origin and a length, so one
        // near field per run of equal origins serves them (what the reference itself does).
        let (_, field_cpu_s, field_hits) = best_of(o.repeat, || {
            let mut out = Vec::with_capacity(rays.len());
            for run in rays.chunk_by(|a, b| a[..3] == b[..3] && a[6] == b[6]) {
                let field = caster.near_field(glam::Vec3::new(run[0][0], run[0][1], run[0][2]), run[0][6]);
                out.extend(
                    run.iter()
                        .map(|r| field.occluded(glam::Vec3::new(r[3], r[4], r[5]), 0.0, r[6]) as u8),
                );
            }
            out
        });
        if hits != parallel_hits || hits != field_hits {
            return Err("the parallel or near-field replay disagrees with the serial one".into());
        }
        let count = hits.iter().filter(|&&h| h == 1).count();
        let n = rays.len() as f64;
        println!(
            "AO rays replayed: {} rays, {count} occluded; 1 thread {:.3} s CPU = {:.2} M rays/s (wall {:.3} s); \
             {threads} threads {:.3} s wall = {:.2} M rays/s; 1 thread with per-pixel near fields {:.3} s CPU = \
             {:.2} M rays/s (best of {})",
            rays.len(),
            single_cpu_s,
            n / single_cpu_s / 1e6,
            single_s,
            parallel_s,
            n / parallel_s / 1e6,
            field_cpu_s,
            n / field_cpu_s / 1e6,
            o.repeat
        );

        if let Some(dir) = &o.export {
            std::fs::create_dir_all(dir)?;
            let f32s = |v: &mut dyn Iterator<Item = f32>| v.flat_map(f32::to_le_bytes).collect::<Vec<u8>>();
            let tris = (0..flat.triangle_count())
                .flat_map(|t| flat.triangle(t))
                .flat_map(|p| p.to_array());
            std::fs::write(dir.join("triangles.f32"), f32s(&mut tris.into_iter()))?;
            std::fs::write(dir.join("rays.f32"), f32s(&mut rays.iter().flatten().copied()))?;
            std::fs::write(dir.join("occluded.u8"), &hits)?;
            let summary = Summary {
                scene: &o.scene,
                width: w,
                height: h,
                rays_per_pixel: o.rays_per_pixel,
                row_step: o.row_step,
                triangles: flat.triangle_count(),
                rays: rays.len(),
                occluded: count,
                threads,
                single_thread_rays_per_cpu_second: n / single_cpu_s,
                single_thread_rays_per_second: n / single_s,
                all_threads_rays_per_second: n / parallel_s,
                near_field_rays_per_cpu_second: n / field_cpu_s,
                reference_seconds: reference_s,
            };
            write_json(&dir.join("raybench.json"), &summary)?;
            println!("exported to {}", dir.display());
        }
        Ok(())
    }
}
