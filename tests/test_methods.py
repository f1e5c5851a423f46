"""Every preset trains, checkpoints and evaluates through the one launcher (tiny sizes)."""
import json
import os

import numpy as np
import pytest

from stylepred_jax import experiment
from stylepred_jax.models import is_trainable
from stylepred_jax.presets import PRESETS, preset_config

NAMES = ["stylepred", "stylepred_wo_se", "stylepred_fc_gauss", "stylepred_n2", "seq2seq_sup",
         "seq2seq_unsup", "tprnn", "zero_velocity", "constant_velocity"]


@pytest.mark.parametrize("name", NAMES)
def test_each_method_trains_and_evaluates(smoke, tmp_path, name):
  extra = {"train.num_steps": 2}
  if name in ("seq2seq_sup", "seq2seq_unsup", "tprnn"):
    extra.update({"train.unroll": 2, "train.batch_size": 4, "model.num_cond": 5, "eval.past": 5})
  c = preset_config(smoke, name, extra)
  res = experiment.train_and_evaluate(c, str(tmp_path))
  key = c.model.name
  avg = res["sets"]["labelled4"]["labels"]["average"]
  assert len(avg[key]["mean"]) == 6
  if is_trainable(c.model):
    assert os.path.isdir(tmp_path / "checkpoints" / "2")
  assert json.load(open(tmp_path / "eval" / "results.json"))["sets"]["labelled4"]["labels"][
      "average"][key]["n"] == 28


def test_preset_overrides(smoke):
  c = preset_config(smoke, "seq2seq_sup")
  assert c.model.name == "seq2seq" and c.model.num_cond == smoke.eval.past
  assert c.train.optimizer == "sgd" and c.train.grad_clip == 5.0 and c.train.batch_size == 16
  assert c.train.unroll == smoke.eval.horizon and c.data.label_one_hot and not c.data.root_velocity
  assert c.train.sampler == "martinez" and c.train.num_epochs == 10
  assert not preset_config(smoke, "seq2seq_unsup").data.label_one_hot
  assert preset_config(smoke, "tprnn").train.learning_rate == 0.01
  assert preset_config(smoke, "stylepred_n3").model.num_cond == 3
  with pytest.raises(ValueError, match=r"unknown method\(s\) \['lstm'\]"):
    preset_config(smoke, "lstm")
  assert set(NAMES) <= set(PRESETS)


def test_baselines_see_raw_one_hot_and_no_root_velocity(smoke):
  c = preset_config(smoke, "seq2seq_sup")
  exp = experiment.setup(c)
  n = len(exp.dataset.label_names)
  base = experiment.setup(smoke)
  vel = [v for v in base.dataset.layout.root_vel if v >= 0]
  assert vel and not set(vel) & set(exp.norm.kept.tolist())        # velocity never seen
  assert exp.layout.dim == base.layout.dim - len(vel) + n
  x = exp.norm.normalize(exp.dataset.clips["train"][0])
  np.testing.assert_array_equal(np.sort(np.unique(x[:, -n:])), [0.0, 1.0])   # raw 0/1, not z-scored


def test_compare_writes_tables_and_paired_differences(smoke, tmp_path):
  from stylepred_jax.compare import compare
  smoke.train.num_steps = 2
  out = compare(smoke, str(tmp_path), ["stylepred", "stylepred_n2", "zero_velocity"],
                budget_frames=8 * 3 * 4)
  md = (tmp_path / "compare.md").read_text()
  assert "| **average** | stylepred N=2 |" in md and "| neutral | zero-velocity |" in md
  assert "| Zhong et al. (stylepred) - zero-velocity |" in md
  saved = json.load(open(tmp_path / "compare.json"))
  assert set(saved["tables"]["labelled4"]["average"]) == {"stylepred", "stylepred_n2", "zero_velocity"}
  p = saved["paired"]["labelled4"]["average"]["stylepred - zero_velocity"]
  assert len(p["mean"]) == 6 and len(p["ci95"]) == 6 and len(p["excludes_zero"]) == 6
  a = saved["tables"]["labelled4"]["average"]["stylepred"]["mean"]
  b = saved["tables"]["labelled4"]["average"]["zero_velocity"]["mean"]
  np.testing.assert_allclose(p["mean"], np.subtract(a, b), atol=1e-6)
  b = saved["budget"]["stylepred"]["seed0"]
  assert b["frames"] == 8 * 3 * 4 and b["steps"] == 4
  assert out["budget"]["zero_velocity"]["seed0"]["frames"] == 0
  from stylepred_jax import host
  assert b["numerics"] == [host.numerics()]
  assert f"- `{host.numerics()}`: every trained run" in md


