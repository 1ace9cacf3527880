"""A ``torch.utils.data.Dataset`` over :func:`jalmtp.features`.

torch is optional for the rest of the package and is imported here only when a
:class:`FeatureDataset` is made, so ``import jalmtp`` works without it.
"""

from __future__ import annotations

import os
from typing import Any, Dict, List, Optional, Sequence, Union

from . import _jalmtp

# Keys of `jalmtp.features` that are not tensors (kept as Python lists per sample).
_NON_TENSOR = ("scenario_ids", "track_ids", "skipped")


def _torch() -> Any:
    try:
        import torch  # noqa: PLC0415 - lazy on purpose
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "jalmtp.torch needs PyTorch: pip install torch (the rest of jalmtp works without it)"
        ) from e
    return torch


_WITH_BASE: Dict[type, type] = {}


def _with_torch_base(cls: type) -> type:
    """``cls`` with ``torch.utils.data.Dataset`` as a second base (made once per class)."""
    base = _torch().utils.data.Dataset
    if issubclass(cls, base):
        return cls
    if cls not in _WITH_BASE:
        _WITH_BASE[cls] = type(cls.__name__, (cls, base), {"__module__": cls.__module__})
    return _WITH_BASE[cls]


class FeatureDataset:
    """The JAL-MTP input features of each scenario of a dataset, as torch tensors.

    ``ds[i]`` is a dict of tensors without the batch axis (``history`` ``[T_p, 2]``,
    ``lanes`` ``[N, H, 2]``, ...; see :func:`jalmtp.features`) plus ``scenario_id`` and
    ``track_id`` strings, so torch's default collate stacks them into exactly the batch
    :func:`jalmtp.features` returns. ``DataLoader`` fetches whole batches through
    ``__getitems__`` (torch >= 2.0), one parallel Rust call per batch.

    ``data``: a :class:`jalmtp.Dataset` or a dataset path; ``config``: feature config fields
    (dict), as for :func:`jalmtp.features`. A scenario whose features fail raises
    :class:`jalmtp.JalmtpError` naming it.
    """

    def __new__(cls, *args: Any, **kwargs: Any) -> "FeatureDataset":
        # Subclass torch's Dataset on first use, so importing this module needs no torch.
        return object.__new__(_with_torch_base(cls))

    def __init__(
        self,
        data: Union["_jalmtp.Dataset", str, "os.PathLike[str]"],
        config: Optional[Dict[str, Any]] = None,
    ) -> None:
        self.dataset = data if isinstance(data, _jalmtp.Dataset) else _jalmtp.Dataset(data)
        self.config = config

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, index: int) -> Dict[str, Any]:
        return self.__getitems__([index])[0]

    def __getitems__(self, indices: Sequence[int]) -> List[Dict[str, Any]]:
        torch = _torch()
        batch = _jalmtp.features(self.dataset, indices=list(indices), config=self.config)
        tensors = {
            k: torch.from_numpy(v) for k, v in batch.items() if k not in _NON_TENSOR
        }
        out = []
        for j in range(len(batch["scenario_ids"])):
            sample = {k: t[j] for k, t in tensors.items()}
            sample["scenario_id"] = batch["scenario_ids"][j]
            sample["track_id"] = batch["track_ids"][j]
            out.append(sample)
        return out
