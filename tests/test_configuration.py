"""docs/configuration.md: generated from conf/ (rmpl.report.confdoc), complete and current."""

from pathlib import Path

import yaml

from rmpl.report import confdoc
from rmpl.report.cli import main

ROOT = Path(__file__).resolve().parent.parent


def test_docs_configuration_md_is_current():
    want = confdoc.render(ROOT / "conf")
    got = (ROOT / "docs" / "configuration.md").read_text()
    assert got == want, f"docs/configuration.md is out of date with conf/: run `{confdoc.COMMAND}`"


def test_every_group_option_and_key_is_documented():
    text = confdoc.render(ROOT / "conf")
    for path in sorted((ROOT / "conf").rglob("*.yaml")):
        group = path.parent.relative_to(ROOT / "conf").as_posix()
        if group.startswith("hydra"):
            assert f"`{path.stem}`" in text  # Hydra's own: the options only
            continue
        f = confdoc.read_conf(path)
        prefix = "" if f.package == "_global_" or group == "." else group + "."  # ".": config.yaml
        for key in confdoc.leaves(f.values, f.flow):
            if key != "name" and not key.startswith("hydra."):
                assert f"`{prefix}{key}" in text, (path, key)
        if group != ".":
            assert f"`{path.stem}`" in text, path


def test_comments_values_and_defaults_are_read_from_the_lines(tmp_path):
    conf = tmp_path / "conf"
    (conf / "env").mkdir(parents=True)
    (conf / "experiment").mkdir()
    (conf / "perception").mkdir()
    (conf / "config.yaml").write_text(
        "defaults:\n  - env: scene    # the scene\n  - perception: a\n  - _self_\n"
        "  - experiment: null\nseed: 0              # the seed\n"
    )
    (conf / "env" / "scene.yaml").write_text(
        "# The scene. More words.\n"
        "size: 64             # pixels; not 128. Another sentence.\n"
        "shapes: [cube, ball]\n"
        "mode: none           # none | a | b: what it does\n"
        "                     # (continued here)\n"
        "# The leaf block above a key.\n"
        "leaf: false\n"
        "# leaf_gain: 2.0     # a commented-out key: not a comment of anything\n"
        "nested:\n"
        "  depth: 0.05        # m\n"
        "  cnn: {scenes: 10, init: vae}   # flow: one row\n"
    )
    for name, margin in (("a", 0.0), ("b", 0.05)):
        (conf / "perception" / f"{name}.yaml").write_text(
            f"# @package _global_\n# Perception {name}.\nobs:\n  margin: {margin}\n"
        )
    (conf / "experiment" / "base.yaml").write_text(
        "# @package _global_\ndefaults:\n  - override /perception: b\nname: base\nenv:\n  size: 32\n"
    )
    (conf / "experiment" / "child.yaml").write_text(
        "# @package _global_\n# A child (Sec. 2). It inherits.\ndefaults:\n  - base\n  - _self_\n"
        "name: child\n"
    )
    f = confdoc.read_conf(conf / "env" / "scene.yaml")
    assert f.header == "The scene. More words." and f.package is None
    assert f.comments["size"] == "pixels; not 128. Another sentence."
    assert confdoc.first_sentence(f.comments["size"]) == "pixels; not 128"
    assert f.comments["mode"] == "none | a | b: what it does (continued here)"
    assert f.comments["leaf"] == "The leaf block above a key."
    assert "leaf_gain" not in " ".join(f.comments.values())
    assert f.comments["nested.depth"] == "m"
    lv = confdoc.leaves(f.values, f.flow)
    assert lv["nested.cnn"] == {"scenes": 10, "init": "vae"} and lv["nested.depth"] == 0.05
    assert confdoc.config_defaults(conf) == {"env": "scene", "perception": "a", "experiment": None}
    assert confdoc.resolved_group("perception", None, conf) == "a"
    assert confdoc.resolved_group("perception", "child", conf) == "b"  # through its parent
    text = confdoc.render(conf)
    assert "| `env` | **`scene`** | the scene |" in text
    assert "| `env.size` | `64` | pixels; not 128 |" in text
    assert "| `env.nested.cnn` | `{scenes: 10, init: vae}` | flow: one row |" in text
    assert "| `obs.margin` | `0.0` | `0.05` |  |" in text  # a column per option, default first
    assert "| `child` | A child (Sec. 2) | `base` |" in text  # its parent, nothing of its own
    assert "| `base` |  | `perception=b` + `env.size=32` |" in text
    out = tmp_path / "configuration.md"
    assert main(["config", "--conf", str(conf), "--out", str(out)]) == 0
    assert out.read_text() == text
    assert yaml.safe_load((conf / "config.yaml").read_text())["seed"] == 0
