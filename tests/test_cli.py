import subprocess
import sys

from tvad_mini.__main__ import main


def test_help_lists_every_command():
    out = subprocess.run([sys.executable, "-m", "tvad_mini", "--help"], capture_output=True, text=True, check=True).stdout
    for command in ("exercises", "course", "figures"):
        assert command in out


def test_figures_are_written(tmp_path):
    assert main(["figures", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "aliased_pair.png").stat().st_size > 1000


def test_bad_arguments_are_one_line_errors_before_any_work(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    cases = [["reproduce", "rod", "--jobs", "0"], ["reproduce", "rod", "--jobs", "-1"],
             ["reproduce", "latent-analysis", "--jobs", "2"], ["reproduce", "moving-block", "--out", str(a_file)],
             ["reproduce", "rod", "--quick", "--json", str(tmp_path / "missing" / "r.json")],
             ["figures", "--out", str(a_file)], ["exercises", "--check", "--solutions", str(tmp_path / "missing")],
             ["exercises", "--solutions", str(tmp_path)], ["exercises", "--exercises", str(a_file)],
             ["course", str(a_file)], ["course", str(tmp_path / "course"), "--solutions", str(tmp_path)]]
    for argv in cases:
        done = subprocess.run([sys.executable, "-m", "tvad_mini", *argv], capture_output=True, text=True, timeout=600)
        assert done.returncode == 2, argv
        assert "Traceback" not in done.stderr and done.stderr.strip().splitlines()[-1].startswith(
            f"python -m tvad_mini {argv[0]}: error: "), (argv, done.stderr)
