"""Faults and bad input: non-finite training, config/checkpoint mismatch, kills mid-run."""
import json
import os
import pathlib
import random
import signal
import subprocess
import sys
import time

import chex
import numpy as np
import pytest

import stylepred_jax
from stylepred_jax import experiment, io_util

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _train_cmd(workdir, *extra):
  """Train only (`--noeval`): these tests are about training, records and checkpoints."""
  return [sys.executable, "-m", "experiments.train", "--config=configs/synthetic.py:smoke",
          "--noeval", f"--workdir={workdir}", *extra]


def _run(cmd, timeout=300):
  return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def _checkpoint_arrays_finite(workdir):
  """Every saved checkpoint's params, read back from disk, are finite."""
  from stylepred_jax.checkpoint import Checkpointer
  ck = Checkpointer(str(workdir))
  steps = ck.all_steps()
  ck.close()
  for s in steps:
    p = stylepred_jax.load(str(workdir), which="latest")
    assert all(np.isfinite(np.asarray(x)).all() for x in __import__("jax").tree_util.tree_leaves(p.params))
  return steps


def test_nonfinite_training_stops_naming_the_step(tmp_path):
  w = tmp_path / "w"
  out = _run(_train_cmd(w, "--config.train.learning_rate=1e6", "--config.train.grad_clip=0"))
  assert out.returncode != 0
  err = out.stderr
  assert "NonFiniteError: non-finite training at step" in err, err[-2000:]
  assert "Traceback" not in err
  steps = _checkpoint_arrays_finite(w) if (w / "checkpoints").exists() else []
  assert all(isinstance(s, int) for s in steps)
  for line in open(w / "metrics.jsonl"):
    json.loads(line)                                # strict JSON, no NaN tokens


def test_skip_mode_drops_nonfinite_updates(smoke, tmp_path):
  smoke.train.learning_rate = 1e6
  smoke.train.grad_clip = 0.0
  smoke.train.on_nonfinite = "skip"
  state = experiment.train(experiment.setup(smoke), str(tmp_path))
  recs = [json.loads(l) for l in open(tmp_path / "metrics.jsonl")]
  assert recs[-1]["skipped_total"] >= 1
  import jax
  assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree_util.tree_leaves(state.params))


def test_config_mismatch_names_the_key_and_keeps_the_record(smoke, tmp_path):
  w = tmp_path / "w"
  assert _run(_train_cmd(w)).returncode == 0
  before = (w / "config.json").read_text()
  out = _run([sys.executable, "-m", "experiments.evaluate", "--config=configs/synthetic.py:smoke",
              f"--workdir={w}", "--config.model.lstm_hidden=32"])
  assert out.returncode != 0
  text = (out.stdout + out.stderr).strip().splitlines()
  assert len(text) < 10, "\n".join(text)
  joined = "\n".join(text)
  assert "config.model.lstm_hidden: 16" in joined and "32 now" in joined
  assert (w / "config.json").read_text() == before
  out = _run(_train_cmd(w, "--config.model.name=seq2seq"))            # another model: short, too
  assert out.returncode != 0 and len((out.stdout + out.stderr).splitlines()) < 10
  assert "config.model.name" in out.stderr
  assert (w / "config.json").read_text() == before
  # train.* changes need the opt-in; then the record follows the new config (in-process: same checks).
  from stylepred_jax.errors import ConfigError
  smoke.train.num_steps = 8
  with pytest.raises(ConfigError, match="config.train.num_steps: 6"):
    experiment.train(experiment.setup(smoke, str(w)), str(w))
  assert (w / "config.json").read_text() == before
  smoke.allow_config_change = True
  experiment.train(experiment.setup(smoke, str(w)), str(w))
  assert json.loads((w / "config.json").read_text())["train"]["num_steps"] == 8


def test_evaluate_never_rewrites_the_split(smoke, tmp_path):
  experiment.train(experiment.setup(smoke), str(tmp_path))
  before = (tmp_path / "split.json").read_text()
  smoke.data.split_seed = 1
  with pytest.raises(Exception, match="config.data.split_seed"):
    experiment.evaluate(experiment.setup(smoke, str(tmp_path)), str(tmp_path))
  assert (tmp_path / "split.json").read_text() == before


