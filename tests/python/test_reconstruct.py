"""reconstruct and reconstruct_arrays give the command line's results bit for bit."""

import csv
import json
import math

import numpy as np
import pytest

import acinonyx
from conftest import assert_same_outputs, without_timings
from helpers import read_dlc_csv, read_points2d, scene_cameras


def positions_from_csv(path, frames, markers):
    """positions.csv → frames × markers × 3 (NaN for empty fields), parsed as Python parses floats."""
    out = np.full((len(frames), len(markers), 3), np.nan)
    fi = {f: i for i, f in enumerate(frames)}
    mi = {m: i for i, m in enumerate(markers)}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            if row["x"] != "":
                out[fi[int(row["frame"])], mi[row["marker"]]] = [float(row[k]) for k in "xyz"]
    return out


def same_array(a, b):
    """Equal bit for bit, NaN where the other is NaN."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("method", ["fte", "tri"])
def test_demo_equals_cli(demo, tmp_path, method):
    rec = acinonyx.reconstruct(str(demo / "trial"), method=method)
    rec.write(tmp_path / method)
    assert_same_outputs(demo / method, tmp_path / method)
    assert rec.positions.shape == (len(rec.frames), len(rec.markers), 3)
    np.testing.assert_array_equal(
        rec.positions, positions_from_csv(demo / method / "positions.csv", list(rec.frames), rec.markers)
    )
    summary = json.loads((demo / method / "summary.json").read_text())
    assert without_timings(rec.summary) == without_timings(summary)
    if method == "fte":
        assert rec.states.shape == (len(rec.frames), len(rec.coordinates))
        assert np.isfinite(rec.states).all()
        assert rec.uncertainty.shape == (len(rec.frames), len(rec.markers), 6)
    else:
        assert rec.states is None
    assert rec.torques is None and rec.grf is None
    rp = rec.reprojection
    assert len(rp["camera"]) == len(rp["marker"]) == len(rp["px"]) == summary["reprojection_px"]["n"]
    assert float(np.median(rp["px"])) == pytest.approx(summary["reprojection_px"]["median"])


def test_demo_arrays_equal_folder(demo):
    trial = demo / "trial"
    meta = json.loads((trial / "metadata.json").read_text())
    cams, size = scene_cameras(trial)
    points, lik, markers, first = read_points2d(trial, meta["cameras"])
    for c, name in zip(cams, meta["cameras"]):
        c["name"] = name
    folder = acinonyx.reconstruct(str(trial))
    arrays = acinonyx.reconstruct_arrays(
        points, cams, fps=meta["fps"], image_size=size, skeleton="acinoset", markers=markers,
        likelihood=lik, first_frame=first,
    )
    assert list(arrays.frames) == list(folder.frames)
    assert arrays.markers == folder.markers and arrays.cameras == folder.cameras
    assert same_array(arrays.positions, folder.positions)
    assert same_array(arrays.states, folder.states)
    assert same_array(arrays.uncertainty, folder.uncertainty)
    a, f = without_timings(arrays.summary), without_timings(folder.summary)
    assert a.pop("trial") == "<arrays>"
    f.pop("trial")
    assert a == f


def test_progress_callback_and_nothing_printed(demo, capfd):
    seen = []
    rec = acinonyx.reconstruct(demo / "trial", progress=lambda i, n, cost: seen.append((i, n, cost)))
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert len(seen) == rec.summary["iterations"]
    assert [s[0] for s in seen] == list(range(1, len(seen) + 1))
    assert all(s[1] == rec.summary["max_iterations"] for s in seen)
    assert seen[-1][2] == pytest.approx(rec.summary["final_cost"])


def test_progress_exception_is_raised(demo):
    def stop(i, n, cost):
        raise KeyError("stop here")

    with pytest.raises(KeyError, match="stop here"):
        acinonyx.reconstruct(demo / "trial", progress=stop)


def test_to_pandas(demo):
    pd = pytest.importorskip("pandas")
    rec = acinonyx.reconstruct(demo / "trial", method="tri")
    df = rec.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == ["frame", "marker", "x", "y", "z"]
    assert len(df) == len(rec.frames) * len(rec.markers)
    np.testing.assert_array_equal(df[["x", "y", "z"]].to_numpy(), rec.positions.reshape(-1, 3))


def test_lily_equals_cli(data_dir, run_cli, tmp_path):
    lily = data_dir / "lily"
    run_cli("reconstruct", lily, "--start", 80, "--end", 179, "--out", tmp_path / "cli")
    rec = acinonyx.reconstruct(lily, start=80, end=179)
    rec.write(tmp_path / "py")
    assert_same_outputs(tmp_path / "cli", tmp_path / "py")
    assert rec.positions.shape == (100, 20, 3)
    assert list(rec.frames) == list(range(80, 180))


def test_lily_arrays_equal_folder(data_dir):
    lily = data_dir / "lily"
    meta = json.loads((lily / "metadata.json").read_text())
    cams, size = scene_cameras(lily)
    points, lik, markers, first = read_dlc_csv(lily, meta["cameras"])
    for c, name in zip(cams, meta["cameras"]):
        c["name"] = name
    folder = acinonyx.reconstruct(lily, start=80, end=179)
    arrays = acinonyx.reconstruct_arrays(
        points, cams, fps=meta["fps"], image_size=size, skeleton="acinoset", markers=markers,
        likelihood=lik, first_frame=first, start=80, end=179,
    )
    assert same_array(arrays.positions, folder.positions)
    assert same_array(arrays.states, folder.states)
    assert not math.isnan(arrays.summary["reprojection_px"]["median"])


def read_rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_physics_equals_cli_and_exposes_kinetics(data_dir, run_cli, tmp_path):
    """A short physics run: the same files as the CLI's, and `.torques`, `.grf`, `.com` hold their numbers."""
    trial = data_dir / "testset" / "2019_03_07_phantom_run"
    budget = dict(max_iterations=20, physics_iterations=8)
    run_cli(
        "reconstruct", trial, "--method", "physics", "--max-iterations", 20, "--physics-iterations", 8,
        "--out", tmp_path / "cli",
    )
    rec = acinonyx.reconstruct(trial, method="physics", **budget)
    rec.write(tmp_path / "py")
    assert_same_outputs(tmp_path / "cli", tmp_path / "py")

    tq = rec.torques
    rows = read_rows(tmp_path / "cli" / "torques.csv")
    assert tq["values"].shape == (len(rows), len(tq["names"])) and len(tq["names"]) > 0
    assert [int(r["frame"]) for r in rows] == list(tq["frames"])
    assert list(rows[0].keys())[1:] == tq["names"]
    np.testing.assert_array_equal(tq["values"], [[float(r[n]) for n in tq["names"]] for r in rows])

    grf = rec.grf
    rows = read_rows(tmp_path / "cli" / "grf.csv")
    nf = len(grf["feet"])
    assert grf["force"].shape == (len(grf["frames"]), nf, 3) and nf > 0
    assert grf["in_contact"].dtype == np.bool_ and grf["in_contact"].any()
    for i, r in enumerate(rows):
        row, foot = divmod(i, nf)
        assert int(r["frame"]) == grf["frames"][row] and r["foot"] == grf["feet"][foot]
        assert [float(r[k]) for k in ("fx", "fy", "fz")] == list(grf["force"][row, foot])
        assert (r["in_contact"] == "1") == bool(grf["in_contact"][row, foot])

    com = rec.com
    rows = read_rows(tmp_path / "cli" / "com.csv")
    assert com["position"].shape == (len(rows), 3)
    np.testing.assert_array_equal(com["position"], [[float(r[k]) for k in "xyz"] for r in rows])
    assert np.isnan(com["velocity"][-1]).all() and np.isfinite(com["velocity"][:-1]).all()


