"""The library's shape: no import cycle, models/ below everything that uses it, torch's
process-wide settings made once at import."""
import ast
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

import tvad_mini as tv

PACKAGE = Path(tv.__file__).resolve().parent


def module_name(path: Path) -> str:
    parts = ("tvad_mini",) + path.relative_to(PACKAGE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def resolve(importer: str, is_package: bool, level: int, name: str | None) -> str:
    base = importer.split(".") if is_package else importer.split(".")[:-1]
    base = base[:len(base) - (level - 1)] if level > 1 else base
    return ".".join(base + ([name] if name else []))


def import_graph() -> dict[str, set[str]]:
    """Every tvad_mini module -> the tvad_mini modules it imports (anywhere in the file)."""
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = resolve(name, path.name == "__init__.py", node.level, node.module) if node.level else node.module
                for alias in node.names:     # `from . import x` may name a submodule
                    candidate = f"{base}.{alias.name}"
                    targets.add(candidate if candidate in modules else base)
            elif isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def test_no_import_cycle():
    graph = import_graph()
    done, path = set(), []

    def visit(node):
        if node in path:
            raise AssertionError("import cycle: " + " -> ".join(path[path.index(node):] + [node]))
        if node in done:
            return
        path.append(node)
        for target in sorted(graph[node]):
            visit(target)
        path.pop()
        done.add(node)

    for node in sorted(graph):
        visit(node)


def test_models_import_nothing_from_above():
    below = {"tvad_mini.arrays", "tvad_mini.files", "tvad_mini.settings"}
    for name, targets in import_graph().items():
        if name.startswith("tvad_mini.models"):
            outside = {t for t in targets if not t.startswith("tvad_mini.models")} - below
            assert not outside, f"{name} imports {sorted(outside)}"


def threads_after(statement: str, env: dict) -> subprocess.CompletedProcess:
    code = f"{statement}; import torch; print(torch.get_num_threads(), torch.get_num_interop_threads() > 0)"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={k: v for k, v in {**os.environ, **env}.items() if v is not None})


def test_one_torch_thread_by_default_and_tvad_threads_overrides():
    for entry in ("import tvad_mini as tv; tv.make_model", "from tvad_mini.models.decoder import Decoder",
                  "import tvad_mini.tracking", "import tvad_mini.envs"):
        assert threads_after(entry, {"TVAD_THREADS": None}).stdout.split()[0] == "1", entry
    assert threads_after("import tvad_mini as tv; tv.LQR", {"TVAD_THREADS": "2"}).stdout.split()[0] == "2"
    bad = threads_after("import tvad_mini.models", {"TVAD_THREADS": "many"})
    assert bad.returncode != 0 and "TVAD_THREADS" in bad.stderr


def test_help_does_not_load_torch():
    code = "import sys; from tvad_mini.__main__ import build_parser; build_parser(); print('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"


def test_library_functions_leave_the_thread_count_alone(env):
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        data = tv.collect(env, 6, 4, seed=0)
        model = tv.make_model("ad", env, hidden=8)
        tv.train(model, data, steps=2, progress=False)
        model.embed(data.obs[:2, 0])
        tracker = tv.LatentTracker(model, n_candidates=4)
        tracker.reset(data.obs[:2, 0])
        tracker.update(np.zeros((2, 2)), data.obs[:2, 1])
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_public_names_survive_importing_every_module():
    """tvad_mini loads its public names lazily; no submodule may share a name with one of them,
    or importing that submodule would replace the function on the package."""
    import importlib
    import types
    for name in import_graph():
        importlib.import_module(name)
    for name in tv._EXPORTS:
        assert not isinstance(getattr(tv, name), types.ModuleType), name


