#!/usr/bin/env python3
"""A small navigator outside tofpipe: reads a tofpipe dataset, writes a run.

Usage: python navigator.py DATASET RUN

DATASET is a folder written by `tofpipe render` (dataset.json and one
multi-channel EXR per frame, read here with the OpenEXR package); RUN is
the run folder written, in the run format "tofpipe-run" version 1
(docs/run-format.md): run.json, detections.json and tracks.json. It writes
none of the optional files (obstacles, paths, localisation; it removes
those an earlier run left in RUN), so their scores are left out. Score it with

    tofpipe score --data DATASET --run RUN --out SCORE

What it does, per frame:

1. Every pixel's ray (camera frame: x right, y down, z forward) from the
   intrinsics of dataset.json (fx, fy, cx, cy and the lens distortion
   k1 k2 k3 p1 p2, undone by fixed-point iteration).
2. It ASSUMES a straight pipe of the nominal diameter (0.40 m) whose axis
   is the camera's optical axis: no fit. The ray at angle a off the axis
   then meets the wall at range R / sin(a), at h = R / tan(a) along the
   axis. The pixel's theta around the axis is that of the pipe frame:
   0 left, pi/2 up, pi right, 3 pi/2 down.
3. A pixel is valid with a finite positive range and amplitude; a valid
   pixel whose wall lies within MAX_H_M ahead and whose measured range is
   more than FAR_FACTOR times the expected wall range looks through a hole
   in the wall: an opening (a branch, a junction). Shorter ranges (an
   obstacle, an end wall) are not landmarks here.
4. The flagged pixels form 8-connected blobs; a blob of at least
   MIN_PIXELS pixels is a landmark. Its distance is the h of the blob's
   nearest pixel (where that pixel's ray meets the assumed wall), its theta
   the circular mean of the blob's pixels within BAND_M of that h, and its
   side the quadrant of that theta (left around 0, top around pi/2, right
   around pi, bottom around 3 pi/2). An opening as wide as the pipe spans
   half its circumference, more than one quadrant: the blob, not the
   quadrant, makes the landmark.
5. Tracking by side: a landmark joins the live track of its side whose
   distance, extrapolated along the least-squares line of its recent
   distances over time, lies within GATE_M; otherwise it starts a track. A
   track ends after MAX_MISSED frames in a row without a detection, is
   confirmed with CONFIRM_FRAMES detections, and its approach speed is
   minus the least-squares slope of its distance over time.

So it is only right where its assumption holds: a camera on the axis of a
straight pipe of 0.40 m (the `ideal` renders of scenes/t_junction.toml and
scenes/y_junction.toml). Bends, an off-axis camera or another diameter
give wrong or spurious landmarks; noisy profiles need a larger FAR_FACTOR.
Needs numpy and OpenEXR (eval/examples/requirements.txt; setup.sh makes a
virtual environment with them).
"""

import json
import math
import os
import sys

import numpy as np
import OpenEXR

# The assumed pipe: the nominal 0.40 m diameter, along the camera axis.
NOMINAL_RADIUS_M = 0.20
# A range beyond this factor times the wall's expected range is an opening
# (on the ideal camera the wall is exact; 1.15 is 3 cm beyond the wall).
FAR_FACTOR = 1.15
# Only rays meeting the assumed wall within this distance (m) count: near
# the image centre the rays run down the pipe and their wall is far away.
MAX_H_M = 2.0
# Fewest flagged pixels of a side for a landmark.
MIN_PIXELS = 20
# Pixels within this distance (m) of the nearest give the landmark's theta.
BAND_M = 0.05
# Tracking: gate on distance (m), frames a track may miss, detections to
# confirm it, detections its prediction uses.
GATE_M = 0.15
MAX_MISSED = 3
CONFIRM_FRAMES = 5
PREDICT_FROM = 10

SIDES = ("left", "top", "right", "bottom")
RUN_FORMAT = "tofpipe-run"
RUN_VERSION = 1
NAVIGATOR = "navigator.py (tofpipe example) 1"
# The run files this navigator does not write.
OPTIONAL_FILES = ("obstacles.json", "obstacle_tracks.json", "paths.json", "localisation.json")


def fail(message):
    print(f"navigator.py: {message}", file=sys.stderr)
    sys.exit(1)


