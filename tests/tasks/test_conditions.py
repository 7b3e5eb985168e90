"""Conditions as configuration: the standard sets, inline conditions, and clear errors."""

from __future__ import annotations

import pytest

from embodyrl.tasks.conditions import Command, load_library, parse_condition, resolve_conditions


def test_the_standard_sets_hold_the_papers_conditions():
    defined, sets = load_library()
    assert sets["hardware"] == [
        "nominal_forward",
        "fr_leg_0.1",
        "fr_leg_0.3",
        "payload_2.5kg",
        "payload_5kg",
    ]
    assert defined["fr_leg_0.3"].embodiment == {"joint_limit_scale": {"FR": 0.3}}
    assert defined["payload_5kg"].embodiment == {"trunk_mass_offset": 5.0}
    assert all(defined[n].command == Command(vx=0.5) for n in sets["hardware"])
    assert [defined[n].embodiment["joint_limit_scale"] for n in sets["locked_legs"]] == [
        {leg: 0.0} for leg in ("FL", "FR", "RL", "RR")
    ]
    assert defined["nominal_lateral"].command == Command(vy=0.3)
    assert defined["nominal_turning"].command == Command(yaw_rate=0.5)
    assert defined["nominal"].command is None  # random commands
    assert defined["payload_7kg"].embodiment == {"trunk_mass_offset": 7.0}


def test_sets_names_and_inline_mappings_resolve_in_order_once_each():
    inline = {"name": "rl_locked", "joint_limit_scale": {"RL": 0.0}, "command": {"vx": 0.4}}
    conds = resolve_conditions(["payload", "payload_5kg", inline, "nominal"])
    assert [c.name for c in conds] == [
        "payload_2.5kg",
        "payload_5kg",
        "payload_7kg",
        "rl_locked",
        "nominal",
    ]
    assert conds[3].command == Command(vx=0.4) and conds[3].batch_key == ((0.4, 0.0, 0.0), False)
    assert parse_condition(conds[3].as_config()) == conds[3]


def test_any_term_and_pushes_can_be_set():
    cond = parse_condition(
        {"name": "icy", "friction": 0.1, "motor_strength": 0.8, "push": True, "command": "random"}
    )
    assert cond.embodiment == {"friction": 0.1, "motor_strength": 0.8} and cond.push


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"name": "x", "command": {"vz": 1.0}}, r"unknown command axes \['vz'\]"),
        ({"name": "x", "command": "fast"}, "command='fast'; use 'random'"),
        ({"name": "x"}, "has no 'command'"),
        ({"name": "x", "mass": 3.0, "command": "random"}, r"unknown keys \['mass'\]"),
        ({"name": "x", "joint_limit_scale": {"XX": 0.1}, "command": "random"}, "unknown leg 'XX'"),
        ({"name": "x", "joint_limit_scale": {"FR": 2.0}, "command": "random"}, "outside"),
        ({"name": "x", "push": "yes", "command": "random"}, "push='yes' must be true or false"),
        ({"command": "random"}, "non-empty string 'name'"),
    ],
)
def test_bad_conditions_are_clear_errors(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_condition(spec)


def test_unknown_names_and_conflicts_are_errors():
    with pytest.raises(ValueError, match=r"unknown condition or set 'fr_leg_0.7'.*fr_leg_0.3"):
        resolve_conditions(["fr_leg_0.7"])
    other = {"name": "payload_5kg", "trunk_mass_offset": 4.0, "command": {"vx": 0.5}}
    with pytest.raises(ValueError, match="two different conditions are named 'payload_5kg'"):
        resolve_conditions(["payload_5kg", other])


def test_a_library_with_a_dangling_reference_is_rejected(tmp_path):
    (tmp_path / "a.yaml").write_text("conditions:\n  - missing_one\n")
    with pytest.raises(ValueError, match=r"set 'a' names undefined conditions \['missing_one'\]"):
        load_library(tmp_path)
    with pytest.raises(FileNotFoundError, match="no condition sets"):
        load_library(tmp_path / "empty")


def test_a_set_may_list_another_set_one_step_deep(tmp_path):
    (tmp_path / "a.yaml").write_text(
        "conditions:\n  - {name: c1, trunk_mass_offset: 1.0, command: {vx: 0.5}}\n  - c2\n"
        "  - {name: c2, trunk_mass_offset: 2.0, command: {vx: 0.5}}\n"
    )
    (tmp_path / "b.yaml").write_text("conditions: [a, {name: c3, command: {vx: 0.5}}]\n")
    (tmp_path / "c.yaml").write_text("conditions: [b]\n")  # a set of a set of sets: refused
    with pytest.raises(ValueError, match=r"set 'c' names undefined conditions \['a'\]"):
        load_library(tmp_path)
    (tmp_path / "c.yaml").unlink()
    assert load_library(tmp_path)[1]["b"] == ["c1", "c2", "c2", "c3"]
    assert [c.name for c in resolve_conditions(["b"], tmp_path)] == ["c1", "c2", "c3"]
