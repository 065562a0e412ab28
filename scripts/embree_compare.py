#!/usr/bin/env python3
"""Times Embree's occlusion rays on the triangles and rays that `examples/raybench.rs --export DIR`
wrote, checks that Embree finds the same occluded rays, and prints the rate against ours.

    python3 -m venv VENV && VENV/bin/pip install embreex numpy
    VENV/bin/python scripts/embree_compare.py DIR [--repeat K]

embreex's `run(query="OCCLUDED")` casts one `rtcOccluded1` call per ray on one thread, so its
rate is compared with raybench's single-thread replay of the same list (per core). Both sides
count the calling thread's CPU time (the machines are shared, and wall time would count the
time other processes held the core), best of K runs; wall times are printed too. Embree
counts hits for tnear <= t <= tfar with tnear = 0, ours 0 < t <= tfar; the reference's ray
origins are pushed off their surface, so a hit at exactly t = 0 does not occur, and any ray
on which the two disagree is listed rather than hidden.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path)
    parser.add_argument("--repeat", type=int, default=3, help="timed runs; the best counts")
    args = parser.parse_args()

    ours = json.loads((args.dir / "raybench.json").read_text())
    tris = np.fromfile(args.dir / "triangles.f32", dtype="<f4").reshape(-1, 3, 3)
    rays = np.fromfile(args.dir / "rays.f32", dtype="<f4").reshape(-1, 7)
    our_hits = np.fromfile(args.dir / "occluded.u8", dtype=np.uint8).astype(bool)
    origins = np.ascontiguousarray(rays[:, 0:3])
    dirs = np.ascontiguousarray(rays[:, 3:6])
    t_max = np.ascontiguousarray(rays[:, 6])

    start = time.perf_counter()
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, tris)
    # The first query commits the scene (builds Embree's BVH): keep that out of the ray time.
    scene.run(origins[:1], dirs[:1], dists=t_max[:1], query="OCCLUDED")
    build_s = time.perf_counter() - start

    best_s, best_wall_s = float("inf"), float("inf")
    for _ in range(max(1, args.repeat)):
        start, start_cpu = time.perf_counter(), time.thread_time()
        # 0 for an occluded ray, -1 for a free one.
        result = scene.run(origins, dirs, dists=t_max, query="OCCLUDED")
        best_s = min(best_s, time.thread_time() - start_cpu)
        best_wall_s = min(best_wall_s, time.perf_counter() - start)
    embree_hits = np.asarray(result) == 0

    n = len(rays)
    embree_rate = n / best_s
    our_rate = ours["single_thread_rays_per_cpu_second"]
    differ = np.flatnonzero(embree_hits != our_hits)
    print(f"{ours['scene']}: {len(tris)} triangles, {n} rays, Embree commit {1e3 * build_s:.1f} ms")
    print(f"Embree (embreex, rtcOccluded1 per ray, 1 thread): {best_s:.3f} s CPU = {embree_rate / 1e6:.2f} M rays/s "
          f"(wall {best_wall_s:.3f} s), {int(embree_hits.sum())} occluded (best of {args.repeat})")
    print(f"layered-ao (raybench, 1 thread): {n / our_rate:.3f} s CPU = {our_rate / 1e6:.2f} M rays/s "
          f"(wall {n / ours['single_thread_rays_per_second']:.3f} s), {int(our_hits.sum())} occluded")
    print(f"ratio layered-ao / Embree per core: {our_rate / embree_rate:.2f}")
    print(f"rays where the two disagree: {len(differ)}")
    for i in differ[:10]:
        print(f"  ray {i}: {rays[i].tolist()} ours {bool(our_hits[i])} Embree {bool(embree_hits[i])}")


if __name__ == "__main__":
    main()
