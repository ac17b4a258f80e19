"""The shared plumbing: CLI discovery, profiles, atomic writes, checkpoints, SE3."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from adfa.core.config import config_from_dict, config_to_dict, override, select_profile
from adfa.core.errors import UserError
from adfa.core.fileio import atomic_path, load_checkpoint, save_checkpoint, write_json
from adfa.geometry.robotcar_se3 import build_se3_transform, se3_to_xyzrpy


@dataclasses.dataclass(frozen=True)
class _Conf:
    size: tuple[int, int] = (64, 128)
    steps: int = 10

    def validate(self):
        if self.steps < 1:
            raise UserError(f"steps must be at least 1, got {self.steps}")
        return self


def test_profiles_select_override_and_roundtrip():
    profiles = {"tiny": _Conf(), "demo": _Conf(steps=100)}
    assert select_profile(profiles, "demo").steps == 100
    with pytest.raises(UserError, match="unknown profile 'huge'.*demo, tiny"):
        select_profile(profiles, "huge")
    conf = override(profiles["tiny"], steps=5, size=None)
    assert conf == _Conf(steps=5)
    with pytest.raises(UserError, match="no setting colour"):
        override(conf, colour=1)
    with pytest.raises(UserError, match="steps must be at least 1, got 0"):
        override(conf, steps=0)  # an override is validated
    assert config_from_dict(_Conf, json.loads(json.dumps(config_to_dict(conf)))) == conf


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.json"
    write_json(target, {"a": 1})
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_checkpoint_kind_is_checked(tmp_path):
    torch = pytest.importorskip("torch")
    path = tmp_path / "model.pt"
    save_checkpoint(path, "day-depth", {"w": torch.ones(2)}, {"arch": "resnet18"})
    state, meta = load_checkpoint(path, "day-depth")
    assert torch.equal(state["w"], torch.ones(2)) and meta == {"arch": "resnet18"}
    with pytest.raises(UserError, match="holds a 'day-depth' model, expected 'night-encoder'"):
        load_checkpoint(path, "night-encoder")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(UserError, match="junk.pt: not a readable checkpoint"):
        load_checkpoint(tmp_path / "junk.pt", "day-depth")


def test_se3_roundtrip_and_convention():
    pose = np.array([1.0, -2.0, 0.5, 0.1, -0.2, 2.5])
    assert np.allclose(se3_to_xyzrpy(build_se3_transform(pose)), pose)
    # yaw of +90 degrees turns the x axis (forward) onto y (right / east).
    t = build_se3_transform([0, 0, 0, 0, 0, np.pi / 2])
    assert np.allclose(t[:3, :3] @ [1, 0, 0], [0, 1, 0])


@pytest.mark.parametrize("script", ["adfa", "vpr-night"])
def test_console_scripts_list_their_commands(script):
    module = {"adfa": "adfa.cli", "vpr-night": "vpr_night.cli"}[script]
    out = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert f"usage: {script}" in out.stdout


def test_run_dir_resume_rules(tmp_path):
    from adfa.core.runs import RunDir

    run = RunDir(tmp_path / "run")
    run.start("day-depth", {}, {"lr": 1e-4}, 0, False, preprocessing=None, profile="tiny")
    run.log({"step": 1, "loss": 0.5})  # a started run (one that never logged a step is replaced)
    with pytest.raises(UserError, match="pass --resume"):
        run.start("day-depth", {}, {"lr": 1e-4}, 0, False, preprocessing=None, profile="tiny")
    with pytest.raises(UserError, match="changed: lr"):
        run.start("day-depth", {}, {"lr": 1e-3}, 0, True, preprocessing=None, profile="tiny")
    run.start("day-depth", {}, {"lr": 1e-4}, 0, True, preprocessing=None, profile="tiny")
    with open(run.log_path, "a") as f:
        f.write('{"step": 2, "lo')  # a kill mid-line
    assert run.read_log() == [{"step": 1, "loss": 0.5}]
    assert run.latest_checkpoint() is None


def test_atomic_files_get_ordinary_permissions(tmp_path):
    import os
    import stat

    write_json(tmp_path / "a.json", {})
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o666 & ~umask


PRODUCT = ("adfa", "baselines", "vpr_night")


def product_modules() -> dict:
    """Every module of the product packages by dotted name (a package by its own name)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    modules = {}
    for package in PRODUCT:
        for path in (root / package).rglob("*.py"):
            name = ".".join(path.relative_to(root).with_suffix("").parts)
            modules[name.removesuffix(".__init__")] = path
    return modules


