"""One check per setting (the checked-configs issue, item 1): the same bad
values given to ``ipp train --check`` in a TOML config and to
``ipp.env.PlannerSelectionEnv`` are refused with the same message, because
both call the check of the crate that owns the setting (the episode:
ipp-planners; the reward: ipp-env; the split: ipp-fields).

The TOML side runs the ``ipp`` binary: ``$IPP_BIN``, or
``target/release/ipp`` as the README's test command builds it (CI runs
pytest after it)."""

import os
import subprocess

import pytest
from conftest import DATASET, ROOT

from ipp.env import PlannerSelectionEnv


def ipp_binary():
    path = os.environ.get("IPP_BIN") or str(ROOT / "target" / "release" / "ipp")
    if not os.path.exists(path):
        if os.environ.get("CI"):
            pytest.fail(f"{path} is missing: run `cargo test --workspace --release` first")
        pytest.skip(f"{path} is missing: build it (cargo build --release -p ipp-runner) or set IPP_BIN")
    return path


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(v)


# (case, PlannerSelectionEnv keywords); the TOML config holds the same.
CASES = [
    ("budget over the cap", {"budget": 300}),
    ("budget at the seeds", {"budget": 3}),
    ("seed twice", {"seeds": [(1, 1), (2, 2), (1, 1)]}),
    ("seed off the grid", {"seeds": [(1, 1), (40, 2)]}),
    ("no seeds", {"seeds": []}),
    ("action twice", {"actions": [2, 2]}),
    ("no actions", {"actions": []}),
    ("split kind", {"split_kind": "bogus"}),
    ("reward scale", {"reward": {"scale": 1e308}}),
    ("reward beta", {"reward": {"beta": -1.0}}),
    ("reward lambda", {"reward": {"kind": "improvement", "lambda": -1.0}}),
    ("reward undefined", {"reward": {"c": 1.0}}),
    ("reward first decision", {"reward": {"c": 1.2, "beta": 500.0}}),
    ("reward kind", {"reward": {"kind": "bogus"}}),
    ("reward key", {"reward": {"foo": 1}}),
    ("reward type", {"reward": {"scale": "big"}}),
    ("belief kind", {"belief": {"kind": "bogus"}}),
    ("belief key", {"belief": {"kind": "learned", "sill": 1.0}}),
    ("belief nugget", {"belief": {"kind": "learned", "nugget": -1.0}}),
    ("belief shrinkage", {"belief": {"kind": "learned", "shrinkage": 2.0}}),
    ("belief drift", {"belief": {"kind": "drift"}}),
]


def toml_config(kw):
    lines = [f'dataset = "{DATASET}"', f"actions = {toml_value(kw.get('actions', [2, 1]))}"]
    if "split_kind" in kw:
        lines.append(f"split = {toml_value(kw['split_kind'])}")
    for key in ("budget", "seeds"):
        if key in kw:
            lines.append(f"{key} = {toml_value(kw[key])}")
    if "belief" in kw:
        pairs = ", ".join(f"{k} = {toml_value(v)}" for k, v in kw["belief"].items())
        lines.append(f"belief = {{ {pairs} }}")
    if "reward" in kw:
        lines.append("[reward]")
        lines += [f"{k} = {toml_value(v)}" for k, v in kw["reward"].items()]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("name,kw", CASES, ids=[c[0] for c in CASES])
def test_toml_and_python_refuse_alike(name, kw, tmp_path):
    with pytest.raises(ValueError) as python:
        PlannerSelectionEnv(dataset=DATASET, **kw)
    message = str(python.value)
    config = tmp_path / "bad.toml"
    config.write_text(toml_config(kw))
    out = subprocess.run([ipp_binary(), "train", "--check", "--config", str(config)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2, (out.returncode, out.stdout, out.stderr)
    # The same refusal: Python's message (less the name of the argument it
    # came in, "reward: ", "belief: " or "split_kind: ", where TOML names
    # the line) is
    # in the TOML error line.
    core = message
    if core not in out.stderr:
        for prefix in ("split_kind: ", "reward: ", "belief: "):
            core = core.removeprefix(prefix)
    assert core in out.stderr, (message, out.stderr)
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
