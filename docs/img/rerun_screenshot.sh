#!/usr/bin/env bash
# Screenshot of the Rerun viewer on a real episode, for the README (docs/img/rerun_viewer.png).
#
#   bash docs/img/rerun_screenshot.sh [OUT.png]      env: SEED=2 HORIZON=120 STEP=last|N
#
# 1. records one episode of the full stack (ReachAvoidEnv -> RMPflowTransform -> state obs) with
#    the heuristic residual (rmpl.heuristic) as the policy, through rmpl.viz.EpisodeRecorder;
# 2. starts the Rerun viewer headless (rerun.experimental.ViewerClient.spawn(headless=True): an
#    offscreen egui harness, no X server), opens the .rrd, moves the time cursor to STEP and has
#    the viewer save its own screenshot.
# Needs a wgpu adapter: on a machine without a GPU, Mesa's software Vulkan driver (lavapipe,
# Debian package mesa-vulkan-drivers). Xvfb + the windowed viewer was tried too: with Vulkan the
# window stays black under Xvfb, and wgpu's GL backend on llvmpipe lacks R32Float render targets.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-docs/img/rerun_viewer.png}
SEED=${SEED:-2}
HORIZON=${HORIZON:-120}
STEP=${STEP:-last}
if ! ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1; then
  echo "rerun_screenshot: no Vulkan driver; install one (apt-get install -y mesa-vulkan-drivers)" >&2
  exit 2
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export MUJOCO_GL=${MUJOCO_GL:-egl} WGPU_BACKEND=${WGPU_BACKEND:-vulkan} XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$tmp}

python - "$tmp/episode.rrd" "$SEED" "$HORIZON" <<'PY'
import sys

import tensordict  # noqa: F401  (before dm_control)
import torch

from rmpl.env import TaskConfig
from rmpl.heuristic import HeuristicResidual
from rmpl.rollout import run_episode
from rmpl.stack import make_stack
from rmpl.viz import EpisodeRecorder

path, seed, horizon = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
torch.set_num_threads(1)
cfg = TaskConfig(num_obstacles=1, horizon=horizon, image_size=64, pixels=True)
env = make_stack(cfg, rmp=dict(baseline=True), obs_kind="state", relative=True)
rec = EpisodeRecorder(path, env, meta={"seed": seed, "policy": "heuristic"})
res = run_episode(env, HeuristicResidual(action_scale=3.0), seed, on_step=rec.step)
rec.finish(res)
print(f"recorded seed {seed}: {res['outcome']}, {res['length']} steps, collision {res['collision_body'] or '-'}")
PY

python - "$tmp/episode.rrd" "$OUT" "$STEP" <<'PY'
import json
import socket
import sys
import time
from pathlib import Path

import rerun.experimental as rre

rrd, out, step = sys.argv[1], Path(sys.argv[2]), sys.argv[3]
steps = json.loads(Path(rrd).with_suffix(".json").read_text())["steps"]
step = steps if step == "last" else int(step)
with socket.socket() as s:  # a free port for the viewer's gRPC server
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
viewer = rre.ViewerClient.spawn(headless=True, port=port, hide_welcome_screen=True)
try:
    viewer.open(rrd)
    time.sleep(3)  # initial load + first paints (software rasteriser)
    viewer.set_time("step", sequence=step, play_state="paused")
    time.sleep(2)
    out.parent.mkdir(parents=True, exist_ok=True)
    viewer.save_screenshot(str(out.resolve()))
finally:
    viewer.quit()
print(f"wrote {out} (step {step} of {steps})")
PY