def test_atomic_write_leaves_old_file_on_failure(tmp_path, monkeypatch):
  p = tmp_path / "r.json"
  io_util.atomic_write_json(p, {"a": 1})
  def boom(*a, **k):
    raise OSError(28, "No space left on device")
  monkeypatch.setattr(os, "fsync", boom)
  with pytest.raises(OSError):
    io_util.atomic_write_json(p, {"a": 2, "big": list(range(10000))})
  assert json.loads(p.read_text()) == {"a": 1}
  assert [f.name for f in tmp_path.iterdir()] == ["r.json"]      # no temp file left


def test_strict_json_replaces_nonfinite(tmp_path):
  io_util.atomic_write_json(tmp_path / "n.json", {"x": float("nan"), "y": [1.0, float("inf")]})
  got = json.loads((tmp_path / "n.json").read_text())
  assert got == {"x": None, "y": [1.0, None], "nonfinite_values": True}


def _params(workdir):
  return stylepred_jax.load(str(workdir), which="latest").params


def _kill_when(cmd, ck: pathlib.Path, ready, timeout=240) -> bool:
  """Start `cmd`, SIGKILL it as soon as `ready(names in ck)` holds; True if it was killed."""
  proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
  t0 = time.time()
  try:
    while proc.poll() is None and time.time() - t0 < timeout:
      try:
        names = os.listdir(ck)
      except FileNotFoundError:
        names = []
      if ready(names):
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        return True
    return False
  finally:
    if proc.poll() is None:
      proc.kill()
      proc.wait()


def test_sigkill_at_random_points_then_resume_is_bit_identical(tmp_path):
  """Killed once at a random moment and once in the middle of a checkpoint save, then resumed:
  the final params equal an uninterrupted run's bit for bit, and each step is logged once."""
  n = 10      # steps: a kill at a random step in [2, 3], then one in a save
  extra = [f"--config.train.num_steps={n}", "--config.train.checkpoint_every=1",
           "--config.train.log_every=1"]
  ref = tmp_path / "ref"
  assert _run(_train_cmd(ref, *extra)).returncode == 0
  w = tmp_path / "w"
  ck = w / "checkpoints"
  rng = random.Random(0)
  target = rng.randint(2, n // 3)
  assert _kill_when(_train_cmd(w, *extra), ck,
                    lambda names: any(x.isdigit() and int(x) >= target for x in names))
  # In the middle of a save: orbax writes into a temporary directory, then renames it.
  in_save = False
  for _ in range(3):
    if _kill_when(_train_cmd(w, *extra), ck, lambda names: any("tmp" in x for x in names)):
      in_save = True
      break
  assert in_save, "never caught a save in progress"
  out = _run(_train_cmd(w, *extra))
  assert out.returncode == 0, out.stderr[-2000:]
  chex.assert_trees_all_close(_params(w), _params(ref), rtol=0, atol=0)
  steps = [json.loads(l)["step"] for l in open(w / "metrics.jsonl")]
  assert steps == list(range(1, n + 1))


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_saves_and_exits_in_one_line(tmp_path, sig, code):
  """Ctrl-C / SIGTERM: the step finishes, a checkpoint of it is written, one line, no
  traceback, no orbax temporary directory; the same command then finishes the run."""
  n = 120     # the signal comes after 3 logged steps, long before the run would end
  w = tmp_path / "w"
  extra = [f"--config.train.num_steps={n}", "--config.train.checkpoint_every=1000",
           "--config.train.log_every=1"]
  p = subprocess.Popen(_train_cmd(w, *extra), cwd=ROOT, stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True)
  log = w / "metrics.jsonl"
  deadline = time.time() + 240
  while time.time() < deadline and not (log.exists() and len(log.read_text().splitlines()) >= 3):
    time.sleep(0.2)
  p.send_signal(sig)
  out, err = p.communicate(timeout=240)
  assert p.returncode == code, err[-2000:]
  lines = [l for l in err.splitlines() if l.startswith("interrupted at step")]
  assert len(lines) == 1 and "run the same command to resume" in lines[0], err[-2000:]
  assert "Traceback" not in err and "KeyboardInterrupt" not in err
  step = int(lines[0].split()[3].rstrip(";"))
  assert f"saved step {step};" in lines[0] and 3 <= step < n
  assert sorted(x.name for x in (w / "checkpoints").iterdir() if "tmp" in x.name) == []
  assert (w / "checkpoints" / str(step)).is_dir()
  r = _run(_train_cmd(w, *extra))
  assert r.returncode == 0 and f"resumed from" in r.stderr and f"at step {step}" in r.stderr
