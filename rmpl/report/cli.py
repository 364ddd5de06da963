"""The command line of :mod:`rmpl.report` (its docstring): bad input is one line, exit 2."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rmpl.archive import DATA
from rmpl.report.runs import WINDOW, ReportError

COMMANDS = ("results", "config")


def _runs(argv: list[str]) -> int:
    from rmpl.report.summary import make_report

    p = argparse.ArgumentParser(prog="python -m rmpl.report",
                                description="figures and a Markdown summary of training runs")  # fmt: skip
    p.add_argument("dirs", nargs="+", type=Path, help="run or sweep directories")
    p.add_argument(
        "--out", type=Path, default=None, help="output directory (default: the first DIR)"
    )
    p.add_argument("--window", type=int, default=WINDOW, help="running-mean window in episodes")
    p.add_argument(
        "--group-by", default="experiment", choices=("experiment", "dir"),
        help="one curve per experiment name, or per run directory name without its seed",
    )  # fmt: skip
    p.add_argument(
        "--max-step", type=int, default=None,
        help="drop every episode and evaluation after this many env steps (equal budgets)",
    )  # fmt: skip
    args = p.parse_args(argv)
    if args.window <= 0:
        raise ReportError(f"--window={args.window} must be a positive integer")
    res = make_report(args.dirs, args.out, args.window, args.group_by, args.max_step)
    print(res["table"])
    for s in res["sample_efficiency"]:
        print(s)
    print(f"wrote {len(res['files'])} files to {res['files'][0].parent}")
    return 0


def _results(argv: list[str]) -> int:
    from rmpl.report import results

    p = argparse.ArgumentParser(prog="python -m rmpl.report results",
                                description="docs/results.md from the evaluation files rows.yaml names")  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("docs/results.md"))
    p.add_argument("--data", type=Path, default=DATA,
                   help="the results data, runs/ and eval/ (rmpl/archive.py; default docs/data)")  # fmt: skip
    p.add_argument("--rows", type=Path, default=results.ROWS)
    p.add_argument("--prior", type=Path, default=results.PRIOR)
    p.add_argument("--embed", type=Path, nargs="*", default=None,
                   help="pages whose marked blocks get compact tables (default: method.md beside --out)")  # fmt: skip
    a = p.parse_args(argv)
    docs = a.embed if a.embed is not None else [a.out.parent / "method.md"]
    text = results.write(
        a.out, a.data, tuple(d for d in docs if d.is_file()), rows=a.rows, prior=a.prior
    )
    print(f"wrote {a.out} ({len(text.splitlines())} lines)")
    return 0


def _config(argv: list[str]) -> int:
    from rmpl.report import confdoc

    p = argparse.ArgumentParser(prog="python -m rmpl.report config",
                                description="docs/configuration.md from conf/")  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("docs/configuration.md"))
    p.add_argument("--conf", type=Path, default=confdoc.CONF)
    a = p.parse_args(argv)
    if not (a.conf / "config.yaml").is_file():
        raise ReportError(f"--conf={a.conf}: no config.yaml there")
    text = confdoc.render(a.conf)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(text)
    print(f"wrote {a.out} ({len(text.splitlines())} lines)")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    run = {"results": _results, "config": _config}.get(argv[0] if argv else "", None)
    try:
        return run(argv[1:]) if run else _runs(argv)
    except ReportError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
