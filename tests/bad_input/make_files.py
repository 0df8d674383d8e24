#!/usr/bin/env python3
"""Writes the binary and generated inputs of the bad-input table into files/.
Run once when adding a case; the outputs are committed (all small)."""
import base64, gzip, json, os, struct, zlib

here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "files")


def write(name, data, mode="wb"):
    with open(os.path.join(here, name), mode) as f:
        f.write(data)


def gltf(name, doc):
    base = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "scene": 0}
    base.update(doc)
    write(name, json.dumps(base).encode())


def triangle_buffer():
    data = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
    return {"uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode(), "byteLength": len(data)}


def triangle_mesh(accessor=None):
    acc = {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}
    acc.update(accessor or {})
    return {
        "buffers": [triangle_buffer()],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}],
        "accessors": [acc],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
    }


# Accessor bounds whose arithmetic wraps: count 2^62 + 1 (times a stride of 12).
d = triangle_mesh({"count": 2**62 + 1})
d["bufferViews"][0]["byteStride"] = 12
d["nodes"] = [{"mesh": 0}]
gltf("gltf_accessor_wrap.gltf", d)

# Shared children: 2^40 instances from 41 nodes.
d = triangle_mesh()
d["nodes"] = [{"children": [i + 1, i + 1]} for i in range(40)] + [{"mesh": 0}]
gltf("gltf_shared_children.gltf", d)

# extras nested 100,000 deep.
d = triangle_mesh()
d["nodes"] = [{"mesh": 0}]
text = json.dumps({"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "scene": 0, **d})
deep = "[" * 100000 + "]" * 100000
text = text[:-1] + ', "extras": ' + deep + "}"
write("gltf_extras_deep.gltf", text.encode())

# A buffer whose URI is a directory, and ones outside the scene's folder.
for name, uri in [("gltf_buffer_dir.gltf", "."), ("gltf_buffer_absolute.gltf", "/etc/passwd"),
                  ("gltf_buffer_parent.gltf", "../../../../../../etc/passwd")]:
    d = triangle_mesh()
    d["buffers"] = [{"uri": uri, "byteLength": 36}]
    d["nodes"] = [{"mesh": 0}]
    gltf(name, d)

# Required extensions nimbus does not implement.
d = triangle_mesh()
d["nodes"] = [{"mesh": 0}]
d["extensionsUsed"] = ["KHR_draco_mesh_compression"]
d["extensionsRequired"] = ["KHR_draco_mesh_compression"]
gltf("gltf_draco_required.gltf", d)

# A 352-byte NIfTI-1 declaring 1290^3 uint8 voxels.
hdr = bytearray(348)
struct.pack_into("<i", hdr, 0, 348)
struct.pack_into("<8h", hdr, 40, 3, 1290, 1290, 1290, 1, 1, 1, 1)
struct.pack_into("<hh", hdr, 70, 2, 8)  # datatype uint8, bitpix
struct.pack_into("<8f", hdr, 76, 1, 1, 1, 1, 1, 1, 1, 1)
struct.pack_into("<f", hdr, 108, 352.0)  # vox_offset
struct.pack_into("<f", hdr, 112, 1.0)  # scl_slope
hdr[344:348] = b"n+1\0"
write("nifti_huge.nii", bytes(hdr) + b"\0" * 4)

# A gzip NRRD declaring 2000^3 floats with a few bytes of data.
write("nrrd_gzip_huge.nrrd", b"NRRD0004\ntype: float\ndimension: 3\nsizes: 2000 2000 2000\nencoding: gzip\nendian: little\n\n" +
      gzip.compress(b"\0" * 64))

# A detached NRRD whose data file is outside its folder.
write("nrrd_outside.nhdr", b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n"
      b"data file: ../../../../../../../etc/passwd\n\n")


def png16(w, h, rows):
    raw = b"".join(b"\0" + row for row in rows)
    def chunk(t, data):
        return struct.pack(">I", len(data)) + t + data + struct.pack(">I", zlib.crc32(t + data) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


# A 16385 x 2 height field (66 KB): resampled to 16385^2 it is 1 GB of floats.
w = 16385
write("png_16385x2.png", png16(w, 2, [b"\0\x10" * w, b"\0\x20" * w]))


def tiff(w, h, spp, bits=8):
    # Little-endian baseline TIFF, one strip, chunky.
    data = b"\0" * (w * h * spp * bits // 8)
    entries = [(256, 3, 1, w), (257, 3, 1, h), (258, 3, 1, bits), (259, 3, 1, 1), (262, 3, 1, 1),
               (273, 4, 1, 0), (277, 3, 1, spp), (278, 3, 1, h), (279, 4, 1, len(data)), (284, 3, 1, 1)]
    ifd_offset = 8
    ifd = struct.pack("<H", len(entries))
    data_offset = ifd_offset + 2 + 12 * len(entries) + 4
    for tag, typ, count, value in entries:
        if tag == 273:
            value = data_offset
        ifd += struct.pack("<HHI", tag, typ, count) + (struct.pack("<HH", value, 0) if typ == 3 else struct.pack("<I", value))
    ifd += struct.pack("<I", 0)
    return b"II*\0" + struct.pack("<I", ifd_offset) + ifd + data


write("tiff_64spp.tif", tiff(16, 16, 64))
