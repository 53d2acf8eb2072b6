"""Trial folders read into the arrays `reconstruct_arrays` takes (an independent reader: csv and json)."""

import csv
import json
import math
import pathlib

import numpy as np


def scene_cameras(trial):
    """The scene file's cameras as `reconstruct_arrays` camera dicts, and the image size."""
    scenes = sorted((pathlib.Path(trial) / "extrinsic_calib").glob("*scene*.json"))
    doc = json.loads(scenes[0].read_text())
    cams = []
    for c in doc["cameras"]:
        cams.append({
            "K": c["k"],
            "distortion": np.asarray(c["d"], dtype=float).reshape(-1),
            "R": c["r"],
            "t": np.asarray(c["t"], dtype=float).reshape(-1),
        })
    return cams, tuple(doc["camera_resolution"])


def _fill(tracks, markers):
    """{camera: {(frame, marker): (x, y, likelihood)}} → points, likelihood arrays and the first frame."""
    frames = [f for t in tracks for (f, _) in t]
    first, last = min(frames), max(frames)
    shape = (len(tracks), last - first + 1, len(markers))
    points = np.full(shape + (2,), np.nan)
    lik = np.full(shape, np.nan)
    index = {m: i for i, m in enumerate(markers)}
    for c, t in enumerate(tracks):
        for (f, m), (x, y, l) in t.items():
            points[c, f - first, index[m]] = (x, y)
            lik[c, f - first, index[m]] = l
    return points, lik, first


def _num(s):
    return float(s) if s.strip() != "" else math.nan


def read_points2d(trial, cameras):
    """points2d/<cam>.csv (`frame,marker,x,y[,likelihood]`) → points, likelihood, markers, first frame."""
    tracks, markers = [], []
    for cam in cameras:
        t = {}
        with open(pathlib.Path(trial) / "points2d" / f"{cam}.csv", newline="") as fh:
            for row in csv.DictReader(fh):
                m = row["marker"]
                if m not in markers:
                    markers.append(m)
                t[(int(row["frame"]), m)] = (_num(row["x"]), _num(row["y"]), _num(row.get("likelihood", "")))
        tracks.append(t)
    points, lik, first = _fill(tracks, markers)
    return points, lik, markers, first


def read_dlc_csv(trial, cameras):
    """dlc/<cam>.csv (DeepLabCut: scorer / bodyparts / coords header rows) → the same as read_points2d."""
    tracks, markers = [], []
    for cam in cameras:
        t = {}
        with open(pathlib.Path(trial) / "dlc" / f"{cam}.csv", newline="") as fh:
            rows = list(csv.reader(fh))
        parts, coords = rows[1], rows[2]
        for m in parts[1:]:
            if m not in markers:
                markers.append(m)
        for row in rows[3:]:
            f = int(row[0])
            values = {}
            for part, coord, v in zip(parts[1:], coords[1:], row[1:]):
                values.setdefault(part, {})[coord] = _num(v)
            for part, v in values.items():
                t[(f, part)] = (v["x"], v["y"], v["likelihood"])
        tracks.append(t)
    points, lik, first = _fill(tracks, markers)
    return points, lik, markers, first
