"""Every method trains, checkpoints and evaluates through the shared trainer (tiny sizes)."""
import json
import os

import numpy as np
import pytest

from stylepred_jax import trainer
from stylepred_jax.methods import METHODS, method_config

NAMES = ["stylepred", "stylepred_wo_se", "stylepred_fc_gauss", "stylepred_n2", "seq2seq", "seq2seq_sup", "tprnn",
         "zero_velocity", "constant_velocity"]


@pytest.mark.parametrize("name", NAMES)
def test_each_method_trains_and_evaluates(smoke, tmp_path, name):
  extra = {"train.num_steps": 2}
  if name in ("seq2seq", "seq2seq_sup", "tprnn"):
    extra.update({"train.unroll": 2, "train.batch_size": 4})
  c = method_config(smoke, name, extra)
  res = trainer.train_and_evaluate(c, str(tmp_path))
  key = c.model.name
  assert len(res["methods"][key]["mean"]) == 6
  if trainer.is_trainable(c.model):
    assert os.path.isdir(tmp_path / "checkpoints" / "2")
  assert json.load(open(tmp_path / "eval" / "results.json"))["methods"][key]["n"] == 28


def test_method_overrides(smoke):
  c = method_config(smoke, "seq2seq")
  assert c.model.name == "seq2seq" and c.model.num_cond == smoke.eval.past
  assert c.train.optimizer == "sgd" and c.train.grad_clip == 5.0 and c.train.batch_size == 16
  assert method_config(smoke, "tprnn").train.learning_rate == 0.01
  assert method_config(smoke, "stylepred_n3").model.num_cond == 3
  with pytest.raises(ValueError, match="unknown method 'lstm'"):
    method_config(smoke, "lstm")
  assert set(NAMES) <= set(METHODS)


def test_compare_writes_combined_table(smoke, tmp_path):
  from stylepred_jax.compare import compare
  smoke.train.num_steps = 2
  compare(smoke, str(tmp_path), ["stylepred", "stylepred_n2", "zero_velocity"])
  md = (tmp_path / "compare.md").read_text()
  assert "| **average** | stylepred_n2 |" in md and "| neutral | zero_velocity |" in md
  saved = json.load(open(tmp_path / "compare.json"))
  assert set(saved["tables"]["test"]) == {"stylepred", "stylepred_n2", "zero_velocity"}


def test_label_one_hot_is_appended_and_predicted_not_scored(smoke):
  smoke.data.label_one_hot = True
  exp = trainer.setup(smoke)
  n = len(exp.dataset.label_names)
  clip = exp.dataset.clips["train"][0]
  assert clip.shape[1] == 51 + n and exp.dataset.layout.dim == 51 + n
  np.testing.assert_array_equal(clip[:, 51:].sum(1), 1.0)
  assert exp.dataset.layout.rot_columns == trainer.setup(method_config(smoke, "stylepred",
      {"data.label_one_hot": False})).dataset.layout.rot_columns
