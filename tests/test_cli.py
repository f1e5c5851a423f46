"""The installed tools from outside the repository: packaged configs, --help, the plugin path."""
import os
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _readme_module() -> str:
  """The README's "Adding a method" module, verbatim."""
  text = (ROOT / "README.md").read_text()
  m = re.search(r"```python\n# my_baseline.py\n(.*?)```", text, re.S)
  assert m, "README.md lost its '# my_baseline.py' example"
  return m.group(1)


def _tool(name):
  exe = shutil.which(name) or os.path.join(os.path.dirname(sys.executable), name)
  if not os.path.exists(exe):
    pytest.skip(f"{name} is not installed (pip install -e . puts it on the PATH)")
  return exe


def test_help_exits_0_and_names_the_main_flags(tmp_path):
  r = subprocess.run([_tool("stylepred-train"), "--help"], cwd=tmp_path, capture_output=True,
                     text=True, timeout=120)
  assert r.returncode == 0, r.stderr[-2000:]
  for flag in ("--config", "--workdir", "--print_config"):
    assert flag in r.stdout
  assert "--print_config lists every key" in r.stdout


def test_readme_plugin_works_from_outside_the_repo(tmp_path):
  (tmp_path / "my_baseline.py").write_text(_readme_module())
  wd = tmp_path / "run"
  r = subprocess.run([_tool("stylepred-train"), "--config=synthetic:smoke",
                      "--config.imports=('my_baseline',)", "--config.model.name=damped",
                      f"--workdir={wd}"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
  assert r.returncode == 0, r.stderr[-3000:]
  assert (wd / "eval" / "results.json").is_file()
  assert "| damped |" in r.stdout
  assert "Unable to initialize backend" not in r.stderr


def test_unknown_model_says_how_to_add_one(tmp_path):
  r = subprocess.run([_tool("stylepred-train"), "--config=synthetic:smoke", "--config.model.name=nope",
                      f"--workdir={tmp_path / 'w'}"], cwd=tmp_path, capture_output=True, text=True,
                     timeout=300)
  assert r.returncode == 1 and "--config.imports" in r.stderr and "Traceback" not in r.stderr
