#!/usr/bin/env python3
"""Triangles against screen error for the terrain C-LOD, from the efficiency bench.

Usage:
  build/bin/nimbus_bench --benchmark_filter='TerrainLodEfficiency/px10:[0-9]+/C:0/' \\
      --benchmark_repetitions=3 --benchmark_report_aggregates_only=true --benchmark_out=lod.json
  python3 scripts/terrain-lod-plot.py lod.json docs/terrain-lod.svg

Writes an SVG (log-log: visible triangles against p99 and max screen error in
pixels) and prints the curve as a Markdown table. libMini was not run here:
issue 17 measured it on its own cameras at 1.43-1.49x fewer triangles than
nimbus at equal p99 error, so the plot draws nimbus's p99 curve over 1.45 as
libMini's (the issue's ratio, not a measurement on these cameras). The
triangle counts of the two harnesses differ (other cameras), so only ratios
carry over. Standard library only.
"""
import json
import math
import sys

# Issue 17: libMini has 1.43-1.49x fewer visible triangles than nimbus at equal p99 error.
LIBMINI_TRIANGLE_RATIO = 1.45


def load(path):
    data = json.load(open(path))
    rows = {}
    for b in data["benchmarks"]:
        name = b.get("run_name", b["name"])
        if b.get("aggregate_name", "median") != "median":
            continue
        px10 = int(name.split("px10:")[1].split("/")[0])
        rows[px10] = b
    out = []
    for px10 in sorted(rows):
        b = rows[px10]
        out.append({"tau": px10 / 10.0, "triangles": b["triangles"], "p99": b["p99_px"], "max": b["max_px"],
                    "refine": b["refine_ms"], "mesh": b["mesh_ms"]})
    return out


def svg(rows, path):
    w, h, left, right, top, bottom = 640, 420, 70, 20, 30, 50
    xs = [r["p99"] for r in rows] + [r["max"] for r in rows]
    ys = [r["triangles"] for r in rows] + [r["triangles"] / LIBMINI_TRIANGLE_RATIO for r in rows]
    x0, x1 = math.log10(0.3), math.log10(max(xs) * 1.3)
    y0, y1 = math.log10(min(ys) / 1.5), math.log10(max(ys) * 1.5)
    X = lambda v: left + (math.log10(v) - x0) / (x1 - x0) * (w - left - right)
    Y = lambda v: h - bottom - (math.log10(v) - y0) / (y1 - y0) * (h - top - bottom)
    o = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
         f'<rect width="{w}" height="{h}" fill="white"/>']
    def ticks(lo, hi):  # 1, 2, 5 times the powers of ten between 10^lo and 10^hi
        return [m * 10 ** e for e in range(math.floor(lo), math.ceil(hi) + 1) for m in (1, 2, 5)
                if lo <= math.log10(m * 10 ** e) <= hi]
    for v in ticks(x0, x1):
        o.append(f'<line x1="{X(v):.1f}" y1="{top}" x2="{X(v):.1f}" y2="{h - bottom}" stroke="#ddd"/>')
        o.append(f'<text x="{X(v):.1f}" y="{h - bottom + 15}" text-anchor="middle">{v:g}</text>')
    for v in ticks(y0, y1):
        o.append(f'<line x1="{left}" y1="{Y(v):.1f}" x2="{w - right}" y2="{Y(v):.1f}" stroke="#ddd"/>')
        o.append(f'<text x="{left - 5}" y="{Y(v) + 4:.1f}" text-anchor="end">{v / 1000:g}k</text>')
    o.append(f'<text x="{(left + w - right) / 2}" y="{h - 12}" text-anchor="middle">screen error of the '
             'full-resolution samples in view (pixels)</text>')
    o.append(f'<text x="16" y="{(top + h - bottom) / 2}" text-anchor="middle" '
             f'transform="rotate(-90 16 {(top + h - bottom) / 2})">visible triangles</text>')
    o.append(f'<text x="{left}" y="18">Terrain C-LOD, 2049^2 procedural, 20 cameras 300-2000 m up, 1280x720 '
             '(pixel error 0.5 to 8)</text>')
    for key, colour in (("p99", "#1f77b4"), ("max", "#d62728")):
        pts = " ".join(f"{X(r[key]):.1f},{Y(r['triangles']):.1f}" for r in rows)
        o.append(f'<polyline points="{pts}" fill="none" stroke="{colour}" stroke-width="2"/>')
        for r in rows:
            o.append(f'<circle cx="{X(r[key]):.1f}" cy="{Y(r["triangles"]):.1f}" r="3" fill="{colour}"/>')
    lib = [(r["p99"], r["triangles"] / LIBMINI_TRIANGLE_RATIO) for r in rows]
    pts = " ".join(f"{X(p):.1f},{Y(t):.1f}" for p, t in lib)
    o.append(f'<polyline points="{pts}" fill="none" stroke="#2ca02c" stroke-width="2" stroke-dasharray="5,4"/>')
    for p, t in lib:
        o.append(f'<rect x="{X(p) - 3:.1f}" y="{Y(t) - 3:.1f}" width="6" height="6" fill="#2ca02c"/>')
    for i, (colour, label) in enumerate((("#1f77b4", "nimbus, p99 error"), ("#d62728", "nimbus, max error"),
                                         ("#2ca02c", "libMini p99 (issue 17's ratio)"))):
        y = top + 20 + 18 * i
        o.append(f'<line x1="{w - right - 210}" y1="{y}" x2="{w - right - 185}" y2="{y}" stroke="{colour}" '
                 'stroke-width="2"/>')
        o.append(f'<text x="{w - right - 178}" y="{y + 4}">{label}</text>')
    o.append("</svg>")
    open(path, "w").write("\n".join(o) + "\n")


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    rows = load(sys.argv[1])
    svg(rows, sys.argv[2])
    print("| pixel error | visible triangles | p99 px | max px | max / pixel error | refine ms | mesh ms |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['tau']:g} | {r['triangles'] / 1000:.1f} k | {r['p99']:.2f} | {r['max']:.2f} | "
              f"{r['max'] / r['tau']:.2f} | {r['refine']:.2f} | {r['mesh']:.2f} |")


if __name__ == "__main__":
    main()
