"""Type stubs of the Rust extension ``jalmtp._jalmtp`` (re-exported by ``jalmtp``)."""

import os
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, "os.PathLike[str]"]
Config = Union[Dict[str, Any], str, None]
Data = Union["Dataset", PathLike, "Scenario", Sequence["Scenario"]]
Predictions = Dict[str, Any]
Report = Dict[str, Any]

class JalmtpError(Exception):
    """An error from jalmtp's Rust code; the message names the file, scenario or field."""

class Scenario:
    """One scenario: tracks (arrays ``[A, T]``, NaN/False where not seen) and its map."""

    @property
    def id(self) -> str: ...
    @property
    def city(self) -> str: ...
    @property
    def num_observed(self) -> int: ...
    @property
    def num_timesteps(self) -> int: ...
    @property
    def focal_index(self) -> int: ...
    @property
    def focal_id(self) -> str: ...
    @property
    def track_ids(self) -> List[str]: ...
    @property
    def object_types(self) -> List[str]: ...
    @property
    def categories(self) -> npt.NDArray[np.int64]: ...
    @property
    def positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def velocities(self) -> npt.NDArray[np.float64]: ...
    @property
    def headings(self) -> npt.NDArray[np.float64]: ...
    @property
    def valid(self) -> npt.NDArray[np.bool_]: ...
    @property
    def observed(self) -> npt.NDArray[np.bool_]: ...
    @property
    def map_name(self) -> str: ...
    def lanes(self) -> List[Dict[str, Any]]: ...

class Dataset:
    """A dataset on disk, read lazily: ``len``, indexing and iteration load scenarios."""

    def __init__(self, path: PathLike, av1_map: Optional[PathLike] = None) -> None: ...
    def __len__(self) -> int: ...
    def __getitem__(self, index: int) -> Scenario: ...
    def __iter__(self) -> Iterator[Scenario]: ...
    @property
    def ids(self) -> List[str]: ...
    @property
    def scenario_paths(self) -> List[str]: ...
    @property
    def path(self) -> str: ...
    def load_many(self, indices: Optional[Sequence[int]] = None) -> List[Scenario]: ...

class Forecaster:
    """A trained JAL-MTP or LaneGCN model, or a baseline (cv, lane-cv, nn)."""

    @staticmethod
    def load(
        path: PathLike,
        selection: Optional[str] = None,
        temperature: Optional[float] = None,
        device: str = "cpu",
    ) -> "Forecaster":
        """A run folder, checkpoint folder or ``.safetensors`` file; ``selection`` one of
        k-medians, nms-clusters[:RADIUS], nms[:RADIUS], top-k, lane-first, lane-first-nms[:MIN_LANE_PROB:RADIUS]
        (``jalmtp predict --selection``)."""
    @staticmethod
    def pretrained(
        name: str = "pretrained",
        selection: Optional[str] = None,
        temperature: Optional[float] = None,
        device: str = "cpu",
    ) -> "Forecaster":
        """The weights compiled into the module (Argoverse 1 protocol; CC BY-NC-SA 4.0)."""
    @staticmethod
    def baseline(
        name: str,
        train: Optional[Union["Dataset", PathLike]] = None,
        k: Optional[int] = None,
        exclude_same_track: bool = False,
        protocol: Optional[str] = None,
    ) -> "Forecaster":
        """``"cv"``, ``"lane-cv"`` or ``"nn"`` (which needs ``train``), as ``jalmtp predict
        --model NAME`` builds them."""
    @property
    def max_k(self) -> int: ...
    @property
    def k(self) -> int:
        """Forecasts per scenario when ``predict`` is given no ``k``."""
    @property
    def horizon(self) -> Optional[int]:
        """Predicted steps; None for a baseline without a protocol (each scenario's own)."""
    @property
    def network(self) -> str:
        """``"jalmtp"``, ``"lanegcn"``, ``"cv"``, ``"lane-cv"`` or ``"nn"``."""
    @property
    def feature_config(self) -> Optional[Dict[str, Any]]: ...
    @property
    def config(self) -> Optional[Dict[str, Any]]: ...
    def predict(
        self, data: Data, indices: Optional[Sequence[int]] = None, k: Optional[int] = None
    ) -> Predictions:
        """``trajectories`` [N, k, T, 2] (map frame), ``probabilities`` [N, k], ids."""

def load_scenario(path: PathLike, av1_map: Optional[PathLike] = None) -> Scenario: ...
def features(
    data: Data,
    indices: Optional[Sequence[int]] = None,
    config: Config = None,
    skip_errors: bool = False,
) -> Dict[str, Any]:
    """The model's batched input tensors (float32, agent frame) plus ids and frames."""

def proposals(scenario: Scenario, config: Config = None) -> Dict[str, Any]: ...
def default_feature_config() -> Dict[str, Any]: ...
def evaluate(
    data: Union[Dataset, PathLike],
    predictions: Union[PathLike, Predictions],
    k: int = 6,
    miss_threshold: float = 2.0,
    horizon: Optional[int] = None,
    horizon_step: int = 10,
) -> Report: ...
def metrics(
    forecasts: npt.ArrayLike,
    probabilities: npt.ArrayLike,
    ground_truth: npt.ArrayLike,
    miss_threshold: float = 2.0,
    horizon: Optional[int] = None,
    horizon_step: int = 10,
) -> Report: ...
def simulate(
    out: PathLike,
    scenarios: int,
    seed: int = 0,
    preset: Optional[str] = None,
    config: Config = None,
    map: Optional[PathLike] = None,
) -> Dict[str, int]: ...
def plot_scene(
    scenario: Scenario,
    path: PathLike,
    predictions: Union[Predictions, Tuple[npt.ArrayLike, npt.ArrayLike], None] = None,
    proposals: bool = True,
    width: int = 900,
    height: int = 900,
) -> None: ...
