"""Memory-mapped split folders read and written without tensordict's loader: no pickle, no
resizing, every file checked against its metadata before use.

A split folder holds ``meta.json`` and one ``<key>.memmap`` per row key, in the layout of
tensordict's ``TensorDict.memmap`` (``TensorDict.load_memmap`` still reads it). tensordict's
loader unpickles non-tensor entries (``other.pickle``, which can run code) and zero-fills a
short file back to its size, rewriting it; :func:`open_split` instead refuses any pickle file
and any entry that is not a plain tensor, and checks each file's size, dtype and shape
against ``meta.json`` (and against what the caller expects) before mapping it, read-only
unless asked to write. Every problem is one ``ValueError`` naming the file and what was
expected.
"""

from __future__ import annotations

import errno
import json
import os
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from embodyrl.io import atomic_write, read_json

__all__ = ["META", "create_split", "nbytes", "open_split", "preallocate"]

META = "meta.json"
_DTYPES = {"torch.float32": torch.float32, "torch.int64": torch.int64}
_NUMPY = {torch.float32: np.float32, torch.int64: np.int64}
#: (per-row shape, dtype) by key; None in a shape: any size (checked by the caller).
Shapes = Mapping[str, tuple[tuple[int | None, ...], torch.dtype]]


def nbytes(shape, dtype: torch.dtype) -> int:
    """Bytes of an array of ``shape`` and ``dtype``."""
    return int(np.prod(shape, dtype=np.int64)) * torch.empty((), dtype=dtype).element_size()


def _meta_entry(shape: tuple[int, ...], dtype: torch.dtype) -> dict:
    return {"device": "cpu", "shape": list(shape), "dtype": str(dtype), "is_nested": False}


def create_split(path: str | os.PathLike, shapes: Shapes, rows: int) -> None:
    """Create an all-zero split folder of ``rows`` rows (sparse files, ``meta.json`` last)."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    meta: dict = {}
    for key, (shape, dtype) in shapes.items():
        full = (rows, *shape)
        with (path / f"{key}.memmap").open("wb") as f:
            f.truncate(nbytes(full, dtype))
        meta[key] = _meta_entry(full, dtype)
    meta.update(shape=[rows], device="cpu", _type="<class 'tensordict._td.TensorDict'>")
    atomic_write(path / META, json.dumps(meta))


def _check_entry(path: Path, key: str, entry, rows: int, expected) -> tuple[tuple, torch.dtype]:
    meta = path / META
    if not isinstance(entry, Mapping) or set(entry) - {"device", "shape", "dtype", "is_nested"}:
        raise ValueError(f"{meta}: entry {key!r} is not a plain tensor ({entry!r}); refused")
    dtype = _DTYPES.get(entry.get("dtype"))
    shape = entry.get("shape")
    want_shape, want_dtype = expected
    if dtype != want_dtype or entry.get("is_nested"):
        raise ValueError(
            f"{path / (key + '.memmap')}: dtype {entry.get('dtype')!r} in {meta}, expected "
            f"{want_dtype}"
        )
    ok = (
        isinstance(shape, list)
        and len(shape) == 1 + len(want_shape)
        and all(isinstance(n, int) and n >= 0 for n in shape)
        and shape[0] == rows
        and all(w is None or n == w for n, w in zip(shape[1:], want_shape, strict=True))
    )
    if not ok:
        want = [rows, *("*" if w is None else w for w in want_shape)]
        raise ValueError(f"{path / (key + '.memmap')}: shape {shape} in {meta}, expected {want}")
    return tuple(shape), dtype


def open_split(
    path: str | os.PathLike, shapes: Shapes, rows: int, *, writable: bool = False
) -> TensorDict:
    """The split folder ``path`` as a TensorDict [rows] over memory maps, after every check
    (see the module docstring); read-only unless ``writable`` (which never resizes)."""
    path = Path(path)
    pickles = sorted(str(p) for p in path.rglob("*.pickle"))
    if pickles:
        raise ValueError(
            f"{path} holds pickle files {pickles}: a dataset is tensors only, and a pickle can "
            "run code when loaded; refused (nothing was loaded)"
        )
    meta = read_json(path / META, "the split's memmap metadata")
    entries = {k: v for k, v in meta.items() if k not in ("shape", "device", "_type")}
    if meta.get("shape") != [rows]:
        raise ValueError(
            f"{path / META}: {meta.get('shape')} rows, expected [{rows}]: the split was made "
            "with another size; use a new directory"
        )
    unknown, missing = sorted(set(entries) - set(shapes)), sorted(set(shapes) - set(entries))
    if unknown or missing:
        raise ValueError(
            f"{path / META}: keys {sorted(entries)}, expected {sorted(shapes)} "
            f"(unknown {unknown}, missing {missing})"
        )
    out = {}
    for key in shapes:
        shape, dtype = _check_entry(path, key, entries[key], rows, shapes[key])
        file = path / f"{key}.memmap"
        if not file.is_file():
            raise ValueError(f"{file} is missing: {path / META} lists {key!r} of shape {shape}")
        size, expected = file.stat().st_size, nbytes(shape, dtype)
        if size != expected:
            raise ValueError(
                f"{file} holds {size} bytes, expected {expected} ({shape} x {dtype}): the file "
                "is truncated or damaged; collect the dataset again"
            )
        if expected == 0:
            out[key] = torch.zeros(shape, dtype=dtype)
            continue
        array = np.memmap(file, dtype=_NUMPY[dtype], mode="r+" if writable else "r", shape=shape)
        out[key] = torch.from_numpy(array) if writable else _read_only_tensor(array)
    return TensorDict(out, batch_size=[rows])


def _read_only_tensor(array: np.ndarray) -> torch.Tensor:
    """A tensor over a read-only map (torch warns that it cannot be written: it is not)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return torch.from_numpy(array)


def preallocate(path: str | os.PathLike, byte_ranges: Mapping[str, list[tuple[int, int]]]):
    """Reserve disk blocks for ``{key: [(offset, length), ...]}`` of split folder ``path``,
    so writing them through the map cannot hit a full disk (a SIGBUS); a full disk is an
    ``OSError(ENOSPC)`` naming the folder, before anything is written."""
    path = Path(path)
    for key, ranges in byte_ranges.items():
        fd = os.open(path / f"{key}.memmap", os.O_RDWR)
        try:
            for offset, length in ranges:
                try:
                    os.posix_fallocate(fd, offset, length)
                except OSError as e:
                    if e.errno in (errno.EOPNOTSUPP, errno.EINVAL):
                        return  # no fallocate here: the caller's free-space check stands
                    raise OSError(
                        e.errno,
                        f"could not reserve {length / 2**20:.1f} MiB in {path} for "
                        f"{key}.memmap: {e.strerror} (nothing was written; finished "
                        "trajectories are kept; free some space and rerun)",
                    ) from None
        finally:
            os.close(fd)
