#!/usr/bin/env python3
"""Writes maps/lab.pgm + maps/lab.yaml: the thesis's test room reconstructed at 1 cm.

The thesis (§5) mapped its lab room by hand-guided scan stitching; its drawing is not reproduced
there, so this room is a reconstruction with the properties the thesis run needs: a 3.0 m x 5.0 m
interior (x 0..3, y 0..5 in `map`), the thesis start (0.5, 1.0) and goal (2.0, 4.0) free with
room for the 0.43 m safety inflation, and furniture that blocks the straight line between them.
Run it from the repository root; the output is committed, so nothing needs Python to build or test.
"""

RES = 0.01
X0, Y0 = -0.10, -0.10          # map origin: lower-left corner of the image
W, H = 320, 520                # 3.2 m x 5.2 m including 5 cm walls and 5 cm outside

FREE, OCC, UNKNOWN = 254, 0, 205

# Boxes (x_min, y_min, x_max, y_max) in metres, in `map`.
WALLS = [
    (-0.05, -0.05, 3.05, 0.00),   # south wall
    (-0.05, 5.00, 3.05, 5.05),    # north wall
    (-0.05, -0.05, 0.00, 5.05),   # west wall
    (3.00, -0.05, 3.05, 5.05),    # east wall
]
FURNITURE = [
    (0.00, 2.20, 1.70, 2.80),     # a long table across the room from the west wall
    (2.45, 0.00, 3.00, 0.60),     # a cabinet in the south-east corner
    (0.00, 3.90, 0.35, 4.80),     # a shelf along the west wall
    (2.75, 3.30, 3.00, 3.70),     # a desk against the east wall
]
PILLAR = (1.20, 1.50, 0.10)       # a round pillar (cx, cy, r) that gives ICP a feature


def main():
    img = [[UNKNOWN] * W for _ in range(H)]
    for row in range(H):
        for col in range(W):
            x = X0 + (col + 0.5) * RES
            y = Y0 + (H - 1 - row + 0.5) * RES   # image row 0 is the top (map_server flips)
            inside = 0.0 <= x <= 3.0 and 0.0 <= y <= 5.0
            v = FREE if inside else UNKNOWN
            for (a, b, c, d) in WALLS + FURNITURE:
                if a <= x <= c and b <= y <= d:
                    v = OCC
            cx, cy, r = PILLAR
            if (x - cx) ** 2 + (y - cy) ** 2 <= r * r:
                v = OCC
            img[row][col] = v
    with open("maps/lab.pgm", "wb") as f:
        f.write(b"P5\n# thesis lab room, reconstructed (maps/make_lab.py)\n%d %d\n255\n" % (W, H))
        f.write(bytes(v for row in img for v in row))
    with open("maps/lab.yaml", "w") as f:
        f.write("image: lab.pgm\nresolution: 0.01\norigin: [-0.1, -0.1, 0.0]\nnegate: 0\n"
                "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n")


if __name__ == "__main__":
    main()
