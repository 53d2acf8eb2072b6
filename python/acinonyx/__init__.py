"""acinonyx: markerless 3-D motion capture of animals, NumPy in and out.

The whole engine of the ``acinonyx`` command as a Python module: reconstruct a trial folder or 2-D
points held in arrays, train data-driven priors, evaluate against a reference, simulate the rotating
camera rig. Results are the command line's, bit for bit; solves run with the GIL released, so other
Python threads keep running; nothing is printed (pass ``progress=`` to follow a solve).

>>> import acinonyx
>>> rec = acinonyx.reconstruct("lily", start=80, end=179)       # doctest: +SKIP
>>> rec.positions.shape                                         # doctest: +SKIP
(100, 20, 3)
>>> rec.write("out/lily")                                       # doctest: +SKIP

Every error (a bad file, a bad argument, a solve that could not run) raises :class:`AcinonyxError`, a
``ValueError`` whose message is the one the command line prints.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

if TYPE_CHECKING:
    import numpy as np

from . import _native
from ._native import AcinonyxError, Prior, Reconstruction

__version__: str = _native.__version__

__all__ = [
    "AcinonyxError",
    "Prior",
    "Reconstruction",
    "evaluate",
    "reconstruct",
    "reconstruct_arrays",
    "skeleton",
    "track_sim",
    "train_prior",
]

PathLike = Union[str, "os.PathLike[str]"]
Progress = Callable[[int, int, float], Any]


def _prior_path(prior: Union[PathLike, Prior, None]) -> Optional[PathLike]:
    if isinstance(prior, Prior):
        if prior.path is None:
            raise AcinonyxError(
                "prior: this Prior has not been saved; call prior.save(path) first "
                "(the reconstruction records the prior file it used)"
            )
        return prior.path
    return prior


def _solve_options(*, prior: Union[PathLike, Prior, None], ground_sigma: Any, **given: Any) -> Dict[str, Any]:
    """The keyword arguments of a solve as the native module takes them (a saved Prior as its path, the
    ground σ's as "off", one float or two)."""
    given["prior"] = _prior_path(prior)
    if ground_sigma is None or isinstance(ground_sigma, str):
        given["ground_sigma"] = ground_sigma
    elif isinstance(ground_sigma, (int, float)):
        given["ground_sigma"] = float(ground_sigma)
    else:
        given["ground_sigma"] = tuple(float(v) for v in ground_sigma)
    return given


def reconstruct(
    trial_dir: PathLike,
    *,
    start: Optional[int] = None,
    end: Optional[int] = None,
    cameras: Optional[Union[Sequence[str], str]] = None,
    method: str = "fte",
    prior: Union[PathLike, Prior, None] = None,
    skeleton: Optional[str] = None,
    animal: Optional[str] = None,
    fps: Optional[float] = None,
    likelihood: float = 0.5,
    max_iterations: Optional[int] = None,
    outlier_px: Optional[float] = None,
    side_slip: Optional[float] = None,
    no_pose_prior: bool = False,
    no_motion_prior: bool = False,
    init_states: Optional[PathLike] = None,
    mono_depth: str = "trunk",
    mono_headings: Optional[bool] = None,
    ground_sigma: Union[str, float, Tuple[float, float], None] = None,
    contacts: Optional[PathLike] = None,
    ground_height: Optional[float] = None,
    physics_iterations: Optional[int] = None,
    stance_band: Optional[float] = None,
    grf_xy_max: Optional[float] = None,
    track: Optional[int] = None,
    calibration_units: str = "mm",
    refine_encoder: bool = False,
    encoder_sd_mrad: Optional[float] = None,
    encoder_accel_sd: Optional[float] = None,
    progress: Optional[Progress] = None,
) -> Reconstruction:
    """Reconstruct a trial folder, as ``acinonyx reconstruct TRIAL`` does.

    The trial folder holds metadata.json (optional), extrinsic_calib/ (here or in a parent folder) and
    dlc/ (DeepLabCut .h5 or .csv per camera) or points2d/ (``frame,marker,x,y[,likelihood]`` per camera).
    Call :meth:`Reconstruction.write` for the command line's output files.

    Args:
        trial_dir: the trial folder.
        start, end: first and last video frame (inclusive); default the frames with data.
        cameras: camera names to use (one = monocular), a list or ``"cam1,cam3"``; default all.
        method: ``"fte"`` (full trajectory estimation), ``"tri"`` (AcinoSet's pairwise triangulation) or
            ``"physics"`` (the FTE solution, then contacts and the physics stage).
        prior: a prior file (``acinonyx prior train``, :func:`train_prior`) or a saved :class:`Prior`.
        skeleton: ``"acinoset"``, ``"cheetah-24"`` or a .toml/.json skeleton file; default
            metadata.json's, else acinoset.
        animal: animal whose link parameters cheetah-24 uses; default metadata.json's.
        fps: frame rate (Hz) when metadata.json has none.
        likelihood: points at or below this DeepLabCut likelihood are ignored.
        max_iterations: the solve's iteration cap (default 500, a safety cap: solves stop on
            convergence well before it).
        outlier_px: for points without likelihood: after a first solve, drop those reprojecting farther
            (px) and solve again.
        side_slip: with one camera, σ (m/s) of the no-side-slip term; 0 = off; default 1.
        no_pose_prior, no_motion_prior: with a prior, leave that term out.
        init_states: warm start from a states.csv instead of the data-driven initialisation.
        mono_depth: with one camera, the apparent lengths that place the initialisation in depth:
            ``"trunk"`` (default) or ``"segments"`` (every rigid segment).
        mono_headings: with one camera, solve a few iterations from every start of the
            initialisation (the image motion's path, its mirror image, the paths at the depths of
            eight headings around the line of sight) and go on from the lowest objective; ``None`` (default): on without a
            prior, off with one unless that one start's solve stops at the iteration cap.
        ground_sigma: with one camera, the ground term on the ground plane: ``below`` (a floor: σ in m
            of a foot below the plane, free above it), ``(below, above)`` (also the lowest foot pulled
            onto the plane) or ``"off"``; ``None`` (default): the floor with σ 0.02 m.
        contacts: ``method="physics"``: a contact schedule (the paper's contact JSON) instead of
            detecting it.
        ground_height: ``method="physics"``: the ground plane's height (m); default metadata.json's,
            else estimated from the kinematic solution's feet.
        physics_iterations: ``method="physics"``: the physics solve's iteration cap.
        stance_band: ``method="physics"``: a foot in stance stays within this height (m) of the
            ground plane; default 0.10 (the monocular paper's; its force-plate runs used 0.03).
        grf_xy_max: ``method="physics"``: the largest horizontal force (body weights) along each
            direction of the friction pyramid; default 5 (the monocular paper's; its force-plate runs 3).
        track: the track of SLEAP analysis files to read (default 0, the first).
        calibration_units: the unit of a calibration.toml's translations: ``"mm"`` (Anipose, the
            default) or ``"m"`` (Pose2Sim).
        refine_encoder: rotating cameras (encoder/<camera>.csv): each frame's encoder angle becomes
            an unknown, tied to the logged angle (σ ``encoder_sd_mrad``, mrad) and smoothed by a
            constant-acceleration model (σ ``encoder_accel_sd``, rad/s²); defaults as the command's.
        progress: called as ``progress(iteration, max_iterations, cost)`` after every solver iteration
            (with the GIL held); an exception it raises is raised when the solve returns.

    Raises:
        AcinonyxError: bad files or arguments, or a solve that could not run.
    """
    options = _solve_options(
        start=start,
        end=end,
        cameras=cameras,
        method=method,
        prior=prior,
        skeleton=skeleton,
        animal=animal,
        fps=fps,
        likelihood=likelihood,
        max_iterations=max_iterations,
        outlier_px=outlier_px,
        side_slip=side_slip,
        no_pose_prior=no_pose_prior,
        no_motion_prior=no_motion_prior,
        init_states=init_states,
        mono_depth=mono_depth,
        mono_headings=mono_headings,
        ground_sigma=ground_sigma,
        contacts=contacts,
        ground_height=ground_height,
        physics_iterations=physics_iterations,
        stance_band=stance_band,
        grf_xy_max=grf_xy_max,
        track=track,
        calibration_units=calibration_units,
        refine_encoder=refine_encoder,
        encoder_sd_mrad=encoder_sd_mrad,
        encoder_accel_sd=encoder_accel_sd,
    )
    return _native.reconstruct(os.fspath(trial_dir), options, progress)


def _matrix(value: Any, shape: Tuple[int, ...], what: str) -> "np.ndarray":
    import numpy as np  # imported where arrays come in: `import acinonyx` stays light

    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise AcinonyxError(f"{what}: expected numbers of shape {shape} ({e})") from None
    if a.shape != shape:
        raise AcinonyxError(f"{what}: expected shape {shape}, got {a.shape}")
    return a


def _camera(i: int, cam: Mapping[str, Any], n_frames: int) -> tuple:
    import numpy as np

    if not isinstance(cam, Mapping):
        raise AcinonyxError(f"cameras[{i}]: expected a dict with K, R, t (and distortion), got {type(cam).__name__}")
    known = {"name", "K", "distortion", "d", "model", "R", "t"}
    unknown = set(cam) - known
    if unknown:
        raise AcinonyxError(f"cameras[{i}]: unknown keys {sorted(unknown)} (expected {sorted(known)})")
    for key in ("K", "R", "t"):
        if key not in cam:
            raise AcinonyxError(f"cameras[{i}]: missing {key}")
    k = _matrix(cam["K"], (3, 3), f"cameras[{i}].K")
    d = cam.get("distortion", cam.get("d", ()))
    try:
        d = np.asarray(d, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as e:
        raise AcinonyxError(f"cameras[{i}].distortion: expected coefficients ({e})") from None
    try:
        r = np.asarray(cam["R"], dtype=np.float64)
        t = np.asarray(cam["t"], dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise AcinonyxError(f"cameras[{i}]: R and t must be numbers ({e})") from None
    per_frame = r.ndim == 3
    if per_frame:
        r = _matrix(r, (n_frames, 3, 3), f"cameras[{i}].R (per frame)")
        t = _matrix(t, (n_frames, 3), f"cameras[{i}].t (per frame)")
    else:
        r = _matrix(r, (3, 3), f"cameras[{i}].R")
        t = _matrix(t.reshape(-1) if t.size == 3 else t, (3,), f"cameras[{i}].t")
    name = cam.get("name")
    return (
        None if name is None else str(name),
        k.reshape(-1).tolist(),
        d.tolist(),
        str(cam.get("model", "auto")),
        r.reshape(-1).tolist(),
        t.reshape(-1).tolist(),
        per_frame,
    )


def reconstruct_arrays(
    points: Any,
    cameras: Sequence[Mapping[str, Any]],
    *,
    fps: float,
    image_size: Tuple[int, int],
    skeleton: str = "cheetah-24",
    animal: Optional[str] = None,
    markers: Optional[Sequence[str]] = None,
    likelihood: Any = None,
    likelihood_threshold: float = 0.5,
    first_frame: int = 0,
    ground_plane_height: Optional[float] = None,
    start: Optional[int] = None,
    end: Optional[int] = None,
    method: str = "fte",
    prior: Union[PathLike, Prior, None] = None,
    max_iterations: Optional[int] = None,
    outlier_px: Optional[float] = None,
    side_slip: Optional[float] = None,
    no_pose_prior: bool = False,
    no_motion_prior: bool = False,
    init_states: Optional[PathLike] = None,
    mono_depth: str = "trunk",
    mono_headings: Optional[bool] = None,
    ground_sigma: Union[str, float, Tuple[float, float], None] = None,
    contacts: Optional[PathLike] = None,
    ground_height: Optional[float] = None,
    physics_iterations: Optional[int] = None,
    stance_band: Optional[float] = None,
    grf_xy_max: Optional[float] = None,
    progress: Optional[Progress] = None,
) -> Reconstruction:
    """Reconstruct 2-D points held in arrays: the same solve as :func:`reconstruct` on a folder holding
    the same numbers.

    Args:
        points: float array, cameras × frames × markers × 2 (x, y in pixels of the raw, distorted
            image; NaN = missing).
        cameras: one dict per camera (the points' first axis): ``K`` (3 × 3), ``distortion``
            (coefficients; fisheye k1..k4 or rad-tan k1, k2, p1, p2[, k3]; none = pinhole), ``model``
            (``"auto"``: 4 coefficients fisheye, 5 rad-tan; or ``"fisheye"``, ``"radtan"``, ``"none"``),
            ``R`` (3 × 3) and ``t`` (3) mapping world to camera (``X_cam = R·X_world + t``), or per frame
            ``R`` frames × 3 × 3 and ``t`` frames × 3 for a moving camera; optional ``name``.
        fps: frame rate (Hz).
        image_size: (width, height) in pixels of every camera.
        skeleton, animal: as for :func:`reconstruct` (default cheetah-24).
        markers: names of the points' third axis; default the skeleton's markers in order.
        likelihood: optional array cameras × frames × markers (DeepLabCut likelihoods; NaN = unknown).
        likelihood_threshold: points whose likelihood is at or below it are ignored.
        first_frame: video frame number of the points' first frame.
        ground_plane_height: height of the ground plane (m); default 0.
        start, end, method, prior, max_iterations, outlier_px, side_slip, no_pose_prior,
        no_motion_prior, init_states, mono_depth, mono_headings, ground_sigma, contacts, ground_height,
        physics_iterations, stance_band, grf_xy_max, progress: as for :func:`reconstruct`.

    Raises:
        AcinonyxError: arrays of the wrong shape, non-finite calibrations, points far outside the
            image, an unknown skeleton, or a solve that could not run.
    """
    import numpy as np

    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise AcinonyxError(f"points: expected a float array cameras × frames × markers × 2 ({e})") from None
    try:
        size = (int(image_size[0]), int(image_size[1]))
        if len(image_size) != 2 or min(size) <= 0:
            raise ValueError
    except (TypeError, ValueError, IndexError, OverflowError):
        raise AcinonyxError(f"image_size: expected (width, height) in pixels, got {image_size!r}") from None
    if isinstance(cameras, Mapping) or not isinstance(cameras, Sequence):
        raise AcinonyxError("cameras: expected a list of dicts, one per camera")
    n_frames = pts.shape[1] if pts.ndim == 4 else 0
    cams = [_camera(i, c, n_frames) for i, c in enumerate(cameras)]
    lik = None
    if likelihood is not None:
        try:
            lik = np.asarray(likelihood, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise AcinonyxError(f"likelihood: expected a float array cameras × frames × markers ({e})") from None
    options = _solve_options(
        start=start,
        end=end,
        method=method,
        prior=prior,
        skeleton=skeleton,
        animal=animal,
        likelihood=likelihood_threshold,
        max_iterations=max_iterations,
        outlier_px=outlier_px,
        side_slip=side_slip,
        no_pose_prior=no_pose_prior,
        no_motion_prior=no_motion_prior,
        init_states=init_states,
        mono_depth=mono_depth,
        mono_headings=mono_headings,
        ground_sigma=ground_sigma,
        contacts=contacts,
        ground_height=ground_height,
        physics_iterations=physics_iterations,
        stance_band=stance_band,
        grf_xy_max=grf_xy_max,
    )
    return _native.reconstruct_arrays(
        pts,
        cams,
        None if markers is None else [str(m) for m in markers],
        float(fps),
        lik,
        size,
        int(first_frame),
        ground_plane_height,
        options,
        progress,
    )


def train_prior(
    data: PathLike,
    *,
    components: int = 5,
    window: int = 4,
    select: bool = False,
    method: str = "lasso",
    alpha: float = 1e-2,
    motion_frame: str = "heading",
    seed: int = 42,
    restarts: int = 4,
    coordinates: str = "auto",
) -> Prior:
    """Train a prior (GMM pose prior and linear motion prior), as ``acinonyx prior train`` does.

    Args:
        data: a pose-dataset CSV (``segment,frame,<28 coordinates>…``) or a folder whose states.csv
            files are one segment each.
        components: GMM components K (ignored with ``select``).
        window: motion window, past frames (ignored with ``select``).
        select: choose K and the window (1..=8 each) by 5-fold cross-validation over segments.
        method: motion regression, ``"lasso"`` or ``"ols"``.
        alpha: Lasso penalty.
        motion_frame: ``"absolute"`` (the paper's world coordinates) or ``"heading"``.
        seed: k-means++ seed.
        restarts: EM restarts (best log-likelihood kept).
        coordinates: ``"auto"``, ``"paper"`` (the paper's reduced coordinates, converted) or
            ``"skeleton"`` (cheetah-24's own).

    Returns:
        The :class:`Prior`; ``prior.save(path)`` writes the file ``reconstruct(prior=...)`` reads.
    """
    options = dict(
        components=components,
        window=window,
        select=select,
        method=method,
        alpha=alpha,
        motion_frame=motion_frame,
        seed=seed,
        restarts=restarts,
        coordinates=coordinates,
    )
    return _native.train_prior(os.fspath(data), options)


def evaluate(
    reference: PathLike,
    estimate: PathLike,
    *,
    animal: Optional[str] = None,
    fps: Optional[float] = None,
    skeleton: Optional[str] = None,
) -> Dict[str, Any]:
    """Compare an estimate with a reference trajectory (MPE, MPJPE, CVE, … as the monocular paper codes
    them): the dict ``acinonyx evaluate --json`` prints.

    Args:
        reference: a paper-style JSON (e.g. ``reference/gt_multiview.json``), a reconstruction output
            folder or a positions CSV.
        estimate: a reconstruction output folder (see :meth:`Reconstruction.write`), a paper-style JSON
            or a positions CSV.
        animal: animal whose link parameters define the centre of mass.
        fps: frame rate (Hz) for the COM velocity, overriding the files.
        skeleton: skeleton of the estimate's states.csv.
    """
    options = dict(animal=animal, fps=fps, skeleton=skeleton)
    return _native.evaluate(os.fspath(reference), os.fspath(estimate), options)


def track_sim(**options: Any) -> Dict[str, Any]:
    """Simulate the rotating-camera rig in closed loop, as ``acinonyx track-sim`` does, and return
    summary.json's contents.

    Keyword arguments are the command's options with underscores (``scenario="cheetah-25ms-10m"``,
    ``controller="best"``, ``latency_ms=100``, ``miss_rate=0.3``, ``seed=1``, ``oracle="entry"``,
    ``plant_gain=19.5``, …; ``True`` for a flag). With ``out=DIR`` the command's files are written there
    too (and with ``write_logs=True`` the rig-format logs).
    """
    return _native.track_sim(options)


def skeleton(name: str, animal: Optional[str] = None) -> Dict[str, Any]:
    """A skeleton (``"acinoset"``, ``"cheetah-24"`` or a .toml/.json file) as a dict in the documented
    skeleton file format's layout (what ``acinonyx skeleton NAME`` prints as TOML).

    Args:
        name: built-in name or skeleton file.
        animal: animal whose link parameters cheetah-24 uses.
    """
    return _native.skeleton(os.fspath(name), animal)
