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

Needs python3-vtk9 and xvfb (not installed by setup.sh: only this
comparison uses them).
"""
import argparse
import json
import math
import os
import statistics
import sys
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
    args = ap.parse_args()
    modes = args.modes.split(",")
    for mode in modes:
        if mode not in ("composite", "shaded", "mip"):
            ap.error(f"unknown mode '{mode}' (composite, shaded, mip)")
    if args.frames < 1 or args.threads < 1 or args.size < 16:
        ap.error("--frames and --threads must be at least 1, --size at least 16")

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
        times = []
        for i in range(args.frames):
            place(2.0 * i)
            t = time.perf_counter()
            win.Render()
            times.append(1000.0 * (time.perf_counter() - t))
        s = sorted(times)
        p95 = s[min(len(s) - 1, int(math.ceil(0.95 * len(s))) - 1)]
        print(json.dumps({"mode": mode, "frames": len(times), "threads": args.threads, "size": args.size,
                          "median_ms": round(statistics.median(times), 1), "p95_ms": round(p95, 1),
                          "range": [lo, hi], "frames_ms": [round(x, 1) for x in times]}), flush=True)
        win.Finalize()


if __name__ == "__main__":
    main()
