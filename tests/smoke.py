"""Shared pieces of the tests' short real training runs (imported by the test modules)."""

from pathlib import Path

from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parent.parent
CONF = str(ROOT / "conf")


def tiny_run(total_steps: int = 160, horizon: int = 40, checkpoint_every: int | None = 1) -> list:
    """Overrides of a short real training run: smoke budgets, 60 random warm-up steps, only the
    final evaluation (one episode), no recordings, no progress bar."""
    out = [
        "debug=smoke",
        f"trainer.total_steps={total_steps}",
        "trainer.warmup_steps=60",
        "trainer.eval_every=100000",
        "trainer.eval_episodes=1",
        "trainer.record_every=0",
        "trainer.record_eval=false",
        "trainer.progress=false",
        f"env.horizon={horizon}",
    ]
    if checkpoint_every is not None:
        out.append(f"trainer.checkpoint_every={checkpoint_every}")
    return out


def compose_cfg(
    *overrides: str, experiment: str = "rpl_single", recipe: str = "paper", obs: str = "state"
):
    """The composed config of ``experiment`` with ``recipe``, ``obs`` and ``overrides`` (no Hydra
    app running); by default the paper's recipe on privileged state (no VAE, no teacher)."""
    head = [f"experiment={experiment}", f"recipe={recipe}", f"obs={obs}"]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=[*head, *overrides])
