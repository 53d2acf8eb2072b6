"""Bad arguments raise AcinonyxError (a ValueError) with a clear message, the CLI's where the CLI has one."""

import json

import numpy as np
import pytest

import acinonyx
from helpers import read_points2d, scene_cameras


@pytest.fixture(scope="module")
def demo_arrays(demo):
    trial = demo / "trial"
    meta = json.loads((trial / "metadata.json").read_text())
    cams, size = scene_cameras(trial)
    points, lik, markers, first = read_points2d(trial, meta["cameras"])
    return dict(points=points, cameras=cams, fps=meta["fps"], image_size=size, skeleton="acinoset",
                markers=markers, likelihood=lik, first_frame=first)


def arrays_error(args, **changes):
    a = dict(args)
    a.update(changes)
    points, cameras = a.pop("points"), a.pop("cameras")
    with pytest.raises(acinonyx.AcinonyxError) as e:
        acinonyx.reconstruct_arrays(points, cameras, **a)
    return str(e.value)


def test_error_is_a_value_error():
    assert issubclass(acinonyx.AcinonyxError, ValueError)


def test_wrong_points_shape(demo_arrays):
    p = demo_arrays["points"]
    msg = arrays_error(demo_arrays, points=p[..., 0])
    assert msg == f"points: expected an array cameras × frames × markers × 2, got shape {list(p.shape[:3])}"
    msg = arrays_error(demo_arrays, points=p[:2])
    assert "2 cameras on the first axis, but 4 camera dicts" in msg
    msg = arrays_error(demo_arrays, points=p[:, :, :3])
    assert "3 markers on the third axis" in msg
    msg = arrays_error(demo_arrays, likelihood=demo_arrays["likelihood"][:, :5])
    assert msg.startswith("likelihood: expected shape cameras × frames × markers")


def test_nan_camera_matrix(demo_arrays):
    cams = [dict(c) for c in demo_arrays["cameras"]]
    k = np.array(cams[1]["K"], dtype=float)
    k[0, 0] = np.nan
    cams[1]["K"] = k
    assert arrays_error(demo_arrays, cameras=cams) == "cameras[1].K: not finite (NaN or infinity)"
    cams = [dict(c) for c in demo_arrays["cameras"]]
    cams[0]["K"] = [[1, 2], [3, 4]]
    assert arrays_error(demo_arrays, cameras=cams) == "cameras[0].K: expected shape (3, 3), got (2, 2)"
    cams = [dict(c) for c in demo_arrays["cameras"]]
    del cams[2]["R"]
    assert arrays_error(demo_arrays, cameras=cams) == "cameras[2]: missing R"
    cams = [dict(c) for c in demo_arrays["cameras"]]
    cams[0]["R"] = np.eye(3) * 2
    assert "cameras" in arrays_error(demo_arrays, cameras=cams)


def test_bad_points(demo_arrays):
    p = demo_arrays["points"].copy()
    p[0, 3, 2] = (1e12, 5.0)
    msg = arrays_error(demo_arrays, points=p)
    assert msg.startswith("points[0, 3, 2] (camera cam1, frame")
    assert "lies far outside the image" in msg
    p = demo_arrays["points"].copy()
    p[1, 0, 0] = (np.nan, 5.0)
    assert "x and y must be both present or both NaN" in arrays_error(demo_arrays, points=p)


def test_unknown_skeleton(demo_arrays, run_cli, demo):
    msg = arrays_error(demo_arrays, skeleton="dodo", markers=None)
    assert "unknown skeleton" in msg and "acinoset" in msg and "cheetah-24" in msg
    with pytest.raises(acinonyx.AcinonyxError) as e:
        acinonyx.skeleton("dodo")
    cli = run_cli("skeleton", "dodo", check=False)
    assert cli.returncode == 1 and cli.stderr == f"error: {e.value}\n"
    with pytest.raises(acinonyx.AcinonyxError) as e:
        acinonyx.reconstruct(demo / "trial", skeleton="dodo")
    cli = run_cli("reconstruct", demo / "trial", "--skeleton", "dodo", "--out", demo / "never", check=False)
    assert cli.stderr == f"error: {e.value}\n"


@pytest.mark.parametrize(
    "kwargs, cli_args",
    [
        (dict(likelihood=1.5), ["--likelihood", "1.5"]),
        (dict(start=200, end=100), ["--start", "200", "--end", "100"]),
        (dict(cameras=["cam1", "cam9"]), ["--cameras", "cam1,cam9"]),
        (dict(no_pose_prior=True), ["--no-pose-prior"]),
        (dict(method="tri", max_iterations=5), ["--method", "tri", "--max-iterations", "5"]),
        (dict(outlier_px=-1.0), ["--outlier-px=-1"]),
    ],
)
def test_option_errors_are_the_cli_messages(demo, run_cli, tmp_path, kwargs, cli_args):
    with pytest.raises(acinonyx.AcinonyxError) as e:
        acinonyx.reconstruct(demo / "trial", **kwargs)
    cli = run_cli("reconstruct", demo / "trial", "--out", tmp_path / "out", *cli_args, check=False)
    assert cli.returncode == 1
    assert cli.stderr == f"error: {e.value}\n"
    assert not (tmp_path / "out").exists()


def test_missing_folder_is_the_cli_message(tmp_path, run_cli):
    with pytest.raises(acinonyx.AcinonyxError) as e:
        acinonyx.reconstruct(tmp_path / "nothing")
    cli = run_cli("reconstruct", tmp_path / "nothing", "--out", tmp_path / "out", check=False)
    assert cli.stderr == f"error: {e.value}\n"


def test_argument_types():
    with pytest.raises(acinonyx.AcinonyxError, match="method: unknown method `gauss`"):
        acinonyx.reconstruct(".", method="gauss")
    with pytest.raises(acinonyx.AcinonyxError, match="start: expected a frame number"):
        acinonyx.reconstruct(".", start="ten")
    with pytest.raises(TypeError):
        acinonyx.reconstruct(".", bogus=1)
    with pytest.raises(acinonyx.AcinonyxError, match="image_size"):
        acinonyx.reconstruct_arrays(np.zeros((1, 8, 20, 2)), [{}], fps=120, image_size=(10,))
    with pytest.raises(acinonyx.AcinonyxError, match=r"cameras\[0\]: missing K"):
        acinonyx.reconstruct_arrays(np.zeros((1, 8, 20, 2)), [{}], fps=120, image_size=(10, 10))
    with pytest.raises(acinonyx.AcinonyxError, match="cameras: expected a list of dicts"):
        acinonyx.reconstruct_arrays(np.zeros((1, 8, 20, 2)), {"K": 1}, fps=120, image_size=(10, 10))


def test_unsaved_prior_is_refused(data_dir):
    prior = acinonyx.train_prior(data_dir / "priors" / "dataset_full_pose.csv", restarts=1)
    with pytest.raises(acinonyx.AcinonyxError, match="has not been saved"):
        acinonyx.reconstruct(".", prior=prior)
