import subprocess
import sys

from tvad_mini.__main__ import main


def test_help_lists_every_command():
    out = subprocess.run([sys.executable, "-m", "tvad_mini", "--help"], capture_output=True, text=True, check=True).stdout
    for command in ("exercises", "figures"):
        assert command in out


def test_figures_are_written(tmp_path):
    assert main(["figures", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "aliased_pair.png").stat().st_size > 1000
