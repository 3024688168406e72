"""Issue 10: the policies shipped with the package still meet the rows they were published with.

Each shipped bundle records the protocol figures of its training run in
MODEL.json. A shorter evaluation (the first starts of the same protocol:
the same start states, kicks and noise seeds) must reproduce them: every run
balances where the record says the policy balanced them all, and rms theta
stays close to the recorded figure.
"""

from __future__ import annotations

import json

import pytest

from cartpend import evaluate as ev
from cartpend import policy as policy_mod

SHIPPED = policy_mod.pretrained_paths()
#: starts of the short check (plus the report's start): the first of the published protocol's
SHORT_STARTS = 5


def test_policies_are_shipped_for_both_drives():
    acts = {policy_mod.read_meta(p)["actuation"] for p in SHIPPED}
    assert acts == {"current", "voltage"}, [p.name for p in SHIPPED]


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_policy_meets_its_recorded_row(path):
    meta = json.loads(path.with_suffix(".json").read_text())
    rec = meta["metrics"]["protocol"]
    assert meta["command"] and meta["seed"] is not None and rec["runs"] >= 21
    assert path.stat().st_size < 400_000  # small enough to ship
    pol = policy_mod.load(path)
    proto = dict(rec["protocol"])
    proto["starts"] = SHORT_STARTS
    protocol = ev.Protocol.for_task(**{"task": proto.pop("task"), **proto})
    row, _runs = ev.evaluate_actor(ev._PolicyActor(pol), protocol)
    if rec["success_rate"] == 1.0:
        assert row.successes == row.runs, row
    else:
        assert row.success_rate >= rec["success_rate"] - 0.35, row
    assert row.rms_theta_rad == pytest.approx(rec["rms_theta_rad"], rel=0.35)
