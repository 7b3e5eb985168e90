"""The benchmark section of the results page is rendered from the result files alone: one
subsection per file, its rows as a table, each target with its verdict."""

from __future__ import annotations

import json
import os
from pathlib import Path

from embodyrl.reports.benchmarks import benchmark_lines, target, write_record

MACHINE = {"cpu": "AMD EPYC", "cores": 2, "avx2": True, "bf16_units": [], "load_average": 0.6}


def write(folder, name, rows, targets=()):
    record = {
        "name": name,
        "command": f"python benchmarks/{name}.py",
        "machine": MACHINE,
        "commit": "0123456789abcdef",
        "rows": rows,
        "targets": list(targets),
        "note": "",
    }
    (folder / f"{name}.json").write_text(json.dumps(record))


def test_each_file_becomes_a_table_with_its_targets(tmp_path):
    ppo = [{"rate": "PPO frames/s", "value": 4468.2}, {"rate": "ratio", "value": 0.2951}]
    write(
        tmp_path, "b_ppo", ppo, [{"target": "PPO / env-only >= 0.5", "value": 0.2951, "met": False}]
    )
    write(tmp_path, "a_omp", [{"rate": "learn", "ACTIVE": 2007.0, "PASSIVE": 4226.0}],
          [{"target": "PASSIVE no slower", "value": 2.11, "met": True}])  # fmt: skip
    lines = benchmark_lines(tmp_path)
    text = "\n".join(lines)
    assert lines[0] == "## Speed (benchmarks)"
    assert text.index("### a_omp") < text.index("### b_ppo")  # sorted by file name
    assert "| rate | ACTIVE | PASSIVE |" in text and "| learn | 2,007 | 4,226 |" in text
    assert "| PPO frames/s | 4,468 |" in text and "| ratio | 0.295 |" in text
    assert "- PPO / env-only >= 0.5: 0.295, **not met**" in text
    assert "- PASSIVE no slower: 2.11, met" in text
    assert "AMD EPYC, 2 cores, AVX2 yes, bfloat16 units none, load average 0.6" in text
    assert "commit `0123456789ab`" in text


def test_no_result_files_no_section(tmp_path):
    assert benchmark_lines(tmp_path) == []
    assert benchmark_lines(tmp_path / "missing") == []


def test_a_written_record_names_this_machine_and_renders(tmp_path):
    rows = [{"N": 1024, "env steps/s": 13035.0, "bare steps/s": 17220.0, "ratio": 0.757}]
    check = target("env / bare >= 0.95", 0.757, 0.757 >= 0.95)
    path = write_record(tmp_path / "kept" / "env.json", rows, [check], name="env")
    record = json.loads(path.read_text())
    assert record["rows"] == rows and record["targets"][0]["met"] is False
    assert record["machine"]["cores"] == os.cpu_count()  # this machine, read when written
    info = Path("/proc/cpuinfo")
    lines = info.read_text(encoding="utf-8").splitlines() if info.is_file() else []
    models = [line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")]
    if models:  # Linux: the CPU model is this machine's
        assert record["machine"]["cpu"] == models[0]
    assert "| 1,024 | 13,035 | 17,220 | 0.757 |" in "\n".join(benchmark_lines(tmp_path / "kept"))
