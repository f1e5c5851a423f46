import os
import pathlib
import sys

import jax
import pytest

jax.config.update("jax_platforms", "cpu")
# Every test process compiles as the experiment mains do (config.multi_output_fusion), whichever
# test starts JAX's backend first; subprocesses inherit the flag.
from stylepred_jax import host  # noqa: E402
host.fuse_multi_output()
# Every test process compiles through the persistent compilation cache the experiment mains
# use (its default folder, `experiment.enable_compile_cache`): a program that two test files,
# or a test and the subprocesses it starts, build alike compiles once per machine.
from stylepred_jax import experiment  # noqa: E402
experiment.enable_compile_cache({})

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))   # tests/mutants.py
# `pytest --jax-times=N`: each test's JAX tracing, lowering and compile time (tests/jax_times.py).
from jax_times import (pytest_addoption, pytest_configure, pytest_runtest_logreport,  # noqa: E402,F401
                       pytest_runtest_makereport, pytest_runtest_setup, pytest_terminal_summary)
SHARED_DATA = pathlib.Path(os.environ.get("STYLEPRED_SHARED_DATA", ROOT.parent / "shared" / "data"))


def smoke_config():
  from stylepred_jax.configs import synthetic
  return synthetic.get_config("smoke")


@pytest.fixture
def smoke():
  return smoke_config()


def _unpack(tmp_path_factory, sub: str, pattern: str):
  """Unpack the shared archives `SHARED_DATA/sub/pattern` once per session (skip when absent)."""
  import tarfile
  src = SHARED_DATA / sub
  archives = sorted(src.glob(pattern))
  if not archives:
    pytest.skip(f"{pattern} not found under {src} (set STYLEPRED_SHARED_DATA)")
  root = tmp_path_factory.mktemp(sub)
  for a in archives:
    with tarfile.open(a) as t:
      t.extractall(root, filter="data")
  return root


@pytest.fixture(scope="session")
def h36m_root(tmp_path_factory):
  """The shared Human3.6M archives (S1, S5, ... folders)."""
  return _unpack(tmp_path_factory, "h36m", "h36m-S*.tar.xz")


@pytest.fixture(scope="session")
def h36m_cache(tmp_path_factory):
  return str(tmp_path_factory.mktemp("h36m_cache"))


@pytest.fixture(scope="session")
def stylized_root(tmp_path_factory):
  """The shared Bandai stylized walking archives (bandai1-walk/, bandai2-walk/)."""
  return _unpack(tmp_path_factory, "stylized", "bandai*-walk.tar.xz")


def run_experiment(module: str, *args: str, timeout: int = 300,
                   config: str | None = "configs/synthetic.py:smoke"):
  """`python -m experiments.<module> --config=CONFIG ARGS` from the repo root."""
  import subprocess
  return subprocess.run([sys.executable, "-m", f"experiments.{module}",
                         *([f"--config={config}"] if config else []), *args],
                        cwd=ROOT, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="session")
def smoke_workdir(tmp_path_factory):
  """A workdir trained once per session with `experiments.train` on the smoke config.
  Tests that read it must not modify what they did not write."""
  w = tmp_path_factory.mktemp("smoke_run") / "w"
  out = run_experiment("train", f"--workdir={w}")
  assert out.returncode == 0, out.stderr[-2000:]
  return w


def tensorboard_events(path):
  """TensorBoard event records of one file (TFRecord framing), parsed with tensorboardX's protos."""
  import struct
  from tensorboardX.proto import event_pb2
  out = []
  with open(path, "rb") as f:
    while len(head := f.read(12)) == 12:
      (n,) = struct.unpack("<Q", head[:8])
      e = event_pb2.Event()
      e.ParseFromString(f.read(n))
      f.read(4)
      out.append(e)
  return out
