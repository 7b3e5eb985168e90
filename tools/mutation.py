"""Mutation score per module: mutmut, one module at a time, with only that module's tests.

``python tools/mutation.py [MODULE ...] [--smoke] [--list]``. The modules, the files (or
functions) each mutates and the tests each runs are ``[tool.embodyrl.mutation.*]`` in
pyproject.toml; ``[tool.mutmut]`` holds the settings they share. Each module gets its own
workspace ``runs/mutation/<module>/`` (a pyproject.toml holding its own ``[tool.mutmut]``,
links to the repository's folders) so that a mutant runs the module's tests only, never the
whole suite. Prints ``killed/total`` per module and the survivors, and writes them to
``runs/mutation/<module>/result.json``.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import functools
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "runs" / "mutation"
#: Repository entries a workspace does not link: mutmut copies the source and the tests itself.
NOT_LINKED = {".git", ".venv", "runs", "mutants", "embodyrl", "tests", "pyproject.toml"}
#: mutmut's exit codes (mutmut.stats.status_by_exit_code) counted as a kill.
KILLED = {1, 3, 36, -24, 24, 152, 255, -11, -9}


def modules() -> tuple[dict[str, dict], dict]:
    """(``[tool.embodyrl.mutation]``: module name -> files, functions, tests, smoke;
    ``[tool.mutmut]``: the settings every module shares)."""
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return data["tool"]["embodyrl"]["mutation"], data["tool"]["mutmut"]


def toml_value(value) -> str:
    """A TOML literal of a str, bool, number or list of str (json writes the same)."""
    return json.dumps(value)


def tests_at(rev: str | None, ws: Path) -> Path:
    """The tests folder to run: the working tree's, or the one committed at ``rev`` (to
    measure a score before a change to the tests)."""
    if rev is None:
        return ROOT / "tests"
    out = ws / f"tests_at_{rev}"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    archive = subprocess.run(["git", "archive", rev, "tests"], cwd=ROOT, capture_output=True)
    if archive.returncode:
        raise SystemExit(f"git archive {rev} tests failed: {archive.stderr.decode()}")
    subprocess.run(["tar", "-x", "-C", str(out)], input=archive.stdout, check=True)
    return out / "tests"


def workspace(name: str, spec: dict, base: dict, rev: str | None = None) -> Path:
    """A fresh ``runs/mutation/<name>/`` whose mutmut config mutates and tests ``spec`` only."""
    ws = WORK / name
    shutil.rmtree(ws / "mutants", ignore_errors=True)
    ws.mkdir(parents=True, exist_ok=True)
    tests = tests_at(rev, ws)
    cfg = {**base, "only_mutate": spec["files"]}
    cfg["pytest_add_cli_args_test_selection"] = [
        t for t in spec["tests"] if (tests.parent / t.split("::")[0]).is_file()
    ]
    lines = ["[tool.mutmut]"] + [f"{k} = {toml_value(v)}" for k, v in cfg.items()]
    (ws / "pyproject.toml").write_text("\n".join(lines) + "\n")
    for link, target in (("embodyrl", ROOT / "embodyrl"), ("tests", tests)):
        if (ws / link).is_symlink():
            (ws / link).unlink()
        (ws / link).symlink_to(target)
    mutants = ws / "mutants"
    mutants.mkdir()
    for entry in ROOT.iterdir():  # artifacts, configs, recipes, ... as the tests expect them
        if entry.name not in NOT_LINKED and not entry.name.startswith("."):
            (mutants / entry.name).symlink_to(entry)
    return ws


def mutant_globs(spec: dict) -> list[str]:
    """Mutant names to run: every function of the files, or only ``spec["functions"]``."""
    if "functions" not in spec:
        return []
    out = []
    for path in spec["files"]:
        mod = path.removesuffix(".py").replace("/", ".")
        out += [f"{mod}.x_{f}__mutmut_*" for f in spec["functions"]]
    return out


def results(ws: Path, spec: dict) -> dict:
    """Counts and survivors from the ``.meta`` files mutmut leaves in the workspace."""
    codes: dict[str, int | None] = {}
    for path in spec["files"]:
        meta = ws / "mutants" / (path + ".meta")
        if meta.is_file():
            codes.update(json.loads(meta.read_text())["exit_code_by_key"])
    if "functions" in spec:
        wanted = tuple(f"x_{f}__mutmut_" for f in spec["functions"])
        codes = {k: v for k, v in codes.items() if k.rsplit(".", 1)[-1].startswith(wanted)}
    checked = {k: v for k, v in codes.items() if v is not None and v not in (33, 5, 34)}
    killed = sorted(k for k, v in checked.items() if v in KILLED)
    survived = sorted(k for k, v in checked.items() if v not in KILLED)
    return {
        "total": len(codes),
        "checked": len(checked),
        "killed": len(killed),
        "survived": survived,
        "not_checked": sorted(k for k, v in codes.items() if v is None),
        "no_tests": sorted(k for k, v in codes.items() if v in (33, 5)),
        "score": len(killed) / len(checked) if checked else None,
    }


def run_module(
    name: str, spec: dict, base: dict, children: int, rev: str | None, survivors: bool
) -> dict:
    """Mutate and test one module in its workspace; its log is ``mutmut.log`` there. With
    ``survivors``, only the mutants that survived the last full run are tried again (the
    tests only grew since), and those no test reached; the score counts the full run's kills
    plus the new ones."""
    full_path = WORK / name / "result_full.json"
    full = json.loads(full_path.read_text()) if survivors else None
    names = full["survived"] + full["no_tests"] if full else mutant_globs(spec)
    if full and not names:  # nothing left to retry (mutmut given no names would run all)
        out = {**full, "rerun_of": full["tests_at"]}
        (WORK / name / "result.json").write_text(json.dumps(out, indent=2) + "\n")
        return out
    ws = workspace(name, spec, base, rev)
    cmd = [sys.executable, "-m", "mutmut", "run", f"--max-children={children}", *names]
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    with open(ws / "mutmut.log", "w") as log:
        rc = subprocess.call(cmd, cwd=ws, env=env, stdout=log, stderr=log)
    out = {"module": name, "rc": rc, "tests_at": rev or "working tree", **results(ws, spec)}
    if full:
        unrun = set(out["not_checked"])  # a survivor not tried again stays alive
        still = sorted(set(out["survived"]) | (set(full["survived"]) & unrun))
        no_tests = [m for m in full["no_tests"] if m in set(out["no_tests"]) | unrun]
        gained = len(full["no_tests"]) - len(no_tests)  # now reached by a test
        out.update(checked=full["checked"] + gained, killed=full["killed"] + out["killed"])
        out.update(survived=still, score=out["killed"] / out["checked"], rerun_of=full["tests_at"])
        out.update(not_checked=full["not_checked"], no_tests=no_tests)
    else:
        full_path.write_text(json.dumps(out, indent=2) + "\n")
    (ws / "result.json").write_text(json.dumps(out, indent=2) + "\n")
    return out


@functools.cache
def mutant_functions(path: Path) -> dict[str, str]:
    """Source of every ``x_<function>__mutmut_<n>`` (and ``..._orig``) in a mutated file."""
    lines = path.read_text().splitlines()
    out = {}
    for node in ast.parse("\n".join(lines)).body:
        if isinstance(node, ast.FunctionDef) and "__mutmut_" in node.name:
            out[node.name] = lines[node.lineno : node.end_lineno]  # without the def line
        elif isinstance(node, ast.ClassDef):  # methods: x_<method>__mutmut_<n> in the class
            for sub in node.body:
                if isinstance(sub, ast.FunctionDef) and "__mutmut_" in sub.name:
                    out[sub.name] = lines[sub.lineno : sub.end_lineno]
    return out


def mutant_diff(ws: Path, name: str) -> str:
    """The lines a mutant changes (``-`` original, ``+`` mutant), read from the mutated copy
    that mutmut writes (``x_<function>__mutmut_<n>`` beside ``..._orig``)."""
    module, func = name.rsplit(".", 1)
    if (
        "ǁ" in module
        or module.count(".")
        and not (ws / "mutants").joinpath(module.replace(".", "/") + ".py").is_file()
    ):
        module, _ = module.rsplit(".", 1)  # a method: module.Class.x_method__mutmut_n
    funcs = mutant_functions(ws / "mutants" / (module.replace(".", "/") + ".py"))
    orig = funcs.get(func.rsplit("__mutmut_", 1)[0] + "__mutmut_orig", [])
    diff = difflib.unified_diff(orig, funcs.get(func, []), lineterm="", n=0)
    return "\n".join(d for d in diff if d[:1] in "+-" and d[:3] not in ("+++", "---"))


def line(r: dict) -> str:
    score = "n/a" if r["score"] is None else f"{100 * r['score']:.0f} %"
    rest = f", {len(r['not_checked'])} not run" if r["not_checked"] else ""
    no_tests = f", {len(r['no_tests'])} without tests" if r["no_tests"] else ""
    return (
        f"{r['module']:18s} {r['killed']:4d}/{r['checked']:<4d} killed  {score:>5s}"
        f"{no_tests}{rest}  (mutmut rc {r['rc']})"
    )


def main() -> int:
    specs, base = modules()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("modules", nargs="*", help=f"some of {sorted(specs)} (default: all)")
    ap.add_argument("--smoke", action="store_true", help="only the modules marked smoke")
    ap.add_argument("--children", type=int, default=1, help="parallel mutants (default 1)")
    ap.add_argument("--tests-at", metavar="REV", help="run the tests as committed at REV")
    ap.add_argument("--survivors", action="store_true", help="retry the last full run's survivors")
    ap.add_argument("--report", action="store_true", help="print the last results, run none")
    ap.add_argument("--diffs", action="store_true", help="print each survivor's change")
    args = ap.parse_args()
    unknown = [m for m in args.modules if m not in specs]
    if unknown:
        ap.error(f"unknown module(s) {unknown}; known: {sorted(specs)}")
    names = args.modules or [m for m in specs if specs[m].get("smoke") or not args.smoke]
    failed = False
    for name in names:
        if args.report:
            r = json.loads((WORK / name / "result.json").read_text())
        else:
            r = run_module(name, specs[name], base, args.children, args.tests_at, args.survivors)
        print(line(r), flush=True)
        for s in r["survived"]:
            print(f"    survived: {s}")
            if args.diffs:
                print("        " + mutant_diff(WORK / name, s).replace("\n", "\n        "))
        failed |= r["score"] is None
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
