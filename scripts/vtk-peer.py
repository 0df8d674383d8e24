#!/usr/bin/python3
"""The peer's workload of docs/benchmarks.md: VTK's CPU volume renderer
(vtkFixedPointVolumeRayCastMapper, Debian's python3-vtk9) on Colin27.

The same work as nimbus's built-in scenes vtk-composite, vtk-shaded and
vtk-mip with the path builtin:vtk-orbit:
  - ch2.nii.gz of mricron-data (181 x 217 x 181, 1 mm);
  - 512x512, perspective, 30 degree vertical field of view, the camera
    500 mm from the volume's centre, orbiting 2 degrees per frame in the
    axial plane;
  - sample distance 0.5 voxel;
  - opacity points (0, 0), (76.2, 0), (177.8, 0.6), (254, 0.6) per voxel
    (unit distance 1 mm), a grey colour ramp from 0 to 254, black background;
  - early ray termination where VTK's mapper has it, fixed: once the
    remaining opacity, 15-bit fixed point (0x7fff for 1), is below 0xff,
    a transmittance of 255/32767 (the nimbus scenes set theirs to it).

Prints one JSON line per mode: the median, p95 and every frame's wall time
of renderWindow.Render() (the ray cast, on all threads, plus showing the
image), after one untimed frame.

  xvfb-run -a /usr/bin/python3 scripts/vtk-peer.py [--frames 22] [--threads 2] [--modes composite,shaded,mip]

With --nimbus (a nimbus binary) it also measures the ratio: per round, VTK's
frames, then `nimbus bench builtin:vtk-<mode> --path builtin:vtk-orbit`
on the same frames (after its own warm-up orbit), then VTK's again (after
one untimed frame, as the first time); the ratio is VTK's mean of the two
medians over nimbus's median. The machine's speed may drift between rounds,
hardly within one. One JSON line per round and one per mode with the
median ratio over the rounds:

  xvfb-run -a /usr/bin/python3 scripts/vtk-peer.py --nimbus build/bin/nimbus --rounds 5 --modes composite

Needs python3-vtk9 and xvfb (not installed by setup.sh: only this
comparison uses them).
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

try:
    import vtk
except ImportError:
    sys.exit(f"vtk-peer.py: this Python ({sys.executable}) cannot import vtk: run it with /usr/bin/python3 "
             "after apt-get install python3-vtk9")

CH2 = "/usr/share/mricron/templates/ch2.nii.gz"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=22, help="timed frames, 2 degrees apart (default 22)")
    ap.add_argument("--threads", type=int, default=2, help="VTK's ray-cast threads (default 2)")
    ap.add_argument("--size", type=int, default=512, help="image side in pixels (default 512)")
    ap.add_argument("--modes", default="composite,shaded,mip", help="comma-separated: composite, shaded, mip")
    ap.add_argument("--png", default="", help="write each mode's first frame to PNG<mode>.png")
    ap.add_argument("--nimbus", default="", help="a nimbus binary: time it between VTK's runs and print the ratios")
    ap.add_argument("--rounds", type=int, default=3, help="with --nimbus: VTK, nimbus, VTK rounds per mode (default 3)")
    args = ap.parse_args()
    modes = args.modes.split(",")
    for mode in modes:
        if mode not in ("composite", "shaded", "mip"):
            ap.error(f"unknown mode '{mode}' (composite, shaded, mip)")
    if args.frames < 1 or args.threads < 1 or args.size < 16 or args.rounds < 1:
        ap.error("--frames, --threads and --rounds must be at least 1, --size at least 16")
    if args.nimbus and not os.access(args.nimbus, os.X_OK):
        ap.error(f"--nimbus {args.nimbus}: not an executable")

    if not os.path.exists(CH2):
        sys.exit(f"vtk-peer.py: {CH2} is missing (apt-get install mricron-data)")

    vtk.vtkMultiThreader.SetGlobalDefaultNumberOfThreads(args.threads)
    reader = vtk.vtkNIFTIImageReader()
    reader.SetFileName(CH2)
    reader.Update()
    image = reader.GetOutput()
    lo, hi = image.GetScalarRange()
    bounds = image.GetBounds()
    centre = [(bounds[0] + bounds[1]) / 2, (bounds[2] + bounds[3]) / 2, (bounds[4] + bounds[5]) / 2]

    for mode in modes:
        opacity = vtk.vtkPiecewiseFunction()
        for x, y in ((0, 0), (76.2, 0), (177.8, 0.6), (254, 0.6)):
            opacity.AddPoint(x, y)
        colour = vtk.vtkColorTransferFunction()
        colour.AddRGBPoint(0, 0, 0, 0)
        colour.AddRGBPoint(254, 1, 1, 1)
        prop = vtk.vtkVolumeProperty()
        prop.SetScalarOpacity(opacity)
        prop.SetColor(colour)
        prop.SetScalarOpacityUnitDistance(1.0)
        prop.SetInterpolationTypeToLinear()
        if mode == "shaded":
            prop.ShadeOn()
        mapper = vtk.vtkFixedPointVolumeRayCastMapper()
        mapper.SetInputData(image)
        mapper.SetNumberOfThreads(args.threads)
        mapper.SetSampleDistance(0.5)
        mapper.SetAutoAdjustSampleDistances(False)
        mapper.SetLockSampleDistanceToInputSpacing(False)
        mapper.SetInteractiveSampleDistance(0.5)
        if mode == "mip":
            mapper.SetBlendModeToMaximumIntensity()
        else:
            mapper.SetBlendModeToComposite()
        volume = vtk.vtkVolume()
        volume.SetMapper(mapper)
        volume.SetProperty(prop)

        ren = vtk.vtkRenderer()
        ren.SetBackground(0, 0, 0)
        ren.AddVolume(volume)
        win = vtk.vtkRenderWindow()
        win.SetOffScreenRendering(1)
        win.SetSize(args.size, args.size)
        win.AddRenderer(ren)
        cam = ren.GetActiveCamera()
        cam.SetViewAngle(30.0)
        cam.SetFocalPoint(*centre)
        cam.SetViewUp(0, 0, 1)  # RAS: superior up; the orbit is in the axial plane
        ren.ResetCameraClippingRange()

        def place(degrees):
            a = math.radians(degrees)
            cam.SetPosition(centre[0] + 500.0 * math.sin(a), centre[1] - 500.0 * math.cos(a), centre[2])
            ren.ResetCameraClippingRange()

        place(0.0)
        win.Render()  # untimed: gradients, encodings, the first image
        if args.png:
            grab = vtk.vtkWindowToImageFilter()
            grab.SetInput(win)
            grab.Update()
            writer = vtk.vtkPNGWriter()
            writer.SetFileName(f"{args.png}{mode}.png")
            writer.SetInputConnection(grab.GetOutputPort())
            writer.Write()
        def orbit(warm=False):
            if warm:  # one untimed frame first, as above: nimbus's run may have taken VTK's data out of the caches
                place(0.0)
                win.Render()
            times = []
            for i in range(args.frames):
                place(2.0 * i)
                t = time.perf_counter()
                win.Render()
                times.append(1000.0 * (time.perf_counter() - t))
            return times

        times = orbit()
        s = sorted(times)
        p95 = s[min(len(s) - 1, int(math.ceil(0.95 * len(s))) - 1)]
        print(json.dumps({"mode": mode, "frames": len(times), "threads": args.threads, "size": args.size,
                          "median_ms": round(statistics.median(times), 1), "p95_ms": round(p95, 1),
                          "range": [lo, hi], "frames_ms": [round(x, 1) for x in times]}), flush=True)
        if args.nimbus:
            ratios = []
            before = statistics.median(times)
            for r in range(args.rounds):
                ours = nimbus_median(args, mode)
                after = statistics.median(orbit(warm=True))
                ratios.append((before + after) / 2 / ours)
                print(json.dumps({"mode": mode, "round": r + 1, "vtk_ms": [round(before, 1), round(after, 1)],
                                  "nimbus_ms": round(ours, 1), "ratio": round(ratios[-1], 2)}), flush=True)
                before = after
            print(json.dumps({"mode": mode, "rounds": args.rounds, "ratios": [round(x, 2) for x in ratios],
                              "median_ratio": round(statistics.median(ratios), 2)}), flush=True)
        win.Finalize()


def nimbus_median(args, mode):
    """nimbus's median frame (ms) on the peer's scene and orbit, the same frames and size."""
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "bench.json")
        cmd = [args.nimbus, "bench", f"builtin:vtk-{mode}", "--path", "builtin:vtk-orbit", "--frames", str(args.frames),
               "--size", f"{args.size}x{args.size}", "--runs", "1", "--threads", str(args.threads), "-q", "--out", out]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            sys.exit(f"vtk-peer.py: {' '.join(cmd)} failed: {done.stderr.strip()}")
        with open(out) as f:
            bench = json.load(f)
    return statistics.median(s["ms"]["frame"] for s in bench["samples"])


if __name__ == "__main__":
    main()
