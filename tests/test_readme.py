"""The README's commands are the ones CI runs."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_command(marker: str) -> str:
    """The line after `<!-- marker -->` inside the README's code block."""
    text = (ROOT / "README.md").read_text()
    match = re.search(rf"<!-- {marker} -->\n```bash\n(.+)\n```", text)
    assert match, f"README.md has no {marker} command block"
    return match.group(1)


def test_ci_runs_the_readme_test_command():
    ci_lines = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci_lines[-1] == readme_command("test")


def test_ci_installs_with_the_readme_install_command():
    assert "pip install -r environment.txt" in readme_command("install")
    assert any("-r environment.txt" in line for line in (ROOT / ".ci" / "run").read_text().splitlines())


def test_ci_installs_the_instructors_pinned_tools_as_the_readme_says():
    assert readme_command("instructor") == "pip install -r instructor.txt"
    assert any(line.startswith("pip install") and "-r instructor.txt" in line
               for line in (ROOT / ".ci" / "run").read_text().splitlines())
    lines = [line for line in (ROOT / "instructor.txt").read_text().splitlines() if line and not line.startswith("#")]
    assert lines[0] == "-r environment.txt" and all(re.fullmatch(r"[\w-]+==[\w.]+", line) for line in lines[1:])
