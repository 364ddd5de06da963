"""docs/configuration.md from conf/: every config group and key, its default and its comment.

``python -m rmpl.report config --out docs/configuration.md``. Each yaml file is read twice: by
PyYAML for the values, and line by line for the comments. A key's line is its end-of-line
comment (with the comment lines under it that are indented past the key), else the comment
block right above it (not a file's header, nor a commented-out ``key: value``); the first
sentence of it. A group's options are its files; its default is the one conf/config.yaml's
defaults list names. Groups of one option get a table of keys; groups of several a table with
a column per option; the overlays (``experiment``, ``debug``) one line per option with what it
sets beyond its parent. Hydra's own groups (``hydra/...``) list their options only.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

CONF = Path(__file__).resolve().parents[2] / "conf"
COMMAND = "python -m rmpl.report config --out docs/configuration.md"
OVERLAYS = ("experiment", "debug")
_KEY = re.compile(r"^(\s*)([A-Za-z_][\w.\-]*)\s*:(.*)$")
_DEFAULT = re.compile(r"^-\s*(override\s+)?/?([\w/]+)\s*:(.*)$")  # - group: option  # comment
_OFF = re.compile(r"^#\s*[A-Za-z_]\w*:\s*\S+(\s+#.*)?$")  # a commented-out `key: value`
_SENTENCE = re.compile(r"(?<=[a-z0-9)%`])(?<!\bSec)(?<!\bFig)(?<!\bEq)(?<!\bvs)\.\s+(?=[A-Z])")
WIDTH = 180  # a longer comment is cut at a word there


@dataclass
class ConfFile:
    name: str  # the option (the file's stem)
    package: str | None  # "_global_" or None (the group's own package)
    header: str  # the comment lines at the top
    values: dict
    comments: dict[str, str] = field(default_factory=dict)  # dotted key -> comment
    flow: set[str] = field(default_factory=set)  # dotted keys written as {a: 1, ...}
    defaults: list = field(default_factory=list)


def _split_comment(rest: str) -> tuple[str, str]:
    """(value text, comment) of what follows ``key:`` on a line; quotes respected."""
    quote = None
    for i, ch in enumerate(rest):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or rest[i - 1].isspace()):
            return rest[:i].strip(), rest[i + 1 :].strip()
    return rest.strip(), ""


def first_sentence(text: str) -> str:
    """The first sentence of ``text``, at most about :data:`WIDTH` characters."""
    s = _SENTENCE.split(" ".join(text.split()), maxsplit=1)[0].strip()
    return s if len(s) <= WIDTH else s[: s.rfind(" ", 0, WIDTH)] + " ..."


def read_conf(path: Path) -> ConfFile:
    text = path.read_text()
    values = yaml.safe_load(text) or {}
    lines = text.splitlines()
    package, header, i = None, [], 0
    while i < len(lines) and lines[i].lstrip().startswith("#"):
        line = lines[i].strip()
        m = re.match(r"#\s*@package\s+(\S+)", line)
        if m:
            package = m[1]
        elif not line.lstrip("# ").startswith("python -m"):
            header.append(line.lstrip("#").strip())
        i += 1
    f = ConfFile(path.stem, package, " ".join(header).strip(), values)
    f.defaults = list(values.pop("defaults", []) or [])
    stack: list[tuple[int, str]] = []
    block: list[str] = []
    last: tuple[int, str] | None = None  # (indent, key) of the last key with an eol comment
    in_defaults = False
    for line in lines[i:]:
        stripped = line.strip()
        indent = len(line) - len(line.lstrip())
        if not stripped:
            block, last = [], None
            continue
        if stripped.startswith("#"):
            if last is not None and indent > last[0]:
                f.comments[last[1]] += " " + stripped.lstrip("#").strip()
            elif not _OFF.match(stripped):
                block.append(stripped.lstrip("#").strip())
                last = None
            continue
        if in_defaults and (indent > 0 or stripped.startswith("-")):
            d = _DEFAULT.match(stripped)
            if d and _split_comment(d[3])[1]:
                f.comments[f"defaults.{d[2]}"] = _split_comment(d[3])[1]
            continue
        m = _KEY.match(line)
        if not m:
            block, last = [], None
            continue
        key = m[2]
        in_defaults = indent == 0 and key == "defaults"
        if in_defaults:
            continue
        while stack and stack[-1][0] >= indent:
            stack.pop()
        path_key = ".".join([k for _, k in stack] + [key])
        value, comment = _split_comment(m[3])
        if comment:
            f.comments[path_key] = comment
            last = (indent, path_key)
        else:
            if block:
                f.comments[path_key] = " ".join(block)
            last = None
        block = []
        if value.startswith("{"):
            f.flow.add(path_key)
        elif not value:
            stack.append((indent, key))
    for key in list(f.flow):  # the mappings inside a flow mapping are flow too
        f.flow.update(_nested(_get(values, key), key))
    return f


def _get(values: dict, key: str):
    for k in key.split("."):
        values = values.get(k) if isinstance(values, dict) else None
    return values


def _nested(v, key: str) -> set[str]:
    if not isinstance(v, dict):
        return set()
    return {key}.union(*(_nested(x, f"{key}.{k}") for k, x in v.items()))


def fmt(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {fmt(x)}" for k, x in v.items()) + "}"
    return str(v)


def leaves(values: dict, flow: set[str], prefix: str = "") -> dict[str, object]:
    """Dotted key -> value; a flow mapping of scalars (``{a: 1, b: 2}``) stays one value."""
    out: dict[str, object] = {}
    for k, v in values.items():
        key = f"{prefix}{k}"
        scalars = isinstance(v, dict) and not any(isinstance(x, dict | list) for x in v.values())
        if isinstance(v, dict) and v and not (key in flow and scalars):
            out.update(leaves(v, flow, key + "."))
        else:
            out[key] = v
    return out


def config_defaults(conf: Path = CONF) -> dict[str, str | None]:
    """``{group: default option}`` from conf/config.yaml's defaults list."""
    out: dict[str, str | None] = {}
    for d in (yaml.safe_load((conf / "config.yaml").read_text()) or {}).get("defaults", []):
        if isinstance(d, dict):
            for k, v in d.items():
                out[k.removeprefix("override ").strip("/")] = v
    return out


