//! Throughput (release only):
//!   cargo test --release --test directional_reference -- --ignored --nocapture

use super::*;

/// The directional reference against the k_A reference on the same rays: `cornell` at its
/// own radius and at a radius of most of the room (most rays occluded, so most also ask for
/// their nearest hit), and two tuning scenes of the corpus. Interleaved, best of three: the
/// machines are shared.
#[test]
#[ignore = "throughput measurement; run in release with --ignored --nocapture"]
fn throughput_against_k_a() {
    let cornell = builtin("cornell").expect("built-in");
    let mut cases = vec![
        ("cornell", cornell.scene.flatten(), cornell.camera, cornell.radius),
        ("cornell, R = 3", cornell.scene.flatten(), cornell.camera, 3.0),
    ];
    for name in ["corridor-narrow-s2", "thin-foliage-s4"] {
        let scene = layered_ao::scene::corpus::by_name(name).expect("a corpus scene");
        cases.push((
            name,
            scene.scene.flatten(),
            scene.cameras[0].camera,
            scene.radius_world,
        ));
    }
    let (w, h, rays) = (128, 128, 256);
    for (name, mesh, camera, radius) in cases {
        let caster = RayCaster::new(&mesh);
        let s = settings(radius, rays);
        // Best of three of wall-clock and of CPU time (robust to other jobs on the machine).
        let (mut ao_s, mut dir_s) = ([f64::INFINITY; 2], [f64::INFINITY; 2]);
        let mut last = None;
        let timed = |best: &mut [f64; 2], wall: f64, cpu_before: Option<f64>| {
            best[0] = best[0].min(wall);
            if let (Some(before), Some(after)) = (cpu_before, process_cpu_seconds()) {
                best[1] = best[1].min(after - before);
            }
        };
        for _ in 0..3 {
            let cpu = process_cpu_seconds();
            let ao = compute_reference(&mesh, &caster, &camera, w, h, &s.ao_settings()).unwrap();
            timed(&mut ao_s, ao.seconds, cpu);
            let cpu = process_cpu_seconds();
            let d = compute_directional_reference(&mesh, &caster, &camera, w, h, &s).unwrap();
            timed(&mut dir_s, d.ao.seconds, cpu);
            last = Some(d);
        }
        let d = last.expect("three runs");
        let occluded = 1.0
            - d.ao
                .ao
                .iter()
                .zip(&d.ao.sky)
                .filter(|(_, &s)| !s)
                .map(|(&k, _)| k as f64)
                .sum::<f64>()
                / d.ao.sky.iter().filter(|&&s| !s).count().max(1) as f64;
        let m = |seconds: f64| d.ao.rays_cast as f64 / seconds / 1e6;
        println!(
            "{name}, {w}x{h} x {rays} rays, {:.0}% of them occluded: wall clock on {} threads k_A {:.2} M rays/s, \
             directional {:.2} M rays/s ({:.2}x the time); per CPU second k_A {:.2} M rays, directional \
             {:.2} M rays ({:.2}x)",
            100.0 * occluded,
            rayon::current_num_threads(),
            m(ao_s[0]),
            m(dir_s[0]),
            dir_s[0] / ao_s[0],
            m(ao_s[1]),
            m(dir_s[1]),
            dir_s[1] / ao_s[1],
        );
    }
}

/// CPU time of every thread of this process so far, seconds (Linux: the run time each task's
/// `schedstat` reports, in nanoseconds); `None` where that cannot be read.
fn process_cpu_seconds() -> Option<f64> {
    let mut nanos = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        nanos += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(nanos as f64 * 1e-9)
}