def imported_modules(path, modules) -> set[str]:
    """The product modules `path` imports, at module level or inside functions (`from P import M` of a module M
    imports P.M; of a name, P)."""
    import ast

    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            subs = {f"{node.module}.{a.name}" for a in node.names}
            found |= (subs & modules.keys()) or {node.module}
            found |= {node.module} if subs - modules.keys() else set()
    return {name for name in found if name.split(".")[0] in PRODUCT}


def layer_table() -> dict[str, set[str]]:
    """docs/architecture.md's layer table: package -> the packages it may import."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text()
    table = text.split("<!-- layer-table -->")[1].split("<!-- /layer-table -->")[0]
    rows = {}
    for line in table.strip().splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows[cells[0].strip("`")] = set(re.findall(r"`([\w.]+)`", cells[2]))
    return rows


def unit(module: str, table) -> str:
    """The package of the layer table that holds `module`: the longest one that is a prefix of its name."""
    parts = module.split(".")
    return next(".".join(parts[:n]) for n in range(len(parts), 0, -1) if ".".join(parts[:n]) in table)


def test_every_import_follows_the_layer_table():
    """Every import of every product module is one its package's row of docs/architecture.md allows."""
    table, modules = layer_table(), product_modules()
    offences = []
    for name, path in modules.items():
        own = unit(name, table)
        for imported in sorted(imported_modules(path, modules)):
            target = unit(imported, table)
            if target != own and target not in table[own]:
                offences.append(f"{name} ({own}) imports {imported} ({target})")
    assert not offences, "\n".join(offences)


def test_no_import_cycle():
    """No product module reaches itself through the modules it imports (Tarjan's strongly connected parts)."""
    modules = product_modules()
    graph = {name: imported_modules(path, modules) & modules.keys() for name, path in modules.items()}
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v] - {v}:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = set()
            while not part or v not in part:
                part.add(stack.pop())
            on_stack.difference_update(part)
            if len(part) > 1:
                cycles.append(sorted(part))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_inference_imports_no_training():
    """Every adfa.inference module, and loading the shipped night run (its day run with it), leave
    adfa.train_day, adfa.train_night and adfa.training unimported."""
    from pathlib import Path

    night_run = Path(__file__).resolve().parents[1] / "weights" / "reference" / "adfa"
    code = f"""
import pkgutil, sys
import adfa.inference
for module in pkgutil.iter_modules(adfa.inference.__path__):
    __import__("adfa.inference." + module.name)
adfa.inference.predictor.load_predictor({str(night_run)!r})
print(sorted(m for m in sys.modules if m.split(".")[:2] in (["adfa", "train_day"], ["adfa", "train_night"],
                                                           ["adfa", "training"])))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_plugin_commands_and_predictors_are_registered():
    from importlib.metadata import entry_points

    assert "baselines.depth.commands.train_cyclegan" in {ep.value for ep in entry_points(group="adfa.commands")}
    from adfa.core.run_kinds import DAY_DEPTH, MONODEPTH2, NIGHT_ENCODER

    # every run kind that predicts depth, built in or contributed, is found the one way
    predictors = {ep.name: ep for ep in entry_points(group="adfa.predictors")}
    assert {DAY_DEPTH, NIGHT_ENCODER, MONODEPTH2, "cyclegan"} <= set(predictors)
    assert all(callable(ep.load()) for ep in predictors.values())


def test_commands_are_thin_wrappers_of_at_most_80_lines():
    """Each command parses its flags and calls the API (adfa.api, vpr_night.api): no orchestration in them."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    long = {str(path.relative_to(root)): n for folder in ("adfa/commands", "vpr_night/commands")
            for path in sorted((root / folder).glob("*.py"))
            if (n := len(path.read_text().splitlines())) > 80}
    assert not long, f"command modules over 80 lines: {long}"
