#!/usr/bin/env python3
"""The paper's detector written with Open3D, timed per frame beside `startrack track` on the same frames.

Usage (two commands; needs `pip install open3d numpy`):

    startrack simulate --sensor d435i --trajectory straight --duration-s 2 --resolution 640x480 --out /tmp/cam
    python3 scripts/bench_open3d.py /tmp/cam --sensor d435i [--startrack target/release/startrack]

The Open3D pipeline is the paper's Algorithm 1 with the preset's parameters (`startrack config --sensor S`):
on the first frame the ground plane (points within init_band_m of the initial plane, voxel_down_sample(voxel_m),
segment_plane(inlier_m, sample_size, max_iterations)); per frame: crop to the area, drop points within remove_m
of the plane and above the preset's height cap, cluster_dbscan(eps_m, min_points), an oriented box per cluster and the feature cost. Frames are read
before timing; each frame's time is the per-frame work only. startrack's time is the `detect` median of its
summary.json (`track --threads 1`, one thread, reading excluded the same way). Both medians and their ratio are
printed.
"""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time
import tomllib

import numpy as np

try:
    import open3d as o3d
except ImportError:
    sys.exit("bench_open3d.py needs Open3D: pip install open3d")


# The presets' height cap for the shipped TurtleBot 4 (docs/presets.md, "height cap"): startrack drops the
# points above it before DBSCAN, and so does this pipeline.
CAP_M = {"d435i": 0.420, "cube1": 0.394}


def frames_of(run_dir):
    frames = pathlib.Path(run_dir) / "frames"
    if not frames.is_dir():
        frames = pathlib.Path(run_dir)
    return sorted(frames.glob("*.pcd"))


def fit_ground(points, g):
    """The ground plane of the first frame, as the paper fits it: band, voxel grid, RANSAC."""
    a, b, c, d = g["initial_plane"]
    n = np.array([a, b, c])
    dist = np.abs(points @ n + d) / np.linalg.norm(n)
    band = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[dist <= g["init_band_m"]]))
    down = band.voxel_down_sample(g["voxel_m"])
    o3d.utility.random.seed(g["seed"])
    plane, _ = down.segment_plane(g["inlier_m"], g["sample_size"], g["max_iterations"])
    plane = np.array(plane) / np.linalg.norm(plane[:3])
    # The normal towards the sensor (the origin), so that heights above the floor are positive.
    return plane if plane[3] > 0 else -plane


def features(edges):
    l1, l2, l3 = edges
    return np.array([l1, l2, l3, np.var(edges), l1 * l2, l1 * l3, l2 * l3])


def detect(pcd, plane, config, prior, max_height_m):
    area = o3d.geometry.AxisAlignedBoundingBox(config["area"]["min_m"], config["area"]["max_m"])
    cropped = pcd.crop(area)
    pts = np.asarray(cropped.points)
    h = pts @ plane[:3] + plane[3]
    keep = (np.abs(h) > config["ground"]["remove_m"]) & (h <= max_height_m)
    kept = cropped.select_by_index(np.nonzero(keep)[0])
    labels = np.asarray(kept.cluster_dbscan(config["cluster"]["eps_m"], config["cluster"]["min_points"]))
    best = None
    weights = np.array(config["target"]["weights"])
    for k in range(labels.max() + 1 if labels.size else 0):
        idx = np.nonzero(labels == k)[0]
        if idx.size < 4:
            continue
        box = kept.select_by_index(idx).get_oriented_bounding_box()
        cost = float(weights @ np.abs(features(np.sort(box.extent)[::-1]) - prior))
        if best is None or cost < best:
            best = cost
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", help="a directory written by `startrack simulate` (or one of .pcd frames)")
    ap.add_argument("--sensor", default="d435i")
    ap.add_argument("--startrack", default="startrack", help="the startrack binary")
    ap.add_argument("--max-height", type=float, help="the height cap, m (default: the preset's, see CAP_M)")
    ap.add_argument("--prior-box", type=float, nargs=3, default=[0.35, 0.34, 0.34], metavar=("L1", "L2", "L3"))
    args = ap.parse_args()
    paths = frames_of(args.run)
    if not paths:
        sys.exit(f"no .pcd frames in {args.run}")
    config = tomllib.loads(
        subprocess.run([args.startrack, "config", "--sensor", args.sensor], check=True, capture_output=True, text=True).stdout
    )
    clouds = [o3d.io.read_point_cloud(str(p)) for p in paths]
    plane = fit_ground(np.asarray(clouds[0].points), config["ground"])
    # A robot-sized prior box (about the TurtleBot 4's): the cost is a few flops per cluster, so its exact
    # values do not change the timing.
    prior = features(np.array(args.prior_box))
    times = []
    for pcd in clouds:
        start = time.perf_counter()
        detect(pcd, plane, config, prior, args.max_height or CAP_M[args.sensor])
        times.append((time.perf_counter() - start) * 1e3)
    open3d_ms = float(np.median(times))
    with tempfile.TemporaryDirectory() as out:
        subprocess.run(
            [args.startrack, "track", args.run, "--sensor", args.sensor, "--out", out, "--threads", "1"],
            check=True,
            capture_output=True,
        )
        ours_ms = json.loads((pathlib.Path(out) / "summary.json").read_text())["latency_ms"]["detect"]["median"]
    n = int(np.median([len(c.points) for c in clouds]))
    print(f"{len(clouds)} frames, median {n} points; Open3D {o3d.__version__} {open3d_ms:.1f} ms per frame, "
          f"startrack {ours_ms:.2f} ms per frame: {open3d_ms / ours_ms:.0f}x")


if __name__ == "__main__":
    main()
