"""A ``.pt2`` archive that would run code when read or called is refused before torch reads
it (each tampered archive below runs its code under a plain ``torch.export.load``); the
programs ``save_exported`` writes load."""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path

import pytest
import torch
from torch import nn

from embodyrl.modules.export import load_exported, save_exported
from embodyrl.modules.program_check import UnsafeProgramError, check_program_archive


class _Marker:
    """Unpickling it creates the file at ``path``: proof that code ran."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


class _Pair(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.linear = nn.Linear(3, 2)

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        return self.linear(x) + y


@pytest.fixture(scope="module")
def program(tmp_path_factory) -> Path:
    x, y = torch.randn(4, 3), torch.randn(4, 2)
    batch = torch.export.Dim("batch", min=1, max=64)
    exported = torch.export.export(_Pair(), (x, y), dynamic_shapes=({0: batch}, {0: batch}))
    return save_exported(exported, tmp_path_factory.mktemp("pt2") / "pair.pt2")


def _rewrite(src: Path, dst: Path, edit) -> Path:
    """Copy the archive, passing each member's (name, bytes) through ``edit``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            for new_name, data in edit(name, zin.read(name)):
                zout.writestr(new_name, data)
    return dst


def _edit_json(suffix: str, change):
    def edit(name, data):
        if name.endswith(suffix):
            doc = json.loads(data)
            change(doc)
            data = json.dumps(doc).encode()
        return [(name, data)]

    return edit


def test_the_programs_save_exported_writes_load_and_agree(program):
    check_program_archive(program)
    x, y = torch.randn(5, 3), torch.randn(5, 2)
    assert load_exported(program)(x, y).shape == (5, 2)


def _pickled_weight(marker):
    def change(doc):
        next(iter(doc["config"].values()))["use_pickle"] = True

    def edit(name, data):
        if name.endswith("weights/weight_0"):
            return [(name, pickle.dumps(_Marker(str(marker))))]
        return _edit_json("model_weights_config.json", change)(name, data)

    return edit


def _touch(marker) -> str:
    return f"__import__('pathlib').Path({str(marker)!r}).touch()"


def _guard(marker):
    def change(doc):
        doc["guards_code"].append(_touch(marker) + " == 0")

    return _edit_json("models/model.json", change)


def _target(doc):
    doc["graph_module"]["graph"]["nodes"][0]["target"] = "torch.os.system"


def _expression(marker):
    def change(doc):
        for value in _walk_dicts(doc):
            if "expr_str" in value:
                value["expr_str"] = _touch(marker)
                return
        raise AssertionError("the test program has no shape expression")

    return _edit_json("models/model.json", change)


def _walk_dicts(node):
    if isinstance(node, dict):
        yield node
        for v in node.values():
            yield from _walk_dicts(v)
    elif isinstance(node, list):
        for v in node:
            yield from _walk_dicts(v)


@pytest.mark.parametrize(
    "tamper, words",
    [
        ("pickled_weight", "a pickled payload"),
        ("guard", "guard code \"__import__('pathlib')"),
        ("target", "a call to 'torch.os.system'"),
        ("expression", "the shape expression \"__import__('pathlib')"),
        ("extra_member", "member 'pair/data/constants/custom_obj_0'"),
        ("missing_member", "no 'data/sample_inputs/model.pt'"),
    ],
)
def test_an_archive_that_would_run_code_is_refused_before_torch_reads_it(
    program, tmp_path, tamper, words
):
    marker = tmp_path / "code_ran"
    edits = {
        "pickled_weight": _pickled_weight(marker),
        "guard": _guard(marker),
        "target": _edit_json("models/model.json", _target),
        "expression": _expression(marker),
        "extra_member": lambda name, data: (
            [(name, data)]
            + (
                [("pair/data/constants/custom_obj_0", pickle.dumps(_Marker(str(marker))))]
                if name.endswith("archive_format")
                else []
            )
        ),  # fmt: skip
        "missing_member": lambda name, data: (
            [] if name.endswith("sample_inputs/model.pt") else [(name, data)]
        ),
    }
    bad = _rewrite(program, tmp_path / "bad.pt2", edits[tamper])
    with pytest.raises(UnsafeProgramError, match="refusing to load") as e:
        load_exported(bad)
    assert words in str(e.value) and str(bad) in str(e.value)
    assert not marker.exists()


def test_a_file_that_is_not_an_archive_is_refused(tmp_path):
    (tmp_path / "x.pt2").write_bytes(b"not a zip")
    with pytest.raises(UnsafeProgramError, match="not a torch.export archive"):
        load_exported(tmp_path / "x.pt2")
