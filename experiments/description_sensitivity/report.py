"""Markdown of a ``sensitivity.json`` (``probe.description_sensitivity`` plus the study's
protocol): one row per perturbation, one column per leg."""

from __future__ import annotations

from embodyrl.embodiment.terms import LEG_NAMES


def _protocol_line(protocol: dict) -> str:
    parts = [f"`{protocol['checkpoint']}`"] if "checkpoint" in protocol else []
    if "checkpoint_md5" in protocol:
        parts.append(f"md5 {protocol['checkpoint_md5'][:12]}")
    for key, label in (("states", "states"), ("seed", "seed"), ("commit", "commit")):
        if key in protocol:
            parts.append(f"{label} {protocol[key]}")
    return "Protocol: " + ", ".join(parts) + "." if parts else ""


def sensitivity_lines(data: dict) -> list[str]:
    """The table (bold on the perturbed leg) and, per leg-range row, the own-leg vs
    other-legs response and the other legs' ratio to the sensor-noise reference."""
    rows, meta = data["rows"], data.get("perturbations", {})
    lines = []
    protocol = _protocol_line(data.get("protocol", {}))
    if protocol:
        lines += [protocol, ""]
    lines += [
        "Change in the deterministic action (action units, norm over a leg's 3 joints, mean "
        "over states); description only unless the row says state.",
        "",
        "| perturbation | " + " | ".join(LEG_NAMES) + " |",
        "|---|" + "---|" * len(LEG_NAMES),
    ]
    for name, values in rows.items():
        leg = meta.get(name, {}).get("leg")
        cells = [f"**{values[g]:.3f}**" if g == leg else f"{values[g]:.3f}" for g in LEG_NAMES]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    summary = data.get("summary", {})
    if summary:
        lines += ["", "Own leg vs other legs (other legs / sensor noise on the same legs):", ""]
        for name, s in summary.items():
            ratio = s.get("other_legs_over_sensor_noise")
            tail = "" if ratio is None else f" ({ratio:.2f} x sensor noise)"
            lines.append(
                f"- {name}: own leg {s['own_leg']:.3f}, other legs {s['other_legs']:.3f}{tail}"
            )
    return lines


__all__ = ["sensitivity_lines"]
