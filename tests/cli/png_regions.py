#!/usr/bin/env python3
"""Reads an 8-bit RGB(A) PNG (no libraries beyond zlib) and prints, for each
region x0,y0,x1,y1 given, its mean R G B, the fraction of pixels brighter
than 200 and darker than 60, and the image's size and distinct colours.
Usage: png_regions.py FILE [x0,y0,x1,y1 ...]"""
import struct, sys, zlib

def read_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, width = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            width, height, depth, colour = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and colour in (2, 6), "need 8-bit RGB or RGBA"
            channels = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw, stride = zlib.decompress(idat), width * channels
    rows, prev, i = [], bytearray(stride), 0
    for _ in range(height):
        f, line = raw[i], bytearray(raw[i + 1:i + 1 + stride])
        i += 1 + stride
        for x in range(stride):
            a = line[x - channels] if x >= channels else 0
            b, c = prev[x], prev[x - channels] if x >= channels else 0
            if f == 1: line[x] = (line[x] + a) & 255
            elif f == 2: line[x] = (line[x] + b) & 255
            elif f == 3: line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return width, height, channels, rows

if __name__ == "__main__":
    w, h, ch, rows = read_png(sys.argv[1])
    colours = {rows[y][x * ch:x * ch + 3] for y in range(h) for x in range(w)}
    print(f"size {w}x{h} colours {len(colours)}")
    for spec in sys.argv[2:]:
        x0, y0, x1, y1 = map(int, spec.split(","))
        n, s, bright, dark = 0, [0, 0, 0], 0, 0
        for y in range(y0, y1):
            for x in range(x0, x1):
                px = rows[y][x * ch:x * ch + 3]
                for k in range(3): s[k] += px[k]
                m = sum(px) / 3
                bright += m > 200
                dark += m < 60
                n += 1
        print(f"region {spec} mean {s[0] / n:.0f} {s[1] / n:.0f} {s[2] / n:.0f} bright {bright / n:.3f} dark {dark / n:.3f}")
