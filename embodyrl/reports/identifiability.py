"""Markdown of an ``identifiability.json`` (:func:`embodyrl.eval.identifiability.identifiability`):
one row per condition, one column per (feature set, window)."""

from __future__ import annotations

from collections.abc import Mapping


def identifiability_lines(data: dict, names: Mapping[str, str] | None = None) -> list[str]:
    """The protocol line and the accuracy table (held-out trials' mean, 95 % interval).

    ``names`` (``{md5: shipped model name}``) names the policy probed when its weights are a
    shipped model's, instead of the path it had when it was probed."""
    p = data["protocol"]
    md5 = p["checkpoint_md5"]
    name = (names or {}).get(md5)
    policy = f"the shipped `{name}`" if name else f"`{p['checkpoint']}`"
    lines = [
        f"Protocol: {policy} (md5 {md5[:12]}) fed the "
        f"`{p['description']}` description; {p['trials']} trials per body (seed {p['seed']}, "
        f"the evaluation band), steps {p['skip']}-{p['steps']} of each, a window ending every "
        f"{p['stride']} steps; reference body `{p['reference']}`; commit "
        f"`{str(p['commit'])[:12]}`.",
        *([f"Command: `{p['command']}`."] if "command" in p else []),
        "",
        "Held-out accuracy of a classifier telling the body from the reference by the policy's "
        "own observations (0.5 = chance; mean over held-out trials, 95 % interval). Columns: "
        "the joint-state columns used / the window length T in steps. Physics: the largest "
        "change of any true joint position against the reference on the same trials, and the "
        "share of trials that change at all (0 and 0: the body never touched the physics).",
        "",
    ]
    first = next(iter(data["rows"].values()))["cells"]
    lines += [
        "| body | probed on | max joint change (rad) | trials changed | "
        + " | ".join(first)
        + " |",
        "|---|---|---|---|" + "---|" * len(first),
    ]
    for name, row in data["rows"].items():
        cells = [
            f"{c['accuracy']:.3f} [{c['ci_low']:.2f}, {min(c['ci_high'], 1.0):.2f}]"
            for c in row["cells"].values()
        ]
        physics = f"{row['max_joint_pos_change']:.3f} | {row['trials_changed']:.2f}"
        lines.append(f"| {name} | {row['probed']} | {physics} | " + " | ".join(cells) + " |")
    return lines + _ended_lines(data)


def _ended_lines(data: dict) -> list[str]:
    """The trials whose episode ended within the rollout, where the file counts them."""
    rows = data["rows"]
    if not all("episodes_ended" in row for row in rows.values()):
        return []  # a file from before they were counted
    ended = {n: r for n, r in rows.items() if r["episodes_ended"]}
    reference = next(iter(rows.values()))["reference_episodes_ended"]
    listed = ", ".join(
        f"{n} {r['episodes_ended']} ({r['blowups']} blow-up{'' if r['blowups'] == 1 else 's'})"
        for n, r in ended.items()
    )
    return [
        "",
        f"Trials (of {data['protocol']['trials']}) whose episode ended within the rollout (a "
        "fall or a physics blow-up; the env resets, so the rest of that trial is a new "
        f"episode): the reference {reference}; {listed or 'no body'}.",
    ]


__all__ = ["identifiability_lines"]
