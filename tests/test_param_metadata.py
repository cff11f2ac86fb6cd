"""The FCC's parameter table as ground tools read it (vocab/fcc_parameters.json) is the FCC's own."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from fcc.app import all_param_groups
from vocab.params import collect, fcc_table, from_metadata, metadata


def test_the_shipped_table_is_the_fccs_current_one():
    assert fcc_table() == collect(all_param_groups()), \
        "vocab/fcc_parameters.json is stale: python -m fcc --param-metadata > vocab/fcc_parameters.json"


def test_python_m_fcc_prints_the_metadata_it_ships():
    out = subprocess.run([sys.executable, "-m", "fcc", "--param-metadata"], capture_output=True, text=True,
                         check=True).stdout
    assert from_metadata(json.loads(out)) == fcc_table()
    entry = next(e for e in json.loads(out)["parameters"] if e["name"] == "SCHED_JITTER_US")
    assert entry["type"] == "INT32" and entry["min"] == 0


def test_metadata_of_another_version_is_refused():
    with pytest.raises(ValueError, match="version"):
        from_metadata({**metadata(fcc_table()), "version": 2})