def test_new_keywords_reach_the_solver(demo):
    """The monocular and input keywords are options of the library, not ignored: a bad value is its error."""
    with pytest.raises(acinonyx.AcinonyxError, match="mono_depth"):
        acinonyx.reconstruct(demo / "trial", mono_depth="volume")
    with pytest.raises(acinonyx.AcinonyxError, match="--ground-sigma"):
        acinonyx.reconstruct(demo / "trial", ground_sigma=(0.0, 0.1))
    with pytest.raises(acinonyx.AcinonyxError, match="calibration_units"):
        acinonyx.reconstruct(demo / "trial", calibration_units="inch")
    with pytest.raises(acinonyx.AcinonyxError, match="--contacts applies to --method physics only"):
        acinonyx.reconstruct(demo / "trial", contacts="contacts.json")
    with pytest.raises(acinonyx.AcinonyxError, match="--stance-band applies to --method physics only"):
        acinonyx.reconstruct(demo / "trial", stance_band=0.03)
    with pytest.raises(acinonyx.AcinonyxError, match="--stance-band must be a half-width"):
        acinonyx.reconstruct(demo / "trial", method="physics", stance_band=-1.0)
    with pytest.raises(acinonyx.AcinonyxError, match="--grf-xy-max applies to --method physics only"):
        acinonyx.reconstruct(demo / "trial", grf_xy_max=3.0)
    # One camera with the ground term and segment depths: a different solution from the default's.
    plain = acinonyx.reconstruct(demo / "trial", cameras=["cam1"], max_iterations=5)
    varied = acinonyx.reconstruct(
        demo / "trial", cameras=["cam1"], max_iterations=5, mono_depth="segments", ground_sigma=(0.01, 0.5)
    )
    assert plain.positions.shape == varied.positions.shape
    assert not np.array_equal(plain.positions, varied.positions, equal_nan=True)


