"""Data parallelism over a device mesh: 8 fake CPU devices, 1 device, 2 processes (docs/scaling.md)."""
import json
import os
import pathlib
import shutil
import socket
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
STEPS = 6


def _env(devices: int | None = None, **extra):
  env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
  if devices:
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
  env["JAX_PLATFORMS"] = "cpu"
  env.update(extra)
  return env


def _train(workdir, devices, *extra, env=None, steps=STEPS):
  """Train only (`--noeval`): these tests compare training losses."""
  cmd = [sys.executable, "-m", "experiments.train", "--config=configs/synthetic.py:smoke", "--noeval",
         f"--config.train.num_steps={steps}", "--config.train.log_every=1", f"--workdir={workdir}",
         *extra]
  return subprocess.run(cmd, cwd=ROOT, env=env or _env(devices), capture_output=True, text=True,
                        timeout=600)


def _records(workdir):
  return [json.loads(l) for l in open(pathlib.Path(workdir) / "metrics.jsonl")]


def _close(a, b, tol=1e-4):
  assert [r["step"] for r in a] == [r["step"] for r in b]
  for x, y in zip(a, b):
    assert abs(x["loss"] - y["loss"]) <= tol * abs(y["loss"]), (x["step"], x["loss"], y["loss"])


def _reference_run(tmp_path_factory, devices: int):
  w = tmp_path_factory.mktemp(f"run{devices}") / "w"
  out = _train(w, devices)
  assert out.returncode == 0 and f"devices: {devices} (data)" in out.stderr, out.stderr[-2000:]
  return w


@pytest.fixture(scope="module")
def ref1(tmp_path_factory):
  """The smoke config's losses on one device (the reference of the tests below)."""
  return _reference_run(tmp_path_factory, 1)


@pytest.fixture(scope="module")
def run8(tmp_path_factory):
  """The same run on 8 devices."""
  return _reference_run(tmp_path_factory, 8)


@pytest.mark.parametrize("preset", [[], ["--config.model.name=seq2seq", "--config.train.loss=mse",
                                         "--config.data.root_velocity=False"]])
def test_eight_devices_give_the_one_device_losses(tmp_path, preset, ref1, run8):
  if preset:
    w8, w1 = tmp_path / "w8", tmp_path / "w1"
    r8 = _train(w8, 8, *preset)
    r1 = _train(w1, 8, "--config.mesh.data=1", *preset)
    assert r8.returncode == 0 and "devices: 8 (data)" in r8.stderr, r8.stderr[-2000:]
    assert r1.returncode == 0 and "devices: 1 (data)" in r1.stderr, r1.stderr[-2000:]
  else:
    w8, w1 = run8, ref1
  a, b = _records(w8), _records(w1)
  assert {r["num_devices"] for r in a} == {8} and {r["num_devices"] for r in b} == {1}
  _close(a, b)


def _rewind(src: pathlib.Path, dst: pathlib.Path, step: int) -> None:
  """A copy of workdir `src` as a run stopped after `step` would leave it: later checkpoints gone."""
  shutil.copytree(src, dst)
  for d in (dst / "checkpoints").iterdir():
    if d.name.isdigit() and int(d.name) > step:
      shutil.rmtree(d)


def test_checkpoints_restore_across_device_counts(tmp_path, ref1, run8):
  """A checkpoint written on 8 devices resumes on 1 and one written on 1 resumes on 8."""
  for src, first, then in ((run8, 8, 1), (ref1, 1, 8)):
    w = tmp_path / f"to{then}"
    _rewind(src, w, 3)                                  # the smoke config saves at 3 and 6
    out = _train(w, then)
    assert out.returncode == 0, out.stderr[-2000:]
    assert f"devices: {then} (data)" in out.stderr and "at step 3" in out.stderr, \
        out.stderr[-2000:]
    recs = _records(w)
    assert [r["num_devices"] for r in recs] == [first] * 3 + [then] * (STEPS - 3)
    _close(recs, _records(ref1))


def test_batch_must_divide_over_the_mesh(tmp_path):
  out = _train(tmp_path / "w", 8, "--config.train.batch_size=12")
  assert out.returncode != 0
  assert "config.train.batch_size=12 does not divide evenly over the mesh's 8 devices" in out.stderr


def _free_port() -> int:
  with socket.socket() as s:
    s.bind(("127.0.0.1", 0))
    return s.getsockname()[1]


def test_two_processes_on_localhost_match_two_devices(tmp_path):
  """jax.distributed.initialize over 127.0.0.1: each process feeds its half of the global batch."""
  ref = tmp_path / "ref2"
  assert _train(ref, 2).returncode == 0
  port = _free_port()
  w = tmp_path / "mh"
  cmd = [sys.executable, "-m", "experiments.train", "--multihost", "--config=configs/synthetic.py:smoke",
         f"--config.train.num_steps={STEPS}", "--config.train.log_every=1", f"--workdir={w}"]
  procs = [subprocess.Popen(cmd, cwd=ROOT, env=_env(None, JAX_COORDINATOR_ADDRESS=f"127.0.0.1:{port}",
                                                    JAX_NUM_PROCESSES="2", JAX_PROCESS_ID=str(i)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
           for i in range(2)]
  outs = [p.communicate(timeout=600) for p in procs]
  assert all(p.returncode == 0 for p in procs), [o[1][-2000:] for o in outs]
  assert "devices: 2 (data), 2 process(es)" in outs[0][1]
  _close(_records(w), _records(ref))
  assert (w / "eval" / "results.json").is_file()