def test_compare_names_where_each_run_was_trained():
  """compare.md lists each distinct machine / jax / XLA-flag setting with the runs it
  trained; a record from before `numerics` existed counts by its machine."""
  from stylepred_jax.compare import _numerics_lines
  out = {"display": {"a": "A"}, "budget": {
      "a": {"seed0": {"frames": 8, "numerics": ["m1; jax 1; XLA_FLAGS none"]},
            "seed1": {"frames": 8, "numerics": ["m1; jax 1; XLA_FLAGS none", "m2; jax 1; XLA_FLAGS none"]},
            "seed2": {"frames": 8, "numerics": []}},
      "zero_velocity": {"seed0": {"frames": 0}}}}
  lines = _numerics_lines(out)
  assert lines[2:] == ["- `m1; jax 1; XLA_FLAGS none`: A seed0, A seed1",
                       "- `m2; jax 1; XLA_FLAGS none`: A seed1",
                       "- `not recorded`: A seed2"]
  assert _numerics_lines({"display": {}, "budget": {"zero_velocity": {"seed0": {"frames": 0}}}}) == []


def test_compare_over_seeds(smoke, tmp_path):
  """--seeds: one workdir per trained method and seed, seed-aware summaries, no retraining."""
  from stylepred_jax.compare import compare
  smoke.train.num_steps = 2
  out = compare(smoke, str(tmp_path), ["stylepred", "zero_velocity"], seeds=(0, 1, 2))
  for k in (0, 1, 2):
    assert (tmp_path / "stylepred" / f"seed{k}" / "eval" / "results.json").is_file()
  assert not (tmp_path / "zero_velocity" / "seed0").exists()
  saved = json.load(open(tmp_path / "compare.json"))
  m = saved["tables"]["labelled4"]["average"]["stylepred"]
  assert m["n_seeds"] == 3 and len(m["seed_sd"]) == 6 and len(m["seed_means"]) == 3
  np.testing.assert_allclose(m["mean"], np.mean(m["seed_means"], 0), atol=1e-9)
  assert saved["tables"]["labelled4"]["average"]["zero_velocity"]["n_seeds"] == 1
  p = saved["paired"]["labelled4"]["average"]["stylepred - zero_velocity"]
  assert p["n_seeds"] == [3, 1] and len(p["share_a_lower"]) == 6 and len(p["p_holm"]) == 6
  seeds_differ = np.ptp(np.asarray(m["seed_means"]), 0).max() > 0
  assert seeds_differ, "three seeds trained identical models"
  t = [json.load(open(tmp_path / "stylepred" / f"seed{k}" / "train_time.json"))["steps"] for k in (0, 1, 2)]
  compare(smoke, str(tmp_path), ["stylepred", "zero_velocity"], seeds=(0, 1, 2))   # resumes: no new steps
  t2 = [json.load(open(tmp_path / "stylepred" / f"seed{k}" / "train_time.json"))["steps"] for k in (0, 1, 2)]
  assert t == t2 == [2, 2, 2]
  assert out["n_seeds"]["stylepred"] == 3


def test_compare_rejects_unknown_methods_before_training(smoke, tmp_path):
  from stylepred_jax.compare import compare
  with pytest.raises(ValueError, match="nope"):
    compare(smoke, str(tmp_path), ["stylepred", "nope"])
  assert not (tmp_path / "stylepred").exists()


def test_label_one_hot_is_appended_and_predicted_not_scored(smoke):
  smoke.data.label_one_hot = True
  exp = experiment.setup(smoke)
  n = len(exp.dataset.label_names)
  clip = exp.dataset.clips["train"][0]
  assert clip.shape[1] == 51 + n and exp.dataset.layout.dim == 51 + n
  np.testing.assert_array_equal(clip[:, 51:].sum(1), 1.0)
  assert exp.dataset.layout.rot_columns == experiment.setup(preset_config(smoke, "stylepred",
      {"data.label_one_hot": False})).dataset.layout.rot_columns
