#!/usr/bin/env python3
"""Compares two PNGs of one size: for each region x0,y0,x1,y1 given (in
fractions of the image, 0..1), prints the fraction of its pixels that
differ at all. Usage: png_diff.py A B [x0,y0,x1,y1 ...]"""
import os, sys
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from png_regions import read_png

wa, ha, ca, ra = read_png(sys.argv[1])
wb, hb, cb, rb = read_png(sys.argv[2])
assert (wa, ha) == (wb, hb), f"sizes differ: {wa}x{ha} and {wb}x{hb}"
print(f"size {wa}x{ha}")
for spec in sys.argv[3:]:
    fx0, fy0, fx1, fy1 = map(float, spec.split(","))
    x0, y0, x1, y1 = int(fx0 * wa), int(fy0 * ha), int(fx1 * wa), int(fy1 * ha)
    n = changed = 0
    for y in range(y0, y1):
        for x in range(x0, x1):
            n += 1
            changed += ra[y][x * ca:x * ca + 3] != rb[y][x * cb:x * cb + 3]
    print(f"region {spec} changed {changed / max(n, 1):.4f}")
