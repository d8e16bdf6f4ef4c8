#!/usr/bin/env python3
"""Writes a coarser copy of a trinary map_server map: blocks of FACTOR x FACTOR pixels become one
cell, occupied when at least half its pixels are occupied (the wall snaps to the nearer cell
edge, at most half a cell off, as in a map a ROS tool makes at that resolution), else unknown
when most pixels are unknown, else free. The block grid starts at the image's lower-left corner,
so the origin is kept.

    python3 maps/downsample.py maps/lab.yaml 5 maps/lab-5cm.yaml    # from the repository root

Made for issue 18 (localisation on coarse grids); the output is committed, so nothing needs
Python to build or test.
"""
import os
import sys

FREE, OCC, UNKNOWN = 254, 0, 205


def read_pgm(path):
    with open(path, "rb") as f:
        data = f.read()
    fields, pos = [], 0
    while len(fields) < 4:  # magic, width, height, maxval; '#' comments between
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end].decode())
        pos = end
    if fields[0] != "P5" or fields[3] != "255":
        sys.exit(f"{path}: only 8-bit binary P5 images are supported")
    w, h = int(fields[1]), int(fields[2])
    pixels = data[pos + 1:pos + 1 + w * h]
    return w, h, [pixels[r * w:(r + 1) * w] for r in range(h)]


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    src, factor, dst = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    meta = {}
    for line in open(src):
        if ":" in line:
            k, v = line.split(":", 1)
            meta[k.strip()] = v.strip()
    if meta.get("mode", "trinary") != "trinary" or meta.get("negate", "0") != "0":
        sys.exit(f"{src}: only trinary, non-negated maps are supported")
    occ_t, free_t = float(meta["occupied_thresh"]), float(meta["free_thresh"])
    w, h, rows = read_pgm(os.path.join(os.path.dirname(src), meta["image"]))
    rows = rows[::-1]  # row 0 = bottom, as map_server reads it
    W, H = w // factor, h // factor
    out = []
    for by in range(H):
        line = bytearray()
        for bx in range(W):
            occ = unk = 0
            for y in range(by * factor, (by + 1) * factor):
                for x in range(bx * factor, (bx + 1) * factor):
                    p = 1.0 - rows[y][x] / 255.0
                    occ += p > occ_t
                    unk += free_t <= p <= occ_t
            n = factor * factor
            line.append(OCC if 2 * occ >= n else UNKNOWN if 2 * unk > n else FREE)
        out.append(bytes(line))
    name = os.path.splitext(os.path.basename(dst))[0] + ".pgm"
    with open(os.path.join(os.path.dirname(dst), name), "wb") as f:
        f.write(b"P5\n# %s downsampled x%d by maps/downsample.py\n%d %d\n255\n" % (os.path.basename(src).encode(), factor, W, H))
        for line in out[::-1]:
            f.write(line)
    res = float(meta["resolution"]) * factor
    with open(dst, "w") as f:
        f.write(f"image: {name}\nresolution: {res:g}\norigin: {meta['origin']}\nnegate: 0\n"
                f"occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n")


main()