def load_dataset(folder):
    path = os.path.join(folder, "dataset.json")
    try:
        with open(path, encoding="utf-8") as f:
            meta = json.load(f)
    except OSError as e:
        fail(f"{path}: {e.strerror} (a dataset is a folder written by `tofpipe render`)")
    except json.JSONDecodeError as e:
        fail(f"{path}: not valid JSON: {e}")
    if meta.get("format") != "tofpipe-dataset" or not isinstance(meta.get("version"), int) or meta["version"] > 1:
        fail(f"{path}: format {meta.get('format')!r} version {meta.get('version')!r}: this navigator reads tofpipe-dataset version 1")
    return meta


def undistort(xd, yd, dist):
    """Normalised image coordinates without the lens distortion (Brown:
    k1 k2 k3 radial, p1 p2 tangential), by fixed-point iteration."""
    k1, k2, k3 = dist.get("k1", 0.0), dist.get("k2", 0.0), dist.get("k3", 0.0)
    p1, p2 = dist.get("p1", 0.0), dist.get("p2", 0.0)
    if not any((k1, k2, k3, p1, p2)):
        return xd, yd
    x, y = xd.copy(), yd.copy()
    for _ in range(50):
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        tx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        ty = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        x, y = (xd - tx) / radial, (yd - ty) / radial
    return x, y


class Geometry:
    """Per pixel, for the assumed pipe: where its ray meets the wall (h and
    range), its theta, and whether that wall is near enough to count."""

    def __init__(self, cam):
        w, h = cam["width"], cam["height"]
        fx, fy, cx, cy = cam["fx"], cam["fy"], cam["cx"], cam["cy"]
        dist = cam.get("distortion", {})
        rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
        x, y = undistort((cols - cx) / fx, (rows - cy) / fy, dist)
        # tan of the angle off the axis; the ray's wall at h = R / tan(a),
        # range R / sin(a) = h sqrt(1 + tan^2) for the unit ray.
        tan_a = np.hypot(x, y)
        with np.errstate(divide="ignore"):
            self.wall_h = NOMINAL_RADIUS_M / tan_a
        self.wall_range = self.wall_h * np.sqrt(1.0 + tan_a * tan_a)
        # Pipe frame theta: 0 left (-x), pi/2 up (-y).
        self.theta = np.mod(np.arctan2(-y, -x), 2.0 * math.pi)
        self.near = self.wall_h <= MAX_H_M


def read_frame(path, width, height):
    try:
        with OpenEXR.File(path, separate_channels=True) as f:
            ch = f.channels()
            missing = [n for n in ("range", "amplitude") if n not in ch]
            if missing:
                fail(f"{path}: no channel {', '.join(missing)} (it has {', '.join(sorted(ch))})")
            rng = np.asarray(ch["range"].pixels, dtype=np.float64)
            amp = np.asarray(ch["amplitude"].pixels, dtype=np.float64)
    except (OSError, RuntimeError) as e:
        fail(f"{path}: {e}")
    if rng.shape != (height, width):
        fail(f"{path}: {rng.shape[1]} x {rng.shape[0]} pixels, the camera has {width} x {height}")
    return rng, amp


def blobs(mask):
    """The 8-connected blobs of `mask`: lists of flat pixel indices."""
    h, w = mask.shape
    todo = set(np.flatnonzero(mask).tolist())
    out = []
    while todo:
        seed = todo.pop()
        blob, stack = [seed], [seed]
        while stack:
            k = stack.pop()
            r, c = divmod(k, w)
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    rr, cc = r + dr, c + dc
                    if 0 <= rr < h and 0 <= cc < w:
                        n = rr * w + cc
                        if n in todo:
                            todo.remove(n)
                            blob.append(n)
                            stack.append(n)
        out.append(blob)
    return out