def _overrides(conf: Path, group: str, option: str, seen: frozenset = frozenset()) -> dict:
    """The ``override /GROUP: X`` entries of ``group/option.yaml`` and of what it inherits."""
    path = conf / group / f"{option}.yaml"
    if not path.exists() or option in seen:
        return {}
    out: dict = {}
    for d in read_conf(path).defaults:
        if isinstance(d, str) and d != "_self_":
            out.update(_overrides(conf, group, d, seen | {option}))
        elif isinstance(d, dict):
            for k, v in d.items():
                if k.startswith("override /"):
                    out[k.removeprefix("override /")] = v
    return out


def resolved_group(group: str, experiment: str | None = None, conf: Path = CONF) -> str | None:
    """The option of ``group`` a plain ``experiment=NAME`` run gets: conf/config.yaml's default,
    then the default recipe's overrides, then the experiment's (and its parents')."""
    d = config_defaults(conf)
    choice = d.get(group)
    for g, opt in (("recipe", d.get("recipe")), ("experiment", experiment)):
        if opt:
            choice = _overrides(conf, g, opt).get(group, choice)
    return choice


def _groups(conf: Path) -> dict[str, list[Path]]:
    out: dict[str, list[Path]] = {}
    for p in sorted(conf.rglob("*.yaml")):
        if p.parent != conf:
            out.setdefault(p.parent.relative_to(conf).as_posix(), []).append(p)
    return out


def _cell(s: str) -> str:
    return s.replace("|", "\\|")


