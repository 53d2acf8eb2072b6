"""Type stubs of the compiled module ``acinonyx._native`` (use the package ``acinonyx``)."""

import os
import pathlib
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

class AcinonyxError(ValueError):
    """An error of acinonyx, with the message the command line prints."""

class Reconstruction:
    """The result of ``reconstruct`` or ``reconstruct_arrays``."""

    @property
    def positions(self) -> npt.NDArray[np.float64]:
        """Marker positions, frames × markers × 3 (m, world frame; NaN where no point was placed)."""
    @property
    def markers(self) -> List[str]:
        """Marker names (the positions' second axis)."""
    @property
    def frames(self) -> npt.NDArray[np.int64]:
        """Video frame numbers (the positions' first axis)."""
    @property
    def cameras(self) -> List[str]:
        """Camera names."""
    @property
    def coordinates(self) -> List[str]:
        """Generalised coordinate names (the states' columns)."""
    @property
    def states(self) -> Optional[npt.NDArray[np.float64]]:
        """Generalised coordinates, frames × coordinates (FTE); None for ``method="tri"``."""
    @property
    def uncertainty(self) -> Optional[npt.NDArray[np.float64]]:
        """Position covariances [cxx, cxy, cxz, cyy, cyz, czz] (m²), frames × markers × 6; None if none."""
    @property
    def reprojection(self) -> Dict[str, npt.NDArray[Any]]:
        """Reprojection errors of the used observations: arrays ``camera``, ``marker`` (indices), ``px``."""
    @property
    def torques(self) -> Optional[Dict[str, Any]]:
        """Joint torques of ``method="physics"``, else None: ``frames`` (int64), ``names`` (one per motor
        axis), ``values`` (frames × names, N·m)."""
    @property
    def grf(self) -> Optional[Dict[str, Any]]:
        """Ground reaction forces of ``method="physics"``, else None: ``frames``, ``feet``, ``force``
        (frames × feet × 3, N, world frame), ``in_contact`` (frames × feet, bool)."""
    @property
    def com(self) -> Optional[Dict[str, npt.NDArray[np.float64]]]:
        """Centre of mass for a skeleton with inertias, else None: ``position`` (frames × 3, m),
        ``velocity`` (frames × 3, m/s; NaN in the last frame)."""
    @property
    def summary(self) -> Dict[str, Any]:
        """Everything summary.json holds."""
    def write(self, out_dir: Union[str, os.PathLike[str]], *, plots: bool = True) -> None:
        """Write the command line's output folder (all files or none)."""
    def to_pandas(self) -> Any:
        """The positions as a long pandas DataFrame (frame, marker, x, y, z). Needs pandas."""

class Prior:
    """A trained prior (GMM pose prior and linear motion prior)."""

    @staticmethod
    def load(path: Union[str, os.PathLike[str]]) -> "Prior":
        """Read and validate a prior file."""
    def save(self, path: Union[str, os.PathLike[str]]) -> None:
        """Write the prior file (atomically)."""
    @property
    def path(self) -> Optional[pathlib.Path]:
        """The file this prior was last loaded from or saved to."""
    def to_json(self) -> str:
        """The prior file's text."""
    @property
    def training(self) -> Dict[str, Any]:
        """How the prior was trained."""
    @property
    def metrics(self) -> Dict[str, Any]:
        """The fit's metrics."""

def reconstruct(
    trial_dir: str,
    options: Mapping[str, Any],
    progress: Optional[Callable[[int, int, float], Any]] = None,
) -> Reconstruction: ...
def reconstruct_arrays(
    points: npt.NDArray[np.float64],
    cameras: Sequence[Tuple[Optional[str], List[float], List[float], str, List[float], List[float], bool]],
    markers: Optional[List[str]],
    fps: float,
    likelihood: Optional[npt.NDArray[np.float64]],
    image_size: Tuple[int, int],
    first_frame: int,
    ground_plane_height: Optional[float],
    options: Mapping[str, Any],
    progress: Optional[Callable[[int, int, float], Any]] = None,
) -> Reconstruction: ...
def train_prior(data: str, options: Mapping[str, Any]) -> Prior: ...
def evaluate(reference: str, estimate: str, options: Mapping[str, Any]) -> Dict[str, Any]: ...
def track_sim(options: Mapping[str, Any]) -> Dict[str, Any]: ...
def skeleton(name: str, animal: Optional[str] = None) -> Dict[str, Any]: ...
