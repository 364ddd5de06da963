"""rmpl: vision-based reactive obstacle avoidance with residual RL on RMPflow."""

import os as _os

# Headless rendering by default (Mesa EGL); set MUJOCO_GL=osmesa or glfw to override.
_os.environ.setdefault("MUJOCO_GL", "egl")
# Mesa's software rasterizer (llvmpipe) hands each frame to worker threads, one per core by
# default. For a 64x64 frame that hand-off costs more than it saves, and when the other cores
# are busy (a sweep runs one job per core) the frame waits for a worker to be scheduled: a pixel
# env step took 3.3-5.1 ms of wall-clock with the default and 3.2-3.3 ms with 0 (rasterize in
# the calling thread; the same pixels, tests/test_render_threads.py). Ignored by GPU drivers;
# set LP_NUM_THREADS to override.
_os.environ.setdefault("LP_NUM_THREADS", "0")

__version__ = "0.1.0"
