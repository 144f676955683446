"""The smoke campaign (campaigns/smoke.toml) in make test: the campaign engine flies it on two local workers,
and each fault class is one test that every run of it met its expectation — the fault catalogue's, derived
from the recovery policy table (``expect = "catalog"``), or, for the nominal runs, no fault at all.
The whole catalogue, the swarm and the 200 nominal flights are `make campaign`."""
from __future__ import annotations

from pathlib import Path

import pytest

from simhost.campaign.engine import Options, run_campaign
from simhost.campaign.executors import LocalPool
from simhost.campaign.loader import load_campaign
from simhost.campaign.report import fault_class

SMOKE = Path(__file__).resolve().parents[1] / "campaigns" / "smoke.toml"
CAMPAIGN = load_campaign(SMOKE)
CLASSES = sorted({fault_class({"case": c.row}) for c in CAMPAIGN.cases})


@pytest.fixture(scope="module")
def rows(tmp_path_factory) -> list[dict]:
    """Every run's result row, flown once for the module."""
    home = tmp_path_factory.mktemp("smoke")
    result = run_campaign(CAMPAIGN, LocalPool(2), Options(db=home / "results.sqlite", artifacts=home / "runs"))
    assert len(result.rows) == len(CAMPAIGN.cases)
    return result.rows


@pytest.mark.parametrize("fault_class_name", CLASSES)
def test_every_run_of_the_fault_class_meets_its_expectation(rows, fault_class_name):
    """All runs of the class PASS: detector, fault id, latency bound, recovery steps and final phase as the
    catalogue's expectation says (the failures list says what differed)."""
    mine = [r for r in rows if fault_class(r) == fault_class_name]
    assert mine, f"no run of {fault_class_name}"
    assert [(r["name"], r["outcome"], r["failures"]) for r in mine if r["outcome"] != "PASS"] == []
