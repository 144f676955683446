"""Fault-injection campaigns: a matrix of runs as the test (issue 11).

Rooms, in the order data flows:

- :mod:`simhost.campaign.loader`: the campaign file (TOML) checked and expanded into
  :class:`~simhost.campaign.loader.CampaignCase` s (a :class:`~simhost.case.Case` each, with its expectation);
- :mod:`simhost.campaign.expectation`: :class:`~simhost.campaign.expectation.Expectation`, the shared
  schema, and its ``failures(summary)``;
- :mod:`simhost.campaign.worker`: one run in a worker process (summary, artifacts, timeout);
- :mod:`simhost.campaign.executors`: the local process pool and the Dask executors;
- :mod:`simhost.campaign.engine`: runs the matrix, judges each run and commits its row;
- :mod:`simhost.campaign.results`: the SQLite results file and JUnit XML;
- :mod:`simhost.campaign.report`: the Markdown/HTML report with its plots.

``fsil campaign FILE ...`` (simhost.cli) puts them together.
"""
from simhost.campaign.expectation import Expectation, ExpectationError
from simhost.campaign.loader import Campaign, CampaignCase, CampaignError, load_campaign

__all__ = ["Campaign", "CampaignCase", "CampaignError", "Expectation", "ExpectationError", "load_campaign"]
