"""skeleton, evaluate, track_sim, train_prior: the command line's results as dicts and objects."""

import json

import pytest

import acinonyx
from conftest import without_timings


def test_skeleton():
    s = acinonyx.skeleton("cheetah-24", animal="jules")
    assert s["name"] == "cheetah-24"
    a = acinonyx.skeleton("acinoset")
    assert a["name"] == "acinoset"
    rec_markers = [m["name"] for m in a["markers"]]
    assert len(rec_markers) == 20
    with pytest.raises(acinonyx.AcinonyxError, match="animal"):
        acinonyx.skeleton("cheetah-24", animal="garfield")


def test_evaluate_equals_cli(demo, run_cli):
    ref, est = demo / "trial" / "truth_positions.csv", demo / "fte"
    report = acinonyx.evaluate(ref, est)
    cli = json.loads(run_cli("evaluate", "--reference", ref, "--estimate", est, "--json").stdout)
    assert report == cli
    assert report["mpe_mm"] > 0
    with pytest.raises(acinonyx.AcinonyxError, match="positive frame rate"):
        acinonyx.evaluate(ref, est, fps=-1)
    with pytest.raises(acinonyx.AcinonyxError, match="reading the reference"):
        acinonyx.evaluate(demo / "nothing.csv", est)


def test_track_sim_equals_cli(run_cli, tmp_path):
    opts = dict(scenario="cheetah-25ms-8m", controller="best", latency_ms=50, miss_rate=0.2, seed=3)
    summary = acinonyx.track_sim(**opts)
    args = [a for k, v in opts.items() for a in (f"--{k.replace('_', '-')}", v)]
    run_cli("track-sim", *args, "--out", tmp_path / "cli")
    assert summary == json.loads((tmp_path / "cli" / "summary.json").read_text())
    written = acinonyx.track_sim(**opts, out=tmp_path / "py")
    assert written == summary
    assert sorted(p.name for p in (tmp_path / "py").iterdir()) == sorted(p.name for p in (tmp_path / "cli").iterdir())
    with pytest.raises(acinonyx.AcinonyxError, match="--bogus"):
        acinonyx.track_sim(bogus=1)
    with pytest.raises(acinonyx.AcinonyxError, match="miss-rate"):
        acinonyx.track_sim(miss_rate=2.0)


def test_train_prior_equals_cli(data_dir, run_cli, tmp_path):
    data = data_dir / "priors" / "dataset_full_pose.csv"
    prior = acinonyx.train_prior(data, components=3, window=2, restarts=1)
    assert prior.path is None
    prior.save(tmp_path / "py.json")
    assert str(prior.path) == str(tmp_path / "py.json")
    run_cli("prior", "train", "--data", data, "--out", tmp_path / "cli.json", "--components", 3, "--window", 2,
            "--restarts", 1)
    py, cli = (json.loads((tmp_path / f).read_text()) for f in ("py.json", "cli.json"))
    assert without_timings(py) == without_timings(cli)
    assert prior.training["gmm"]["n_components"] == 3
    again = acinonyx.Prior.load(tmp_path / "py.json")
    assert again.to_json() == prior.to_json()


def test_reconstruct_with_prior_equals_cli(data_dir, run_cli, tmp_path):
    from conftest import assert_same_outputs

    data = data_dir / "priors" / "dataset_full_pose.csv"
    prior = acinonyx.train_prior(data, restarts=1)
    prior.save(tmp_path / "prior.json")
    trial = next(p for p in sorted((data_dir / "testset").iterdir()) if p.is_dir())
    meta = json.loads((trial / "metadata.json").read_text())
    cam = meta.get("monocular_camera") or meta["cameras"][0]
    run_cli("reconstruct", trial, "--cameras", cam, "--prior", tmp_path / "prior.json", "--out", tmp_path / "cli")
    rec = acinonyx.reconstruct(trial, cameras=[cam], prior=prior)
    rec.write(tmp_path / "py")
    assert_same_outputs(tmp_path / "cli", tmp_path / "py")
