#!/usr/bin/env python3
"""Frame time as the work grows (issue 18's tables): image size, data size, threads.

Runs `nimbus bench` on the built-in scenes and paths, and on scenes that
change one component's source (written to a temporary folder: the same
extent at every size), and prints Markdown tables of the medians over the
frames of each frame's median, with the stages that grow:

    scripts/cost-growth.py --nimbus build/bin/nimbus [--only image,data,threads]

It takes about 5 minutes on 2 cores. The tables are in docs/benchmarks.md.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile


def bench(args, scene, path=None, size="640x360", runs=3, threads=0, frames=24):
    """One `nimbus bench` run: per stage, the median over frames of each frame's median (ms), and p95/max of frames."""
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "bench.json")
        cmd = [args.nimbus, "bench", scene, "--size", size, "--runs", str(runs), "--frames", str(frames),
               "--threads", str(threads), "-q", "--out", out]
        if path:
            cmd += ["--path", path]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            sys.exit(f"cost-growth.py: {' '.join(cmd)} failed: {done.stderr.strip()}")
        try:
            with open(out) as f:
                data = json.load(f)
            samples = data["samples"]
        except (OSError, ValueError, KeyError) as e:
            sys.exit(f"cost-growth.py: {' '.join(cmd)} wrote no bench run ({e}): is {args.nimbus} nimbus?")
    per_frame = {}
    for s in samples:
        per_frame.setdefault(s["frame"], []).append(s["ms"])
    keys = {k for runs_ in per_frame.values() for ms in runs_ for k in ms}
    medians = {f: {k: statistics.median(ms.get(k, 0.0) for ms in v) for k in keys} for f, v in per_frame.items()}
    frames_ms = sorted(m["frame"] for m in medians.values())
    stage = {k: statistics.median(m[k] for m in medians.values()) for k in keys}
    p95 = frames_ms[int(round(0.95 * (len(frames_ms) - 1)))]
    return stage, p95, frames_ms[-1]


def scene_file(folder, name, base, edit):
    path = os.path.join(folder, name + ".json")
    with open(path, "w") as f:
        json.dump({"format": "nimbus-scene", "version": 1, "base": base, "edits": [edit]}, f)
    return path


def image_table(args):
    print("**Image size** (the default scene's own path, 24 frames; 3 runs at 640x360, else 2):\n")
    print("| size | median | p95 | max |")
    print("|---|---|---|---|")
    for size in ("640x360", "1280x720", "1920x1080"):
        stage, p95, worst = bench(args, "builtin:default", size=size, runs=3 if size == "640x360" else 2)
        print(f"| {size} | {stage['frame']:.1f} ms | {p95:.1f} ms | {worst:.1f} ms |", flush=True)
    print()


def data_table(args, folder):
    print("**Data size** (640x360 unless stated; medians of the stages that grow, the trace's thread time):\n")
    print("| data | path | median / p95 | what grows |")
    print("|---|---|---|---|")
    for size, spacing in ((1025, 20), (2049, 10), (4097, 5)):
        scene = scene_file(folder, f"terrain-{size}", "builtin:terrain", {"entity": 2, "terrain": {"source": {
            "procedural": {"size": size, "spacing": spacing, "height": 1500, "seed": 7}}}})
        s, p95, _ = bench(args, scene, "builtin:terrain-flyover")
        print(f"| terrain {size}^2 ({spacing} m) | terrain-flyover | {s['frame']:.1f} / {p95:.1f} ms | view/terrain "
              f"{s.get('view/terrain', 0):.1f}, commit {s.get('render/surfaces/commit', 0):.1f}, trace "
              f"{s.get('render/surfaces/trace', 0):.1f} ms |", flush=True)
    for dims, cell in (((129, 17, 129), 80), ((257, 33, 257), 40), ((513, 65, 513), 20)):
        name = "x".join(map(str, dims))
        scene = scene_file(folder, f"clouds-{name}", "builtin:clouds", {"entity": 2, "cloud": {"source": {
            "procedural": {"dims": list(dims), "cellSize": cell, "seed": 3, "coverage": 0.5}}}})
        s, p95, _ = bench(args, scene, "builtin:cloud-pass")
        print(f"| clouds {name} ({cell} m) | cloud-pass | {s['frame']:.1f} / {p95:.1f} ms | view/cloudLod "
              f"{s.get('view/cloudLod', 0):.1f}, prepare {s.get('render/media/prepare', 0):.1f} ms |", flush=True)
    for label, volume in (("Shepp-Logan 128^3 float", "phantom:shepp-logan:128"), ("Colin27 181x217x181 uint8", None),
                          ("Shepp-Logan 256^3 float", "phantom:shepp-logan:256")):
        scene = "builtin:vtk-composite"
        if volume:
            scene = scene_file(folder, volume.replace(":", "-"), scene, {"entity": 0, "volumeActor": {
                "volume": volume, "transferFunction": {"preset": "mri-head"}}})
        s, p95, _ = bench(args, scene, "builtin:vtk-orbit", size="512x512", runs=2, frames=22)
        dvr = s.get("render/media/volumeDvr", 0)
        print(f"| volume {label} | vtk-orbit, 512x512 | {s['frame']:.1f} / {p95:.1f} ms | the volume's thread time "
              f"{dvr:.1f} ms |", flush=True)
    print()


def thread_table(args):
    print("**Threads** (frame medians):\n")
    print("| path | 1 thread | 2 threads | speed-up |")
    print("|---|---|---|---|")
    cases = (("default, 640x360", "builtin:default", None, "640x360", 24),
             ("fog-descent, 640x360", "builtin:terrain", "builtin:fog-descent", "640x360", 24),
             ("cloud-pass, 640x360", "builtin:clouds", "builtin:cloud-pass", "640x360", 24),
             ("vtk-composite, 512x512", "builtin:vtk-composite", "builtin:vtk-orbit", "512x512", 22))
    for label, scene, path, size, frames in cases:
        one = bench(args, scene, path, size=size, runs=2, threads=1, frames=frames)[0]["frame"]
        two = bench(args, scene, path, size=size, runs=2, threads=2, frames=frames)[0]["frame"]
        print(f"| {label} | {one:.1f} ms | {two:.1f} ms | {one / two:.2f}x |", flush=True)
    print()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nimbus", default="build/bin/nimbus", help="the nimbus binary (build/bin/nimbus)")
    parser.add_argument("--only", default="image,data,threads", help="which tables, comma-separated (all three)")
    args = parser.parse_args()
    if not (os.path.isfile(args.nimbus) and os.access(args.nimbus, os.X_OK)):
        sys.exit(f"cost-growth.py: {args.nimbus}: not an executable nimbus binary (build it first: scripts/setup.sh)")
    tables = set(args.only.split(","))
    unknown = tables - {"image", "data", "threads"}
    if unknown:
        sys.exit(f"cost-growth.py: unknown table(s) {', '.join(sorted(unknown))} (image, data, threads)")
    with tempfile.TemporaryDirectory() as folder:
        if "image" in tables:
            image_table(args)
        if "data" in tables:
            data_table(args, folder)
        if "threads" in tables:
            thread_table(args)


if __name__ == "__main__":
    main()
