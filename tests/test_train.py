import glob
import importlib.util
import json
import os
import subprocess
import sys

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from stylepred_jax import experiment
from stylepred_jax.configs.base import get_base_config
from stylepred_jax.models import kernels

from conftest import tensorboard_events
from stylepred_jax.train_step import (RunLength, create_train_state, make_optimizer, make_train_step,
                                      teacher_probability)


def _state_and_step(exp, run=RunLength(100, 10)):
  c = exp.config
  tx = make_optimizer(c.train, run)
  x = jnp.zeros((1, exp.model.num_cond, exp.layout.dim))
  return (create_train_state(exp.model, jax.random.PRNGKey(0), x, tx),
          make_train_step(exp.model, c.train, run, loss=experiment.resolve_loss(c)))


def test_train_step_metrics_and_single_trace(smoke):
  exp = experiment.setup(smoke)
  sampler = experiment.make_sampler(exp)
  state, step = _state_and_step(exp)
  rng = jax.random.PRNGKey(1)
  for i in range(3):
    state, m = step(state, sampler.batch(i), rng)
  assert step._cache_size() == 1  # compiled once: no retrace after the first step
  for k in ("loss", "l_pre", "l_recon", "l_smooth", "l_kl", "grad_norm", "param_norm",
            "learning_rate", "p_teacher"):
    assert np.isfinite(float(m[k])), k
  assert int(state.step) == 3


def test_schedules_keep_the_papers_shape_over_a_budget_run(smoke):
  """150 epochs of num_steps / 150 steps: P = 0 from update 80 of 300 (1-based, as logged),
  and the last update's lr is 0.005 * 0.98^150."""
  t = smoke.train
  run = RunLength(300, 150)
  assert float(teacher_probability(0, t, run)) == 1.0
  assert float(teacher_probability(78, t, run)) == pytest.approx(0.025)     # update 79
  assert float(teacher_probability(79, t, run)) == 0.0                      # update 80
  lr = experiment.make_optimizer  # noqa: F841 (schedule below)
  from stylepred_jax.train_step import learning_rate_schedule
  sched = learning_rate_schedule(t, run)
  assert float(sched(299)) == pytest.approx(0.005 * 0.98**150, rel=1e-5)
  assert 0.005 * 0.98**150 <= float(sched(299)) * (1 + 1e-6)
  # Fractional epoch length (2000 / 150) is exact in integer arithmetic.
  run2 = RunLength(2000, 150)
  assert int(run2.epoch(1999)) == 150 and int(run2.epoch(39)) == 3 and int(run2.epoch(38)) == 2


def test_run_length_from_config(smoke):
  smoke.train.num_steps = 300
  assert experiment.run_length(smoke, 999) == RunLength(300, 150)
  smoke.train.num_steps = 0
  smoke.train.num_epochs = 4
  assert experiment.run_length(smoke, 7) == RunLength(28, 4)        # 0: one data pass
  smoke.train.steps_per_epoch = 5
  assert experiment.run_length(smoke, 7) == RunLength(20, 4)


def test_learns_on_small_synthetic_data(smoke):
  """A short run beats zero-velocity at one-step prediction on unseen windows."""
  smoke.train.unroll = 2
  smoke.train.batch_size = 16
  exp = experiment.setup(smoke)
  sampler = experiment.make_sampler(exp)
  state, step = _state_and_step(exp, RunLength(150_000, 150))
  rng = jax.random.PRNGKey(0)
  n = exp.model.num_cond

  def one_step_errors(params, frames):
    pred = exp.model.apply({"params": params}, frames[:, :n])["pred"]
    return (float(jnp.mean(jnp.sum((pred - frames[:, n]) ** 2, -1))),
            float(jnp.mean(jnp.sum((frames[:, n - 1] - frames[:, n]) ** 2, -1))))

  held_out = jnp.asarray(sampler.batch(10**6)["frames"])  # a far-away data pass's batch
  before, zero_vel = one_step_errors(state.params, held_out)
  for i in range(150):
    state, m = step(state, sampler.batch(i), rng)
  after, _ = one_step_errors(state.params, held_out)
  assert before > 0.7 * zero_vel          # starts near zero-velocity (residual init)
  assert after < 0.5 * zero_vel, (before, after, zero_vel)


