"""``fixed_tensor``: every accepted form of a fixed term value as float32 [M, width] rows,
the refused forms named in the error; a :class:`Term` given whole to ``make_terms``, and None
refused there; the embodiment fields the term values give (``fields_from_terms``) by hand."""

from __future__ import annotations

import re

import pytest
import torch

from embodyrl.embodiment import Term, make_terms
from embodyrl.embodiment.terms import check_value, fields_from_terms, fixed_tensor


@pytest.mark.parametrize(
    ("name", "value", "expected"),
    [
        ("trunk_mass_offset", 2, [[2.0]]),  # an int: one env, float32
        ("trunk_mass_offset", [1, 2, 3], [[1.0], [2.0], [3.0]]),  # one-slot term: M envs
        ("gravity_offset", [0, 0, 1], [[0.0, 0.0, 1.0]]),  # width numbers: one per slot
        ("gravity_offset", [[0.5], [-0.5]], [[0.5] * 3, [-0.5] * 3]),  # [M, 1] per env
        ("joint_limit_scale", {"FL": 1, "FR": 0, "RL": 1, "RR": 1}, [[1.0, 0.0, 1.0, 1.0]]),
        ("joint_limit_scale", {"RR": [0.1, 0.2]}, [[1.0, 1.0, 1.0, 0.1], [1.0, 1.0, 1.0, 0.2]]),
    ],
)
def test_each_form_gives_float32_rows(name, value, expected):
    got = fixed_tensor(name, value)
    assert got.dtype == torch.float32
    torch.testing.assert_close(got, torch.tensor(expected))


