"""rmpl renders with llvmpipe's rasterizer in the calling thread (``LP_NUM_THREADS=0``, set in
``rmpl/__init__.py`` unless the variable is set): the same pixels as with worker threads."""

import hashlib
import os
import subprocess
import sys

SCRIPT = """
import hashlib, os, sys
import rmpl
from rmpl.env import make_env
e = make_env(seed=4, num_obstacles=2, image_size=64)
h = hashlib.sha256()
for _ in range(3):
    td = e.reset()
    h.update(td["pixels"].numpy().tobytes())
    for _ in range(5):
        td["action"] = e.action_spec.zero() + 0.5  # a fixed action: the arm moves
        td = e.step(td)["next"]
        h.update(td["pixels"].numpy().tobytes())
e.close()
print(os.environ.get("LP_NUM_THREADS"), h.hexdigest())
"""


def _frames(lp_threads: str | None) -> tuple[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    env.setdefault("MUJOCO_GL", "egl")
    if lp_threads is not None:
        env["LP_NUM_THREADS"] = lp_threads
    r = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300, env=env
    )
    assert r.returncode == 0, r.stderr[-2000:]
    setting, digest = r.stdout.strip().splitlines()[-1].split()
    return setting, digest


def test_default_is_the_calling_thread_and_pixels_match_worker_threads():
    default, d0 = _frames(None)
    assert default == "0"  # rmpl's default when unset
    kept, d2 = _frames("2")  # a user's own setting is kept
    assert kept == "2"
    assert d0 == d2
    assert len(d0) == len(hashlib.sha256().hexdigest())