@pytest.mark.parametrize("deferred", [False, True])
def test_resume_equals_uninterrupted(smoke, tmp_path, monkeypatch, deferred):
  if deferred:   # the LSTM pipeline and the deferred weight gradients, forced on at smoke width
    monkeypatch.setattr(kernels, "PIPELINE_MIN_HIDDEN", 0)
  exp = experiment.setup(smoke)
  assert exp.model.defers_weight_grads == deferred
  full = experiment.train(exp, str(tmp_path / "a"))
  experiment.train(exp, str(tmp_path / "b"), stop_after=3)     # "killed" after step 3
  steps = sorted(int(d) for d in os.listdir(tmp_path / "b" / "checkpoints") if d.isdigit())
  assert steps == [3]
  resumed = experiment.train(exp, str(tmp_path / "b"))
  assert int(resumed.step) == int(full.step) == smoke.train.num_steps
  chex.assert_trees_all_close(resumed.params, full.params, rtol=0, atol=0)
  chex.assert_trees_all_close(resumed.opt_state, full.opt_state, rtol=0, atol=0)
  # metrics.jsonl: each logged step once, even though step 2 was logged before the "kill".
  logged = {json.loads(l)["step"]: json.loads(l)["loss"] for l in open(tmp_path / "b" / "metrics.jsonl")}
  steps_logged = [json.loads(l)["step"] for l in open(tmp_path / "b" / "metrics.jsonl")]
  assert steps_logged == sorted(set(steps_logged))
  if importlib.util.find_spec("tensorboardX") is None:              # the viz extra
    return
  # TensorBoard events mirror metrics.jsonl; the resumed run purges what follows its step.
  files = sorted(glob.glob(str(tmp_path / "b" / "events.out.tfevents.*")))
  assert len(files) == 2
  seen = {e.step: v.simple_value for f in files for e in tensorboard_events(f)
          for v in e.summary.value if v.tag == "loss/loss"}
  assert sorted(seen) == sorted(logged) == [2, 3, 4, 6]
  np.testing.assert_allclose([seen[k] for k in sorted(seen)], [logged[k] for k in sorted(seen)], rtol=1e-6)
  assert any(e.HasField("session_log") and e.step == 4 for e in tensorboard_events(files[1]))


def test_train_and_evaluate_writes_results(smoke, tmp_path):
  res = experiment.train_and_evaluate(smoke, str(tmp_path))
  with open(tmp_path / "eval" / "results.json") as f:
    saved = json.load(f)
  assert saved["dataset"] == "synthetic" and saved["unit"] == "radians"
  assert saved["checkpoint"] == {"step": smoke.train.num_steps, "selected_by": "last"}
  s = saved["sets"]["labelled4"]
  assert s["horizons_ms"] == [80, 160, 320, 400, 560, 1000]
  for name in ("stylepred", "zero_velocity"):
    m = s["labels"]["average"][name]
    assert len(m["mean"]) == 6 and len(m["ci95"]) == 6 and m["n"] == 7 * 4 and m["n_clusters"] == 7
    assert all(lo <= mu <= hi for mu, (lo, hi) in zip(m["mean"], m["ci95"]))
    # One test clip per style in the smoke split: no interval from one unit.
    assert s["labels"]["neutral"][name]["n_clusters"] == 1
    assert s["labels"]["neutral"][name]["ci95"][0] == [None, None]
  md = (tmp_path / "eval" / "results.md").read_text()
  assert "| zero_velocity |" in md and "1000 ms" in md and "n_clusters" in md
  csv = (tmp_path / "eval" / "results.csv").read_text().splitlines()
  assert csv[0].startswith("# error per set in its unit: labelled4 radians")
  assert csv[1] == "set,label,method,horizon_ms,mean,ci_low,ci_high,n,n_clusters"
  assert len(csv) == 2 + 8 * 2 * 6
  # Re-evaluating the checkpoint gives the same numbers, with the stored normaliser.
  again = experiment.evaluate(experiment.setup(smoke, str(tmp_path)), str(tmp_path))
  np.testing.assert_allclose(again["sets"]["labelled4"]["labels"]["average"]["stylepred"]["mean"],
                             res["sets"]["labelled4"]["labels"]["average"]["stylepred"]["mean"])
  assert json.load(open(tmp_path / "train_time.json"))["steps"] == smoke.train.num_steps