def test_one_number_per_joint_is_one_env():
    got = fixed_tensor("motor_strength", [0.5 + 0.05 * j for j in range(12)])
    assert got.shape == (1, 12)
    torch.testing.assert_close(got[0, [0, 11]], torch.tensor([0.5, 1.05]))


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        (
            "motor_strength",
            torch.ones(2, 1, 12),
            "fixed value of shape (2, 1, 12) does not fit [envs, 12]",
        ),
        ("motor_strength", torch.ones(3, 5), "fixed value of shape (3, 5) does not fit [envs, 12]"),
        (
            "friction",
            {"FR": 0.5},
            "term 'friction': a {leg: value} dict only fits joint_limit_scale",
        ),
        ("kp_scale", 1e6, "term 'kp_scale': value [1000000.0] is not allowed"),
    ],
)
def test_refused_values_are_named(name, value, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        fixed_tensor(name, value)


def test_a_whole_term_replaces_the_default():
    terms = make_terms({"friction": Term(range=(0.5, 1.0), nominal=0.8)})
    assert terms["friction"].range == (0.5, 1.0) and terms["friction"].nominal == 0.8


def test_none_is_no_term_setting():
    with pytest.raises(ValueError, match="term 'friction': None is not a setting; use False"):
        make_terms({"friction": None})


def test_fields_from_terms_by_hand():
    """Two envs; home pose (0, 0.9, -1.8) per leg, trunk 6.921 kg, kp 20, kd 0.5, g -9.81."""
    offset = torch.zeros(2, 12)
    offset[:, 0] = torch.tensor([0.05, -0.05])  # FL hip
    scale = torch.tensor([[1.0, 0.5, 1.0, 1.0], [0.0, 1.0, 1.0, 1.0]])  # FR at 0.5; FL locked
    fields = fields_from_terms(
        {
            "nominal_offset": offset,
            "joint_limit_scale": scale,
            "trunk_mass_offset": torch.tensor([[2.0], [-1.0]]),
            "kp_scale": torch.full((2, 12), 0.5),
            "gravity_offset": torch.tensor([[0.5, -0.5, 1.0], [0.0, 0.0, 0.0]]),
        }
    )
    torch.testing.assert_close(fields["nominal"][:, 0], torch.tensor([0.05, -0.05]))
    torch.testing.assert_close(fields["nominal"][:, 1:3], torch.tensor([[0.9, -1.8]] * 2))
    torch.testing.assert_close(fields["trunk_mass"], torch.tensor([8.921, 5.921]))
    torch.testing.assert_close(fields["kp"], torch.full((2, 12), 10.0))
    torch.testing.assert_close(fields["kd"], torch.full((2, 12), 0.5))  # not given: nominal
    torch.testing.assert_close(fields["friction"], torch.ones(2))
    torch.testing.assert_close(fields["gravity"], torch.tensor([[0.5, -0.5, -8.81], [0, 0, -9.81]]))
    # FR hip (joint 3) at f = 0.5 around home 0: 0.5 * (-1.0472, 1.0472); env 1's FL hip is
    # locked at its shifted home -0.05; FL hip in env 0 keeps the full range.
    ranges = fields["joint_range"]
    torch.testing.assert_close(ranges[0, 3], torch.tensor([-0.5236, 0.5236]))
    torch.testing.assert_close(ranges[1, 0], torch.tensor([-0.05, -0.05]))
    torch.testing.assert_close(ranges[0, 0], torch.tensor([-1.0472, 1.0472]))


def test_check_value_takes_one_number_per_slot_as_one_env():
    """12 nominal offsets: slot j moves joint j only. +1 rad suits the FL hip (home 0, range
    +-1.0472) but not the FL calf (home -1.8 -> -0.8 > -0.8378)."""
    hip = [1.0] + [0.0] * 11
    check_value("nominal_offset", "value", hip)
    calf = [0.0, 0.0, 1.0] + [0.0] * 9
    with pytest.raises(ValueError, match=r"value \[0.0, 1.0\] is not allowed.*FL_calf"):
        check_value("nominal_offset", "value", calf)


@pytest.mark.parametrize(
    ("value", "shown"),
    [
        ([[1e6] * 12, [1.0] * 12], "value [1.0, 1000000.0] is not allowed"),  # 24 numbers: shown
        ([[1e6] * 12, [1.0] * 12, [2.0] * 12], "value values is not allowed"),  # 36: not
    ],
)
def test_a_refused_value_is_shown_up_to_24_numbers(value, shown):
    with pytest.raises(ValueError, match=re.escape(f"term 'kp_scale': {shown}")):
        fixed_tensor("kp_scale", value)
    with pytest.raises(ValueError, match=re.escape("term 'trunk_mass_offset': value values")):
        fixed_tensor("trunk_mass_offset", [-9.0] * 25)  # 25 numbers: not shown


@pytest.mark.parametrize("bad", [(float("inf"), 1.0), (0.0, float("nan"))])
def test_a_range_with_one_end_not_finite_is_refused(bad):
    with pytest.raises(
        ValueError, match=re.escape(f"term 'friction': range {bad!r} is not finite")
    ):
        make_terms({"friction": {"range": bad}})


def test_a_term_of_the_wrong_kind_is_named():
    shown = "term 'push' must be a PushTerm, got <class 'embodyrl.embodiment.terms.Term'>"
    with pytest.raises(TypeError, match=re.escape(shown)):
        make_terms({"push": Term()})


def test_validated_terms_hold_floats_and_accept_edge_settings():
    terms = make_terms(
        {
            "friction": {"range": [1, 2], "nominal": 1},  # ints in a list: float tuple back
            "kp_scale": {"range": (1.0, 1.0)},  # a degenerate range is a fixed draw
            "push": {"interval_s": 0.5},  # any positive interval
        }
    )
    assert terms["friction"].range == (1.0, 2.0) and isinstance(terms["friction"].range, tuple)
    assert type(terms["friction"].nominal) is float and type(terms["friction"].range[0]) is float
    assert terms["kp_scale"].range == (1.0, 1.0) and terms["push"].interval_s == 0.5


@pytest.mark.parametrize(
    ("setting", "shown"),
    [
        ({"range": (0.5, 1e6)}, "term 'kp_scale': range [0.5, 1000000.0] is not allowed"),
        ({"nominal": 1e6}, "term 'kp_scale': nominal [1000000.0] is not allowed"),
    ],
)
def test_a_refused_range_or_nominal_is_named(setting, shown):
    with pytest.raises(ValueError, match=re.escape(shown)):
        make_terms({"kp_scale": setting})


def test_fields_follow_the_device_of_the_term_values():
    """Given only a trunk offset on the meta device (placement without data, standing in for
    a GPU), every field, the defaulted ones included, is made there."""
    fields = fields_from_terms({"trunk_mass_offset": torch.zeros(2, 1, device="meta")})
    assert {k: v.device.type for k, v in fields.items()} == dict.fromkeys(fields, "meta")