def _key_rows(files: list[ConfFile], prefix: str) -> list[str]:
    keys: dict[str, None] = {}
    cols = []
    for f in files:
        lv = leaves(f.values, f.flow)
        cols.append(lv)
        keys.update(dict.fromkeys(lv))
    rows = []
    for k in keys:
        meaning = next((f.comments[k] for f in files if k in f.comments), "")
        vals = " | ".join(f"`{_cell(fmt(c[k]))}`" if k in c else "" for c in cols)
        rows.append(f"| `{prefix}{k}` | {vals} | {_cell(first_sentence(meaning))} |")
    return rows


def _overlay_rows(files: list[ConfFile], prefix: str) -> list[str]:
    rows = []
    for f in files:
        parents = [d for d in f.defaults if isinstance(d, str) and d != "_self_"]
        over = [f"{k.removeprefix('override /')}={v}" for d in f.defaults if isinstance(d, dict)
                for k, v in d.items()]  # fmt: skip
        sets = [f"`{prefix}{k}={fmt(v)}`" for k, v in leaves(f.values, f.flow).items()
                if k != "name"]  # fmt: skip
        head = ", ".join([f"`{p}`" for p in parents] + [f"`{o}`" for o in over])
        what = " + ".join(x for x in (head, ", ".join(sets)) if x) or "nothing"
        rows.append(f"| `{f.name}` | {_cell(first_sentence(f.header))} | {_cell(what)} |")
    return rows


def render(conf: Path = CONF) -> str:
    defaults = config_defaults(conf)
    groups = _groups(conf)
    order = [g for g in defaults if g in groups] + [g for g in groups if g not in defaults]
    out = [
        "# Configuration",
        "",
        f"Generated from conf/ by `{COMMAND}`; do not edit (a test checks that it is current).",
        "Set a key with `KEY=VALUE` and pick an option of a group with `GROUP=OPTION` on any",
        "entry point (`python -m rmpl.train experiment=rpl_single perception=readout seed=0`).",
        "Groups are composed in the order below, then `experiment`, then `debug`; `_global_`",
        "options (experiment, recipe, perception, debug) set keys of other groups.",
        "",
        "| group | options (**default**) | what |",
        "|---|---|---|",
    ]
    files = {g: [read_conf(p) for p in groups[g]] for g in order}
    top = read_conf(conf / "config.yaml")
    top.values.pop("hydra", None)
    for g in order:
        d = defaults.get(g)
        names = [f.name for f in files[g]]
        if d and d not in names:
            names.insert(0, d)  # a plugin's option without a file here (hydra/launcher=joblib)
        opts = ", ".join(f"**`{n}`**" if n == d else f"`{n}`" for n in names)
        what = top.comments.get(f"defaults.{g}", "")
        if not what:  # the default option's header, or the only option's
            what = next((f.header for f in files[g] if f.name == d or len(files[g]) == 1), "")
        what = first_sentence(re.sub(r"\s*\(conf/[^)]*\)", "", what))
        out.append(f"| `{g}` | {opts} | {_cell(what)} |")
    out += ["", "## Top level (conf/config.yaml)", "| key | default | what |", "|---|---|---|"]
    out += _key_rows([top], "")
    for g in order:
        fs = files[g]
        glob = all(f.package == "_global_" for f in fs)
        prefix = "" if glob else g.replace("/", ".") + "."
        out += ["", f"## `{g}` (conf/{g}/)"]
        if g.startswith("hydra/"):
            out.append("Hydra plugin settings; the keys and their comments are in the files and "
                       "docs/scaling.md.")  # fmt: skip
            continue
        if g in OVERLAYS:
            out += ["| option | what | sets |", "|---|---|---|", *_overlay_rows(fs, prefix)]
            continue
        if len(fs) == 1:
            out += ["| key | default | what |", "|---|---|---|"]
        else:
            d = defaults.get(g)
            fs = sorted(fs, key=lambda f: f.name != d)
            names = " | ".join(f"`{f.name}`" + (" (default)" if f.name == d else "") for f in fs)
            out += [f"| key | {names} | what |", "|---|" + "---|" * len(fs) + "---|"]
        out += _key_rows(fs, prefix)
    return "\n".join(out) + "\n"