def detect(geo, rng, amp):
    """The frame's landmarks, nearest first: (side, distance_m, theta_rad,
    pixels, col, row)."""
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(rng) & (rng > 0) & np.isfinite(amp) & (amp > 0)
        flagged = valid & geo.near & (rng > FAR_FACTOR * geo.wall_range)
    wall_h, theta = geo.wall_h.ravel(), geo.theta.ravel()
    found = []
    for blob in blobs(flagged):
        if len(blob) < MIN_PIXELS:
            continue
        idx = np.array(blob)
        hs = wall_h[idx]
        k = int(idx[np.argmin(hs)])
        row, col = divmod(k, flagged.shape[1])
        th = theta[idx[hs <= wall_h[k] + BAND_M]]
        mean = math.atan2(float(np.sin(th).mean()), float(np.cos(th).mean())) % (2.0 * math.pi)
        if mean >= 2.0 * math.pi:  # -1e-17 % 2 pi rounds to 2 pi
            mean = 0.0
        side = SIDES[int(((mean + math.pi / 4.0) % (2.0 * math.pi)) // (math.pi / 2.0)) % 4]
        found.append((side, float(wall_h[k]), mean, len(blob), col, row))
    return sorted(found, key=lambda f: f[1])


def line_fit(points):
    """Least-squares (slope, mean t, mean d) of distance over time; None
    when the times do not vary."""
    if len(points) < 2:
        return None
    t = np.array([p["time_s"] for p in points])
    d = np.array([p["distance_m"] for p in points])
    tm, dm = t.mean(), d.mean()
    stt = float(((t - tm) ** 2).sum())
    if stt <= 0.0:
        return None
    return float(((t - tm) * (d - dm)).sum()) / stt, tm, dm


class Tracker:
    def __init__(self):
        self.tracks = []

    def predict(self, track, time_s):
        recent = track["frames"][-PREDICT_FROM:]
        fit = line_fit(recent)
        if fit is None:
            return recent[-1]["distance_m"]
        slope, tm, dm = fit
        return dm + slope * (time_s - tm)

    def update(self, index, time_s, found):
        """Gives each landmark a track_id; returns the landmarks' records."""
        used = set()
        records = []
        for side, distance, theta, pixels, col, row in found:
            best = None
            for t in self.tracks:
                if t["alive"] and t["side"] == side and id(t) not in used:
                    err = abs(self.predict(t, time_s) - distance)
                    if err <= GATE_M and (best is None or err < best[0]):
                        best = (err, t)
            if best is None:
                track = {"track_id": len(self.tracks), "side": side, "frames": [], "missed": 0, "alive": True}
                self.tracks.append(track)
            else:
                track = best[1]
            used.add(id(track))
            track["frames"].append({"index": index, "time_s": time_s, "distance_m": distance, "theta_rad": theta})
            track["missed"] = 0
            records.append(
                {
                    "distance_m": distance,
                    "theta_rad": theta,
                    "track_id": track["track_id"],
                    "side": side,
                    "pixels": pixels,
                    "col": col,
                    "row": row,
                }
            )
        for t in self.tracks:
            if t["alive"] and id(t) not in used:
                t["missed"] += 1
                if t["missed"] > MAX_MISSED:
                    t["alive"] = False
        return records

    def result(self):
        out = []
        for t in self.tracks:
            fit = line_fit(t["frames"])
            out.append(
                {
                    "track_id": t["track_id"],
                    "side": t["side"],
                    "confirmed": len(t["frames"]) >= CONFIRM_FRAMES,
                    "frames": t["frames"],
                    "speed_mps": None if fit is None else -fit[0],
                }
            )
        return out


def write_json(folder, name, value):
    """Writes folder/name through a temporary file, so that a reader never
    sees half of it."""
    path = os.path.join(folder, name)
    tmp = os.path.join(folder, f".{name}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(value, f, indent=1, allow_nan=False)
        f.write("\n")
    os.replace(tmp, path)


def main(argv):
    if len(argv) != 3:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    data, run = argv[1], argv[2]
    meta = load_dataset(data)
    cam = meta["camera"]
    geo = Geometry(cam)
    tracker = Tracker()
    detections = []
    for f in meta["frames"]:
        rng, amp = read_frame(os.path.join(data, f["file"]), cam["width"], cam["height"])
        found = detect(geo, rng, amp)
        landmarks = tracker.update(f["index"], f["time_s"], found)
        detections.append({"index": f["index"], "time_s": f["time_s"], "landmarks": landmarks})
    tracks = tracker.result()
    os.makedirs(run, exist_ok=True)
    # Optional files left by another navigator in the same folder would be
    # scored as this run's.
    for name in OPTIONAL_FILES:
        stale = os.path.join(run, name)
        if os.path.isfile(stale):
            os.remove(stale)
    write_json(run, "detections.json", detections)
    write_json(run, "tracks.json", tracks)
    # The manifest last: a folder without it is not a run.
    manifest = {
        "format": RUN_FORMAT,
        "version": RUN_VERSION,
        "navigator": NAVIGATOR,
        "dataset": {"scene": meta["scene"], "seed": meta["seed"], "frames": len(meta["frames"])},
    }
    write_json(run, "run.json", manifest)
    n = sum(len(d["landmarks"]) for d in detections)
    confirmed = sum(1 for t in tracks if t["confirmed"])
    print(f"{len(detections)} frames, {n} landmark detections, {len(tracks)} tracks ({confirmed} confirmed) -> {run}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
