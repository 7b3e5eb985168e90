"""Refuse a ``torch.export`` archive (``.pt2``) that would run code when it is read or called.

``torch.export.load`` unpickles payloads marked ``use_pickle`` and custom or opaque constants,
falls back to an unrestricted ``torch.load`` for sample inputs it cannot read safely, parses
shape expressions with ``sympy.sympify`` (``eval``), ``exec``s the guards' code when the module
is built, and calls whatever attribute of ``torch`` a graph node names. A program written by
:func:`~embodyrl.modules.export.save_exported` needs none of that beyond plain tensors, aten
operators, sympy shape expressions and input-size guards, so :func:`check_program_archive`
accepts exactly those and names the first thing it refuses. Compiled packages
(``*_aoti.pt2``) hold machine code: load only your own.
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch

__all__ = ["UnsafeProgramError", "check_program_archive"]

_MEMBERS = re.compile(
    r"(data/weights/(weight_\d+|model_weights_config\.json)"
    r"|data/constants/(tensor_\d+|model_constants_config\.json)"
    r"|models/model\.json|data/sample_inputs/model\.pt"
    r"|archive_format|archive_version|byteorder|\.data/version|\.data/serialization_id)"
)
_TARGET = re.compile(
    r"(?!.*__)torch\.ops\.aten\.\w+\.\w+"
    r"|_operator\.(getitem|add|sub|mul|floordiv|truediv|mod|neg|pow|eq|ne|lt|le|gt|ge)"
)
_SIZE = r"(L\['\w+'\](\[\d+\])*\.size\(\)\[\d+\]|-?\d+)"
_GUARD = re.compile(rf"{_SIZE} (==|!=|<=|>=|<|>) {_SIZE}")
_SYMBOL = re.compile(r"[a-z]+\d+")
#: The names a shape expression may use: sympy's and torch's integer functions.
_EXPR_NAMES = frozenset((
    "Symbol", "Integer", "Rational", "Float", "Add", "Mul", "Pow", "Min", "Max", "Abs",
    "Eq", "Ne", "Lt", "Le", "Gt", "Ge", "And", "Or", "Not", "FloorDiv", "ModularIndexing",
    "Where", "PythonMod", "Mod", "CleanDiv", "CeilToInt", "FloorToInt", "CeilDiv",
    "PowByNatural", "IntTrueDiv", "FloatTrueDiv", "TruncToInt", "ToFloat",
    "positive", "integer", "True", "False",
))  # fmt: skip
_CUSTOM_KEYS = ("as_custom_obj", "custom_obj", "custom_obj_values", "class_fqn")


class UnsafeProgramError(ValueError):
    """The archive holds something that reading or calling it would run as code."""


def check_program_archive(path: str | Path) -> None:
    """Raise :class:`UnsafeProgramError` (naming the file and the entry) unless ``path`` is
    a ``.pt2`` archive of plain tensors and an aten graph, as ``save_exported`` writes."""
    path = Path(path)
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as e:
        raise UnsafeProgramError(f"{path}: not a torch.export archive ({e})") from None
    with archive:
        prefix = _single_prefix(path, archive.namelist())
        for name in archive.namelist():
            if not _MEMBERS.fullmatch(name[len(prefix) :]):
                _refuse(path, f"member {name!r} (only tensors, configs and the graph)")

        def read(member: str) -> bytes:
            if prefix + member not in archive.namelist():
                _refuse(path, f"no {member!r} (not an archive save_exported writes)")
            return archive.read(prefix + member)

        for config in ("data/weights/model_weights_config.json",
                       "data/constants/model_constants_config.json"):  # fmt: skip
            _check_payloads(path, config, json.loads(read(config)))
        try:
            torch.load(io.BytesIO(read("data/sample_inputs/model.pt")), weights_only=True)
        except Exception as e:
            _refuse(path, f"sample inputs that only an unrestricted torch.load reads ({e})")
        _check_graph(path, json.loads(read("models/model.json")))


def _refuse(path: Path, what: str) -> None:
    raise UnsafeProgramError(f"{path}: refusing to load a program with {what}")


def _single_prefix(path: Path, names: list[str]) -> str:
    prefixes = {n.split("/", 1)[0] for n in names}
    if len(prefixes) != 1 or not names:
        _refuse(path, f"top-level folders {sorted(prefixes)} (one expected)")
    return prefixes.pop() + "/"


def _check_payloads(path: Path, config_name: str, config: dict[str, Any]) -> None:
    for fqn, payload in config.get("config", {}).items():
        if payload.get("use_pickle") is not False:
            _refuse(path, f"a pickled payload {fqn!r} in {config_name}")


def _walk(node: Any) -> Iterator[tuple[str, Any]]:
    if isinstance(node, dict):
        for key, value in node.items():
            yield key, value
            yield from _walk(value)
    elif isinstance(node, list):
        for value in node:
            yield from _walk(value)


def _check_graph(path: Path, model: dict[str, Any]) -> None:
    for guard in model.get("guards_code", []):
        if not _GUARD.fullmatch(guard):
            _refuse(path, f"guard code {guard!r} (only input-size comparisons)")
    for symbol in model.get("range_constraints", {}):
        if not _SYMBOL.fullmatch(symbol):
            _refuse(path, f"a range constraint on {symbol!r}")
    for key, value in _walk(model):  # the graph, its signature and every other entry
        if key == "target" and isinstance(value, str) and not _TARGET.fullmatch(value):
            _refuse(path, f"a call to {value!r} (only aten operators)")
        elif key == "expr_str" and not _is_shape_expression(value):
            _refuse(path, f"the shape expression {value!r}")
        elif key in _CUSTOM_KEYS and value:
            _refuse(path, f"a custom object ({key!r})")


def _is_shape_expression(text: Any) -> bool:
    if not isinstance(text, str):
        return False
    unquoted = re.sub(r"'[a-z]+\d+'", "0", text)
    if not re.fullmatch(r"[\w\s(),.=+\-*/]*", unquoted):
        return False
    return all(name in _EXPR_NAMES for name in re.findall(r"[A-Za-z_]\w*", unquoted))
