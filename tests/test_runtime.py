"""phjax.limit_cpu_threads / phjax --cpu-threads: the process affinity before JAX starts."""

import os
import subprocess
import sys

import pytest

import phjax
from phjax import cli


def test_limit_cpu_threads_pins_a_fresh_process():
    code = ("import os, phjax; kept = phjax.limit_cpu_threads(1); import jax.numpy as jnp; "
            "jnp.ones(3).sum().block_until_ready(); print(len(kept), len(os.sched_getaffinity(0)))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["1", "1"]


@pytest.mark.parametrize("bad", [0, -1, 10**6, 1.5, True])
def test_limit_cpu_threads_bad_value_names_the_field(bad):
    with pytest.raises(ValueError, match="cpu_threads"):
        phjax.limit_cpu_threads(bad)


def test_limit_cpu_threads_after_start_is_refused():
    import jax.numpy as jnp

    jnp.ones(1).block_until_ready()  # the backend is running in this process
    before = os.sched_getaffinity(0)
    with pytest.raises(RuntimeError, match="already started"):
        phjax.limit_cpu_threads(1)
    assert os.sched_getaffinity(0) == before  # nothing changed


def test_cli_cpu_threads_bad_value(capsys):
    assert cli.main(["--cpu-threads", "0", "curve"]) == 2
    assert "cpu_threads" in capsys.readouterr().err