def test_no_tab_or_other_control_character_in_course_text():
    r"""A TAB in a notebook's "$\theta$" (a Python string without r) renders as "heta": no
    control character but the newline in any notebook cell, nor in a string literal of the
    library (but the escape that starts a terminal colour)."""
    import json
    import re
    control = re.compile(r"[\x00-\x09\x0b-\x1f\x7f]")
    root = Path(tv.__file__).resolve().parent.parent
    for folder in ("notebooks", "solutions", "exercises"):
        for path in sorted((root / folder).glob("*.ipynb")):
            for i, cell in enumerate(json.loads(path.read_text())["cells"]):
                assert not control.search("".join(cell["source"])), f"{path.name} cell {i}"
    for path in sorted((root / "tvad_mini").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                assert not control.search(re.sub(r"\n|\x1b\[[0-9;]*m", "", node.value)), f"{path.name} line {node.lineno}"


WORLD_CLASSES = {"MovingBlock", "RodGrasp", "TactileCartpole"}     # Env, the interface, names no world


def branches_on_the_world(tree: ast.AST) -> list[int]:
    """Lines that ask which world they were given: isinstance(_, <a world class>), hasattr(env
    or world, _), or a world's name compared with a world's name."""
    from tvad_mini.envs import WORLDS
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("isinstance", "hasattr"):
            names = {n.id for arg in node.args for n in ast.walk(arg) if isinstance(n, ast.Name)}
            if (node.func.id == "isinstance" and names & WORLD_CLASSES) or \
                    (node.func.id == "hasattr" and names & {"env", "world"}):
                lines.append(node.lineno)
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            if any(isinstance(s, ast.Attribute) and s.attr in ("name", "env_name") for s in sides) and \
                    any(isinstance(s, ast.Constant) and s.value in WORLDS for s in sides):
                lines.append(node.lineno)
    return lines


def test_only_the_worlds_their_protocols_and_the_recipes_know_which_world_they_were_given():
    allowed = ("tvad_mini.envs", "tvad_mini.protocols", "tvad_mini.recipes")
    found = {}
    for path in PACKAGE.rglob("*.py"):
        name = module_name(path)
        if not name.startswith(allowed) and branches_on_the_world(ast.parse(path.read_text())):
            found[name] = branches_on_the_world(ast.parse(path.read_text()))
    assert not found, f"these modules branch on which world they were given (lines): {found}"
    assert branches_on_the_world(ast.parse("if hasattr(env, 'trial'): pass\nisinstance(w, RodGrasp)\n"
                                           "if model.env_name == 'rod': pass")) == [1, 2, 3]


def named_worlds(tree: ast.AST, names: set) -> list[int]:
    """Lines with a string literal that is one of `names` (a world, a recipe or a task)."""
    return [node.lineno for node in ast.walk(tree) if isinstance(node, ast.Constant) and node.value in names]


def test_worlds_recipes_and_tasks_are_found_not_listed():
    """A world is its envs/ module (WORLD, RECIPES) and its protocol module (WORLD, BOUNDS,
    TASKS): they are found, so no other module lists them. Only the worlds, their protocols, the
    problem sets (each about one world), the explorers (each of one world) and the command
    line's README figure (the moving block) name a world, a recipe or a task."""
    from tvad_mini import envs, protocols, recipes
    from tvad_mini.__main__ import task_help
    assert envs.WORLDS == {module.WORLD.name: module.WORLD for module in envs.MODULES}
    assert {module.__name__.split(".")[-1] for module in envs.MODULES} == {p.stem for p in (PACKAGE / "envs").glob("*.py")} - {"__init__", "base"}
    assert recipes.RECIPES == {name: r for module in envs.MODULES for name, r in getattr(module, "RECIPES", {}).items()}
    assert {module.WORLD for module in protocols.world_protocols()} == set(envs.WORLDS)
    assert all(f"{name}: {task.about}" in task_help() for name, task in protocols.tasks().items())
    names = set(envs.WORLDS) | set(recipes.RECIPES) | set(protocols.tasks())
    allowed = ("tvad_mini.envs", "tvad_mini.protocols", "tvad_mini.course", "tvad_mini.widgets", "tvad_mini.__main__")
    found = {module_name(path): named_worlds(ast.parse(path.read_text()), names) for path in PACKAGE.rglob("*.py")
             if not module_name(path).startswith(allowed)}
    assert not {name: lines for name, lines in found.items() if lines}, f"these modules name a world, recipe or task: {found}"
    assert named_worlds(ast.parse("make_env('rod')\nRECIPES = {'rod_bubbles': 1}\nx = 'rods'"), names) == [1, 2]


def test_every_world_declares_the_whole_interface():
    from tvad_mini.envs import Env, make_env
    worlds = [make_env("moving_block"), make_env("moving_block", window="full"), make_env("rod", sensor="gelslim"),
              make_env("cartpole")]
    methods = ["check_states", "sample_states", "goal_states", "sample_actions_in_bounds", "observe", "step",
               "pose_error", "draw"]
    for env in worlds:
        for name in methods:
            assert getattr(type(env), name) is not getattr(Env, name), (env.name, name)
        rng = np.random.default_rng(0)
        states, goals = env.sample_states(5, rng), env.goal_states(5, rng)
        for box in (env.state_low, env.state_high, env.distinct, env.scan_step):
            assert np.shape(box) == (env.state_dim,)
        assert np.all(env.check_states(goals) == goals) and env.pose_error(states, goals).shape == (5,)
        assert len(env.state_labels) == env.state_dim and all(isinstance(label, str) for label in env.state_labels)
        assert env.error_unit in ("cells", "mm")
        assert np.all((states >= env.state_low) & (states <= env.state_high))


def test_float_kernels_are_pinned_to_avx2_only_on_avx512_cpus(tmp_path):
    from tvad_mini.runtime import cpu_flags, kernel_pins
    assert kernel_pins({"avx2", "fma", "avx512f", "avx512bw"}) == {"MKL_CBWR": "AVX2", "ATEN_CPU_CAPABILITY": "avx2"}
    assert kernel_pins({"avx2", "fma"}) == {} and kernel_pins(set()) == {}      # AVX2-only, ARM: as they are
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nflags\t\t: fpu avx2 avx512f\n")
    assert cpu_flags(info) == {"fpu", "avx2", "avx512f"} and cpu_flags(tmp_path / "missing") == set()
    done = subprocess.run([sys.executable, "-c", "import os, tvad_mini.arrays; print(os.environ.get('MKL_CBWR'))"],
                          capture_output=True, text=True, env={**os.environ, "MKL_CBWR": "COMPATIBLE"})
    assert done.stdout.strip() == "COMPATIBLE"                                     # a value the user set wins