def test_import_is_light():
    """`import acinonyx` loads no NumPy until arrays come in (the command-line-like calls need none)."""
    import subprocess
    import sys

    code = "import acinonyx, sys; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_mono_headings_keyword(demo):
    """`mono_headings` is the command's --mono-headings: on, the summary records the race of the starts."""
    raced = acinonyx.reconstruct(demo / "trial", cameras=["cam1"], max_iterations=5, mono_headings=True)
    single = acinonyx.reconstruct(demo / "trial", cameras=["cam1"], max_iterations=5, mono_headings=False)
    assert raced.summary["heading_race"]["starts"] > 1
    assert "heading_race" not in single.summary
    with pytest.raises(acinonyx.AcinonyxError, match="mono_headings"):
        acinonyx.reconstruct(demo / "trial", cameras=["cam1"], mono_headings="yes")


def test_refine_encoder_keywords_reach_the_solver(demo):
    """`refine_encoder` and its σ's are the command's options: their errors are the command's."""
    with pytest.raises(acinonyx.AcinonyxError, match="--encoder-sd-mrad"):
        acinonyx.reconstruct(demo / "trial", refine_encoder=True, encoder_sd_mrad=-1.0)
    with pytest.raises(acinonyx.AcinonyxError, match="refine-encoder"):
        acinonyx.reconstruct(demo / "trial", refine_encoder=True)  # the demo's cameras do not turn


def test_ground_sigma_forms(demo):
    """`ground_sigma` is --ground-sigma: the floor by default, "off", one σ (a floor) or two."""
    seen = []
    floor = acinonyx.reconstruct(
        demo / "trial", cameras=["cam1"], max_iterations=5, progress=lambda i, n, cost: seen.append(i)
    )
    assert "ground_stage" in floor.summary
    assert seen == list(range(1, floor.summary["iterations"] + 1)), "progress through both stages"
    same = acinonyx.reconstruct(demo / "trial", cameras=["cam1"], max_iterations=5, ground_sigma=0.02)
    np.testing.assert_array_equal(floor.positions, same.positions)
    off = acinonyx.reconstruct(demo / "trial", cameras=["cam1"], max_iterations=5, ground_sigma="off")
    assert "ground_stage" not in off.summary
    with pytest.raises(acinonyx.AcinonyxError, match="ground_sigma"):
        acinonyx.reconstruct(demo / "trial", cameras=["cam1"], ground_sigma="none")