@pytest.mark.parametrize("key,value,match", [
    ("model.num_cond", 1, r"config\.model\.num_cond"),
    ("data.name", "nope", r"config\.data\.name"),
    ("eval.horizon", 0, r"config\.eval\.horizon"),
    ("model.name", "lstm3lr", r"config\.model\.name"),
    ("data.layout.num_joints", 20, r"config\.data\.layout\.num_joints=20"),
    ("data.layout.dim", 99, r"config\.data\.layout\.dim=99"),
    ("model.encoder", "cnn", r"config\.model\.encoder"),
    ("eval.protocol", "nope", r"config\.eval\.protocol"),
    ("train.steps_per_epoch", 3, r"config\.train\.steps_per_epoch"),
    ("train.select", "best", r"config\.train\.select"),
])
def test_bad_configs_fail_at_start_naming_the_key(smoke, key, value, match):
  node = smoke
  *path, last = key.split(".")
  for p in path:
    node = node[p]
  node[last] = value
  with pytest.raises(ValueError, match=match):
    experiment.setup(smoke)


def test_val_selection_scores_the_best_val_checkpoint(smoke, tmp_path):
  smoke.train.select = "val"
  smoke.train.val_every = 2
  smoke.train.val_windows = 2
  res = experiment.train_and_evaluate(smoke, str(tmp_path))
  recs = [json.loads(l) for l in open(tmp_path / "metrics.jsonl")]
  vals = {r["step"]: r["val_error"] for r in recs if "val_error" in r}
  assert sorted(vals) == [2, 4, 6]
  best_step = min(vals, key=vals.get)
  assert res["checkpoint"]["selected_by"] == "val" and res["checkpoint"]["step"] == best_step
  assert res["checkpoint"]["val_error"] == pytest.approx(vals[best_step])


_CACHE_PROGRAM = """
import json, sys
import jax, jax.numpy as jnp
from stylepred_jax import experiment
from stylepred_jax.configs import synthetic
cfg = synthetic.get_config("smoke")
cfg.compile_cache_dir = sys.argv[1]
folder = experiment.enable_compile_cache(cfg)
jax.jit(lambda x: x * 3.0 + 1.25)(jnp.arange(7.0)).block_until_ready()   # a ~30 ms compile
print(json.dumps({"folder": folder}))
"""


@pytest.mark.parametrize("setting", ["", "none"])
def test_compile_cache_is_on_by_default_for_every_compile_and_none_turns_it_off(tmp_path, setting):
  """`config.compile_cache_dir`: "" (the default) caches under $XDG_CACHE_HOME/stylepred_jax,
  every compile however short (the eager initialisation's one-op compiles); "none": no cache."""
  assert get_base_config().compile_cache_dir == ""
  env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "xdg"))
  r = subprocess.run([sys.executable, "-c", _CACHE_PROGRAM, setting], capture_output=True,
                     text=True, timeout=300, env=env)
  assert r.returncode == 0, r.stderr[-2000:]
  folder = json.loads(r.stdout.strip().splitlines()[-1])["folder"]
  if setting == "none":
    assert folder is None and not (tmp_path / "xdg").exists()
  else:
    assert folder == str(tmp_path / "xdg" / "stylepred_jax" / "jax_cache")
    assert os.listdir(folder)                          # the short compile was written
