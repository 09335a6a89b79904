"""Dataset folders (``meta.json`` + ``.npy``, the format ``ipp dataset``
writes) as numpy arrays."""

import os
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Dict, Optional, Union

import numpy as np

from . import _ipp

__all__ = ["Dataset", "load", "resolve"]


def resolve(path: Union[str, PathLike] = "datasets/intel-lab") -> Path:
    """The dataset folder ``path`` names, so that the shipped dataset is
    found from any working directory, and nothing is downloaded: ``path``
    itself when it holds a ``meta.json``; else, for a relative path under
    ``datasets/`` (``datasets/intel-lab``, say), the same name in the folder
    the environment variable ``IPP_DATASETS`` names, then in the
    ``datasets/`` folder of the checkout the package was built from. A
    ``ValueError`` lists every place looked in.
    """
    p = Path(path)
    if (p / "meta.json").is_file() or p.is_absolute():
        return p
    parts = p.parts
    name = Path(*parts[1:]) if parts and parts[0] == "datasets" and len(parts) > 1 else p
    tried = [p]
    roots = [os.environ.get("IPP_DATASETS"), _ipp.SOURCE_DATASETS]
    for root in roots:
        if not root:
            continue
        candidate = Path(root) / name
        if (candidate / "meta.json").is_file():
            return candidate
        tried.append(candidate)
    raise ValueError(
        f"dataset {str(path)!r}: no meta.json in "
        + ", ".join(str(t) for t in tried)
        + " (set IPP_DATASETS to the folder that holds the dataset folders)"
    )


@dataclass(frozen=True)
class Dataset:
    """A dataset's fields and splits.

    ``temperature`` (and ``humidity`` when the dataset has it) has shape
    ``(n, ny, nx)``; ``temperature[k, y, x]`` is field ``k`` at cell
    ``(x, y)``. ``train`` and ``test`` are the default split's field ids
    (``split`` names it: ``"random"`` or ``"blocked"``); ``splits`` holds
    both kinds as ``{"random": {"train", "test"}, "blocked": {...}}``.
    ``sensors`` are the sensors' cell coordinates ``(x, y)``, shape
    ``(k, 2)`` (empty for synthetic data).
    """

    temperature: np.ndarray
    train: np.ndarray
    test: np.ndarray
    split: str
    splits: Dict[str, Dict[str, np.ndarray]]
    nx: int
    ny: int
    sensors: np.ndarray
    humidity: Optional[np.ndarray] = field(default=None)

    def fields(self, split: str = "train", kind: Optional[str] = None) -> np.ndarray:
        """The fields of ``split`` (``"train"`` or ``"test"``) of the split
        ``kind`` (default: the dataset's), shape ``(m, ny, nx)``."""
        if split not in ("train", "test"):
            raise ValueError(f"split: {split!r}, expected 'train' or 'test'")
        kind = self.split if kind is None else kind
        if kind not in self.splits:
            raise ValueError(f"kind: unknown variant `{kind}`, expected `random` or `blocked`")
        return self.temperature[self.splits[kind][split]]


def load(path: Union[str, PathLike] = "datasets/intel-lab") -> Dataset:
    """Reads the dataset folder at ``path``; its checksums are verified.

    >>> ds = load("datasets/intel-lab")      # doctest: +SKIP
    >>> ds.temperature.shape, len(ds.train)  # doctest: +SKIP
    ((240, 32, 32), 120)
    """
    d = _ipp.load_dataset(str(resolve(path)))
    return Dataset(
        temperature=d["temperature"],
        humidity=d.get("humidity"),
        train=d["train"],
        test=d["test"],
        split=d["split"],
        splits={"random": d["random_split"], "blocked": d["blocked_split"]},
        nx=d["nx"],
        ny=d["ny"],
        sensors=d["sensors"],
    )
