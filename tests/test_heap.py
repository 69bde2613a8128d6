"""The process keeps memory a solve freed for the next solve (``realtime.heap``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

# Each cycle allocates 4 arrays of 3 MB, touches them and frees them, as a solve's frame
# arrays are; the faults of the cycles after the first are what a repeated solve pays.
CYCLES = """
import json, resource, sys
import numpy as np
if sys.argv[1] == "keep":
    from realtime.heap import keep_freed_memory
    assert keep_freed_memory()
np.ones(3 << 17)  # one 3 MB block mapped and freed: glibc's own threshold follows it
faults = []
for _ in range(6):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    arrays = [np.ones(3 << 17) for _ in range(4)]
    del arrays
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
print(json.dumps(faults[1:]))
"""

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc malloc")


def _faults(mode: str) -> list[int]:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("MALLOC_") and k != "GLIBC_TUNABLES"}
    done = subprocess.run([sys.executable, "-c", CYCLES, mode], capture_output=True,
                          text=True, env=env, check=True, timeout=120)
    return json.loads(done.stdout)


def test_freed_arrays_are_reused_without_page_faults():
    """12 MB allocated and freed per cycle: glibc by default gives the heap's top back
    each time (about 3,000 faults a cycle); kept, the next cycle faults nothing in."""
    assert min(_faults("default")) > 1000, "glibc kept the memory anyway: test is moot"
    assert max(_faults("keep")) < 50


def test_the_environment_s_own_malloc_settings_win(monkeypatch):
    from realtime.heap import keep_freed_memory

    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "131072")
    assert keep_freed_memory() is False
