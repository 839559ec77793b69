"""Synthetic world throughput: rays/s of the Embree scene, frames/s of full sensor simulation.

The reference is trimesh's own ray interface (`trimesh.ray.ray_pyembree.RayMeshIntersector`) on the
same mesh and rays, which is what one would write first; ours calls embreex directly.
Also prints the world's consistency checks (colour error of projected LiDAR points, revisit overlap)
and the generation time of the presets.

    python benchmarks/synth_throughput.py [--presets tiny,small]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
from harness import print_table, save


def ray_throughput(n_rays: int = 2_000_000) -> dict:
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    from einet.synth.mesh import RayScene, parked_cars
    from einet.synth.plan import location_city, rng_for
    from einet.synth.presets import get_preset

    city = location_city(get_preset("small"), 0, 0)
    scene = RayScene.of_city(city, parked_cars(city, rng_for(0, 9)))
    rng = np.random.default_rng(0)
    origin = np.array([city.street_x[1] + 3.0, city.street_y[1] + 40.0, 1.8])
    dirs = rng.normal(size=(n_rays, 3))
    dirs[:, 2] = np.abs(dirs[:, 2]) * 0.3 - 0.1
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    t = time.perf_counter()
    hits = scene.cast(origin, dirs)
    ours = time.perf_counter() - t
    faces = np.arange(len(scene.triangles) * 3).reshape(-1, 3)
    mesh = trimesh.Trimesh(vertices=scene.triangles.reshape(-1, 3), faces=faces, process=False)
    ref = RayMeshIntersector(mesh)
    origins = np.broadcast_to(origin, dirs.shape)
    t = time.perf_counter()
    tri, _, _ = ref.intersects_id(origins, dirs, multiple_hits=False, return_locations=True)
    reference = time.perf_counter() - t
    return {"rays": n_rays, "triangles": len(scene.triangles), "hit_fraction": float(hits.hit.mean()),
            "ours_rays_per_s": n_rays / ours, "trimesh_rays_per_s": n_rays / reference,
            "same_hits": bool(len(tri) == int(hits.hit.sum()))}


def generation(preset: str, workers: int) -> dict:
    from einet.synth import generate
    from einet.synth.checks import colour_errors, revisit_overlap

    with tempfile.TemporaryDirectory() as root:
        t = time.perf_counter()
        manifest = generate(root, preset, seed=0, workers=workers, progress=False)
        seconds = time.perf_counter() - t
        result = {"preset": preset, "workers": workers, "keyframes": manifest["keyframes"], "seconds": seconds,
                  "frames_per_s": manifest["keyframes"] / seconds, "rays_per_s": manifest["rays"] / seconds}
        result["colour"] = colour_errors(root, frames=4)
        result["revisits"] = revisit_overlap(root, pairs=8)
    return result


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--presets", default="tiny", help="comma-separated presets to generate (default: tiny)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    rays = ray_throughput()
    ratio = rays["ours_rays_per_s"] / rays["trimesh_rays_per_s"]
    print_table("Ray casting (one core, small-preset city)", ["implementation", "rays/s", "ratio"], [
        ["einet RayScene (embreex)", f"{rays['ours_rays_per_s'] / 1e6:.2f} M", f"{ratio:.2f}x"],
        ["trimesh RayMeshIntersector", f"{rays['trimesh_rays_per_s'] / 1e6:.2f} M", "1.00x"]])
    runs = [generation(p, args.workers) for p in args.presets.split(",")]
    print_table(f"World generation ({args.workers} workers; rays = LiDAR + camera rays incl. shading and JPEG)",
                ["preset", "keyframes", "seconds", "frames/s", "M rays/s", "colour err (shuffled)", "revisit overlap"],
                [[r["preset"], r["keyframes"], f"{r['seconds']:.1f}", f"{r['frames_per_s']:.1f}",
                  f"{r['rays_per_s'] / 1e6:.2f}",
                  f"{r['colour']['median_error']:.1f} ({r['colour']['median_error_shuffled']:.1f})",
                  f"{r['revisits']['median_overlap']:.2f}"] for r in runs])
    path = save("synth_throughput", {"rays": rays, "generation": runs})
    print(f"\nwritten {path}")
    return {"rays": rays, "generation": runs}


if __name__ == "__main__":
    main()
