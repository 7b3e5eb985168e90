"""``load_widening_inputs``: a critic given new privileged inputs (``env.privileged_heading``)
starts as exactly the loaded critic, whatever the new inputs hold."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from embodyrl.modules.loading import load_widening_inputs
from embodyrl.modules.urma import make_urma_critic
from tests.modules.test_urma import SMALL, make_td

WIDE = replace(SMALL, privileged_dim=SMALL.privileged_dim + 2)


def test_a_widened_critic_computes_what_the_loaded_one_did():
    torch.manual_seed(0)
    narrow, wide = make_urma_critic(SMALL), make_urma_critic(WIDE)
    widened = load_widening_inputs(wide, narrow.state_dict())
    assert len(widened) == 1 and "head.0.weight" in widened[0]
    td = make_td(cfg=SMALL)
    expected = narrow(td.clone())["state_value"]
    wide_td = make_td(cfg=WIDE)  # same other inputs (same seed), two extra privileged values
    wide_td["privileged"][..., : SMALL.privileged_dim] = td["privileged"]
    wide_td["privileged"][..., SMALL.privileged_dim :] = 5.0
    for key in ("joint_state", "body_state", ("embodiment", "joint_description")):
        wide_td[key] = td[key]
    wide_td["embodiment", "body_description"] = td["embodiment", "body_description"]
    torch.testing.assert_close(wide(wide_td)["state_value"], expected, rtol=0, atol=1e-6)


def test_other_mismatches_are_refused_naming_the_entry():
    narrow, wide = make_urma_critic(SMALL), make_urma_critic(WIDE)
    with pytest.raises(ValueError, match=r"head\.0\.weight.*only a weight's input columns"):
        load_widening_inputs(narrow, wide.state_dict())  # shrinking is not widening
    state = dict(narrow.state_dict())
    state.pop(next(iter(state)))
    with pytest.raises(ValueError, match="missing"):
        load_widening_inputs(narrow, state)
