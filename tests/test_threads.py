"""The CLI limits the numerical libraries to one thread each, before numpy loads,
unless the user set the variables (savgs_rig/threads.py; the cost measured in
notes/sweep-engine.md)."""

from __future__ import annotations

import os
import subprocess
import sys

from savgs_rig import threads

PROBE = """
import os, sys
import savgs_rig.cli as cli
loaded_before = 'numpy' in sys.modules
try:
    cli.main(['bench', 'no-such-benchmark'])
except SystemExit:
    pass
import numpy  # noqa: F401
print(loaded_before, os.environ.get('OPENBLAS_NUM_THREADS'), os.environ.get('OMP_NUM_THREADS'))
"""


def _probe(env: dict[str, str]) -> list[str]:
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                         text=True, check=True)
    return out.stdout.split()


def _clean_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in threads.SINGLE_THREAD}


def test_the_cli_sets_one_thread_before_numpy_loads():
    assert _probe(_clean_env()) == ["False", "1", "1"]


def test_a_users_setting_is_kept():
    env = _clean_env() | {"OPENBLAS_NUM_THREADS": "2"}
    assert _probe(env) == ["False", "2", "1"]


def test_unset_limits_names_only_what_the_environment_lacks(monkeypatch):
    for k in threads.SINGLE_THREAD:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "4")
    assert threads.unset_limits() == {"OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    assert threads.limit_unless_set() == {"OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    assert os.environ["OMP_NUM_THREADS"] == "4"
    assert os.environ["MKL_NUM_THREADS"] == "1"
