"""An organized binary PCD (x y z rgba, metres, NaN = no reading) of a UCN
frame (colour PNG, depth PNG in millimetres, camera_params.json), so that
PCL and edgegrasp read the same cloud.

usage: python3 ucn_to_pcd.py COLOR.png DEPTH.png camera_params.json OUT.pcd
"""

import json
import sys

import numpy as np
from PIL import Image


def main(color_path, depth_path, camera_path, out_path):
    cam = json.load(open(camera_path))
    rgb = np.asarray(Image.open(color_path).convert("RGB"), dtype=np.uint32)
    depth = np.asarray(Image.open(depth_path), dtype=np.float32) / 1000.0
    h, w = depth.shape
    depth[depth == 0] = np.nan
    u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    x = (u - cam["x_offset"]) * depth / cam["fx"]
    y = (v - cam["y_offset"]) * depth / cam["fy"]
    packed = (255 << 24) | (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    points = np.zeros((h, w), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgba", "<u4")])
    points["x"], points["y"], points["z"], points["rgba"] = x, y, depth, packed
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgba\n"
        "SIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n"
        f"WIDTH {w}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {w * h}\nDATA binary\n"
    )
    with open(out_path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(points.tobytes())


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    main(*sys.argv[1:])
