#!/usr/bin/env python3
"""An external detector in Python (numpy and Pillow only), speaking
edgegrasp's JSON-lines protocol (README, "Bring your own detector").

For every blob standing on the table it proposes a top-down grasp across
the blob's principal axis; the highest blob ranks first.

    edgegrasp eval --suite scenes/smoke.toml --out runs/topdown \\
        --detector-cmd "python3 examples/topdown_detector.py" --detector-name topdown_py

Each request line names the frame's files; this detector reads the colour
image (to check it opens, as a detector that used it would) and the float32
depth, and answers one line per request.
"""

import json
import sys
from collections import deque

import numpy as np
from PIL import Image

ABOVE_TABLE = 0.01  # m: points this far above the table belong to objects
SAME_BLOB = 0.01  # m: neighbours whose depths differ more are different blobs
MIN_PIXELS = 80  # blobs with fewer pixels are noise
CLEARANCE = 0.01  # m: free space each side when the hand opens


def world_points(depth, camera):
    """Camera-frame and world-frame points of every pixel (NaN where no reading)."""
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    z = depth.astype(np.float64)
    z[~np.isfinite(z) | (z <= 0)] = np.nan
    cam = np.stack([(u - camera["cx"]) * z / camera["fx"], (v - camera["cy"]) * z / camera["fy"], z], axis=-1)
    pose = camera.get("world_from_camera")
    # Without a pose, "up" is towards the camera.
    m = np.array(pose, dtype=np.float64) if pose else np.diag([1.0, -1.0, -1.0, 1.0])
    world = cam @ m[:3, :3].T + m[:3, 3]
    return cam, world, m


def table_height(world):
    """The most common height, in 5 mm bins."""
    z = world[..., 2][np.isfinite(world[..., 2])]
    if z.size == 0:
        return None
    bins = np.floor(z / 0.005).astype(np.int64)
    values, counts = np.unique(bins, return_counts=True)
    best = values[counts == counts.max()].min()
    return (best + 0.5) * 0.005


def blobs(world, depth, table):
    """Connected regions of object pixels (4-neighbours on one surface), in raster order."""
    h, w = depth.shape
    obj = np.isfinite(world[..., 2]) & (world[..., 2] > table + ABOVE_TABLE)
    seen = np.zeros((h, w), dtype=bool)
    out = []
    for start in zip(*np.nonzero(obj)):
        if seen[start]:
            continue
        seen[start] = True
        queue, members = deque([start]), []
        while queue:
            y, x = queue.pop()
            members.append((y, x))
            for ny, nx in ((y, x - 1), (y, x + 1), (y - 1, x), (y + 1, x)):
                if 0 <= ny < h and 0 <= nx < w and not seen[ny, nx] and obj[ny, nx] \
                        and abs(float(depth[y, x]) - float(depth[ny, nx])) < SAME_BLOB:
                    seen[ny, nx] = True
                    queue.append((ny, nx))
        if len(members) >= MIN_PIXELS:
            ys, xs = np.array(members).T
            out.append(world[ys, xs])
    return out


def grasp(points, table, l, d):
    """(height, tip centre, closing axis, width) of a top-down grasp, world frame; None if too wide."""
    mean = points[:, :2].mean(axis=0)
    q = points[:, :2] - mean
    values, vectors = np.linalg.eigh(q.T @ q)
    minor = vectors[:, 0]  # eigh sorts ascending
    closing = np.array([minor[0], minor[1], 0.0])
    closing /= np.linalg.norm(closing)
    along = q @ closing[:2]
    width = along.max() - along.min()
    if width > d - CLEARANCE:
        return None
    mid = (along.max() + along.min()) / 2.0
    top = points[:, 2].max()
    # Fingertips 80 % of a finger below the top, but not into the table.
    tip_z = max(top - 0.8 * l, table + 0.012)
    centre = np.array([mean[0] + closing[0] * mid, mean[1] + closing[1] * mid, tip_z])
    return top - table, centre, closing, width


def answer(request):
    with Image.open(request["color"]) as image:
        image.load()
    depth = np.load(request["depth_npy"])
    with open(request["camera"]) as f:
        camera = json.load(f)
    l, d = request["gripper"]["l"], request["gripper"]["d"]
    _, world, m = world_points(depth, camera)
    table = table_height(world)
    if table is None:
        raise ValueError("no depth readings")
    rot, trans = m[:3, :3], m[:3, 3]
    found = []
    for points in blobs(world, depth, table):
        g = grasp(points, table, l, d)
        if g is None:
            continue
        height, centre, closing, width = g
        c = rot.T @ (centre - trans)
        a = rot.T @ np.array([0.0, 0.0, -1.0])
        k = rot.T @ closing
        found.append((height, {
            "center": c.tolist(), "approach": a.tolist(), "closing": k.tolist(),
            "width": float(min(width + 2 * CLEARANCE, d)), "score": float(height),
        }))
    found.sort(key=lambda hg: -hg[0])
    return [g for _, g in found]


def main():
    for line in sys.stdin:
        try:
            request = json.loads(line)
        except ValueError:
            continue
        frame = request.get("frame", 0)
        try:
            reply = {"frame": frame, "grasps": answer(request)}
        except Exception as e:  # the frame's error, not the detector's end
            reply = {"frame": frame, "error": f"{type(e).__name__}: {e}"}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
