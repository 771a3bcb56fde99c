"""Results pages: written by `reproduce --docs` from a task's results, and checked for staleness."""
import matplotlib.pyplot as plt
import pytest

from tvad_mini import recipes, results_pages
from tvad_mini.__main__ import main
from tvad_mini.protocols import tasks
from tvad_mini.tasks import Task


def measure(quick=False, progress=False):
    return {"seconds": 12.0, "value": 0.25}


def figures(results, out):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, results["value"]])
    fig.savefig(out / "curve.png")
    plt.close(fig)
    return [out / "curve.png"]


TOY = Task(measure, lambda results: f"| ours | paper |\n|---|---|\n| {results['value']:.2f} | 0.30 |", "A toy table",
           figures, recipes=("rod_bubbles",))


def test_a_page_holds_the_command_the_machine_the_tables_the_figures_and_a_stamp(tmp_path):
    path = results_pages.write_page("toy", TOY, measure(), tmp_path / "results", jobs=2)
    text = path.read_text()
    assert path == tmp_path / "results" / "toy.md" and (tmp_path / "results" / "toy" / "curve.png").exists()
    assert text.startswith(f"<!-- results page of task toy, stamp {results_pages.stamp(TOY)} -->\n# A toy table\n")
    assert "`python -m tvad_mini reproduce toy --jobs 2 --docs" in text and "in 12 s, on " in text and " cores, " in text
    assert "| 0.25 | 0.30 |" in text and "![curve](toy/curve.png)" in text
    assert results_pages.stale_pages({"toy": TOY}, tmp_path / "results") == {}


def test_a_changed_recipe_or_protocol_makes_the_page_stale_with_the_command_to_run(tmp_path, monkeypatch):
    results_pages.write_page("toy", TOY, measure(), tmp_path)
    changed = {**recipes.RECIPES["rod_bubbles"], "data": {**recipes.RECIPES["rod_bubbles"]["data"], "policy": "uniform"}}
    monkeypatch.setitem(recipes.RECIPES, "rod_bubbles", changed)
    stale = results_pages.stale_pages({"toy": TOY}, tmp_path)
    assert "toy.md is older than its protocol or its recipes" in stale["toy"]
    assert "`python -m tvad_mini reproduce toy --jobs 2 --docs" in stale["toy"]
    monkeypatch.undo()
    assert results_pages.stale_pages({"toy": TOY}, tmp_path) == {}
    monkeypatch.setattr(results_pages.inspect, "getsource", lambda module: "another protocol")
    assert "older than its protocol" in results_pages.stale_pages({"toy": TOY}, tmp_path)["toy"]
    assert "missing" in results_pages.stale_pages({"other": TOY}, tmp_path)["other"]


def test_only_the_recipes_a_task_measures_make_its_page_stale(tmp_path, monkeypatch):
    results_pages.write_page("toy", TOY, measure(), tmp_path)
    other = {**recipes.RECIPES["rod_gelslim"], "data": {**recipes.RECIPES["rod_gelslim"]["data"], "policy": "uniform"}}
    monkeypatch.setitem(recipes.RECIPES, "rod_gelslim", other)
    monkeypatch.setitem(recipes.RECIPES, "lesson_only", {**recipes.RECIPES["rod_bubbles"]})
    assert results_pages.stale_pages({"toy": TOY}, tmp_path) == {}
    monkeypatch.setitem(recipes.RECIPES, "rod_bubbles", other)
    assert "older than its protocol or its recipes" in results_pages.stale_pages({"toy": TOY}, tmp_path)["toy"]


def test_a_task_naming_no_recipe_is_refused():
    with pytest.raises(ValueError, match=r"task.recipes names no recipe: \['rod_nowhere'\]"):
        results_pages.stamp(Task(measure, str, "A toy", recipes=("rod_bubbles", "rod_nowhere")))


def test_a_task_stamp_covers_the_protocols_it_takes_from():
    names = [module.__name__ for module in results_pages.protocol_modules(tasks()["aliasing-cost"])]
    assert {"tvad_mini.protocols.aliasing_cost", "tvad_mini.protocols.rod", "tvad_mini.protocols.cartpole"} <= set(names)
    assert [m.__name__ for m in results_pages.protocol_modules(tasks()["rod"])] == ["tvad_mini.protocols.rod"]


def test_docs_needs_the_full_protocol_and_a_folder(tmp_path, capsys):
    for argv, message in [(["--quick", "--docs", str(tmp_path)], "leave out --quick"),
                          (["--docs", str(tmp_path / "a_file")], "must be a folder")]:
        (tmp_path / "a_file").write_text("")
        with pytest.raises(SystemExit):
            main(["reproduce", "rod", *argv])
        assert message in capsys.readouterr().err


def test_every_results_page_is_current():
    """Every task has its page, measured with the current protocol and recipes; a missing or
    older page fails, naming the command that writes it (again)."""
    stale = results_pages.stale_pages(tasks())
    assert not stale, "\n".join(stale.values())
