#!/usr/bin/env python3
"""Draws the T-Buffer's time against the fraction of voxels that change per
frame (paper 003's digest, test 6) as an SVG, from the JSON output of

  build/bin/nimbus_bench --benchmark_filter=BM_TimeVaryingCoherence \
      --benchmark_out=coherence.json --benchmark_out_format=json

Usage: scripts/plot-coherence.py coherence.json docs/benchmarks/coherence.svg
Only the Python standard library is needed.
"""
import json
import math
import re
import sys


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    with open(sys.argv[1]) as f:
        runs = json.load(f)["benchmarks"]
    total = {}  # (spread, method, permille) -> total ms
    for r in runs:
        m = re.match(r"BM_TimeVaryingCoherence/permille:(\d+)/spread:(\d)/method:(\d)", r["name"])
        if m and "total_ms" in r:
            total[(int(m.group(2)), int(m.group(3)), int(m.group(1)))] = r["total_ms"]
    if not total:
        sys.exit("no BM_TimeVaryingCoherence runs in " + sys.argv[1])
    permilles = sorted({k[2] for k in total})
    lines = [
        (0, 3, "localized, T-Buffer (SL3)", "#1f77b4", ""),
        (0, 4, "localized, SL3 + fallback", "#1f77b4", "6,4"),
        (1, 3, "spread, T-Buffer (SL3)", "#d62728", ""),
        (1, 4, "spread, SL3 + fallback", "#d62728", "6,4"),
    ]
    W, H, L, R, T, B = 640, 400, 70, 210, 30, 50
    x0, x1 = math.log10(permilles[0] / 1000.0), math.log10(permilles[-1] / 1000.0)
    ratios = [total[(s, m, p)] / total[(s, 0, p)] for s, m, _, _, _ in lines for p in permilles
              if (s, m, p) in total and (s, 0, p) in total]
    y1 = max(1.2, math.ceil(max(ratios) * 5.0) / 5.0)

    def px(p):
        return L + (math.log10(p / 1000.0) - x0) / (x1 - x0) * (W - L - R)

    def py(v):
        return T + (1.0 - v / y1) * (H - T - B)

    out = [f"<svg xmlns='http://www.w3.org/2000/svg' width='{W}' height='{H}' font-family='sans-serif' font-size='12'>",
           f"<rect width='{W}' height='{H}' fill='white'/>",
           f"<text x='{L}' y='18' font-size='14'>T-Buffer time / casting every pixel, against voxels changed per frame</text>"]
    for k in range(int(y1 / 0.2) + 1):
        v = 0.2 * k
        out.append(f"<line x1='{L}' x2='{W - R}' y1='{py(v):.1f}' y2='{py(v):.1f}' stroke='{'#888' if abs(v - 1.0) < 1e-9 else '#eee'}'/>")
        out.append(f"<text x='{L - 8}' y='{py(v) + 4:.1f}' text-anchor='end'>{v:.1f}</text>")
    for p in permilles:
        out.append(f"<line x1='{px(p):.1f}' x2='{px(p):.1f}' y1='{T}' y2='{H - B}' stroke='#eee'/>")
        out.append(f"<text x='{px(p):.1f}' y='{H - B + 16}' text-anchor='middle'>{p / 10.0:g} %</text>")
    out.append(f"<text x='{(L + W - R) / 2:.0f}' y='{H - 10}' text-anchor='middle'>voxels given a new value per frame</text>")
    out.append(f"<text x='16' y='{(T + H - B) / 2:.0f}' transform='rotate(-90 16 {(T + H - B) / 2:.0f})' "
               "text-anchor='middle'>time ratio (1 = cast every pixel)</text>")
    for i, (s, m, name, colour, dash) in enumerate(lines):
        pts = [(px(p), py(total[(s, m, p)] / total[(s, 0, p)])) for p in permilles if (s, m, p) in total and (s, 0, p) in total]
        if not pts:
            continue
        d = " ".join(f"{x:.1f},{y:.1f}" for x, y in pts)
        out.append(f"<polyline points='{d}' fill='none' stroke='{colour}' stroke-width='2' stroke-dasharray='{dash}'/>")
        for x, y in pts:
            out.append(f"<circle cx='{x:.1f}' cy='{y:.1f}' r='3' fill='{colour}'/>")
        ly = T + 20 + 22 * i
        out.append(f"<line x1='{W - R + 12}' x2='{W - R + 40}' y1='{ly}' y2='{ly}' stroke='{colour}' stroke-width='2' stroke-dasharray='{dash}'/>")
        out.append(f"<text x='{W - R + 46}' y='{ly + 4}'>{name}</text>")
    out.append("</svg>")
    with open(sys.argv[2], "w") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
