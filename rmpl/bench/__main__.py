"""CLI: ``python -m rmpl.bench SUITE [SUITE ...] [--json PATH] [--quick] [--checkpoint PATH]``.

``--checkpoint`` is read by the suites whose ``run`` takes a ``checkpoint`` argument (``train``:
the update timed in a real run's saved state as well)."""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import sys
from pathlib import Path

from rmpl.bench import SUITES, Metric


def _table(suite: str, metrics: dict[str, Metric]) -> str:
    rows = [("metric", "value", "target", "unit", "ok")]
    for name, m in metrics.items():
        tgt = "-" if m.target is None else f"{'<=' if m.sense == 'max' else '>='} {m.target:g}"
        ok = {True: "yes", False: "NO", None: "-"}[m.ok()]
        rows.append((name, f"{m.value:.4g}", tgt, m.unit, ok))
    w = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = [f"== {suite} =="]
    for i, r in enumerate(rows):
        lines.append("  ".join(c.ljust(w[j]) for j, c in enumerate(r)))
        if i == 0:
            lines.append("  ".join("-" * w[j] for j in range(5)))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m rmpl.bench", description=__doc__)
    p.add_argument("suites", nargs="+", metavar="SUITE", help=f"one or more of {', '.join(SUITES)}")
    p.add_argument("--json", type=Path, default=None, help="also write the metrics as JSON here")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (smoke check)")
    p.add_argument(
        "--checkpoint", type=Path, default=None,
        help="train: also time the update in this rmpl.train checkpoint's saved state",
    )  # fmt: skip
    args = p.parse_args(argv)
    bad = [s for s in args.suites if s not in SUITES]
    if bad:
        print(
            f"error: unknown benchmark suite {bad[0]!r}; allowed: {', '.join(SUITES)}",
            file=sys.stderr,
        )
        return 2
    mods = {s: importlib.import_module(f"rmpl.bench.{s}") for s in args.suites}
    takes = [s for s, m in mods.items() if "checkpoint" in inspect.signature(m.run).parameters]
    if args.checkpoint is not None:
        if not takes:
            print("error: --checkpoint is read by the train suite only", file=sys.stderr)
            return 2
        if not args.checkpoint.is_file():
            print(f"error: --checkpoint {args.checkpoint}: no such file", file=sys.stderr)
            return 2
    import torch

    torch.set_num_threads(1)
    out: dict[str, dict] = {}
    for suite, mod in mods.items():
        kwargs = {"checkpoint": args.checkpoint} if suite in takes and args.checkpoint else {}
        try:
            metrics = mod.run(quick=args.quick, **kwargs)
        except ValueError as e:
            if not kwargs:
                raise
            print(f"error: {e}", file=sys.stderr)
            return 2
        print(_table(suite, metrics), flush=True)
        for k, m in metrics.items():
            out[k] = {"value": m.value, "target": m.target, "unit": m.unit}
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
