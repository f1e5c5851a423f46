"""The library as a user meets it: the README snippet, `load`, registries, structure."""
import os
import pathlib
import re
import subprocess
import sys

import flax.linen as nn
import jax.numpy as jnp
import numpy as np
import pytest

import stylepred_jax
from stylepred_jax import experiment, metrics
from stylepred_jax.evaluation import get_protocol, report

ROOT = pathlib.Path(__file__).resolve().parents[1]


def readme_snippet() -> str:
  text = (ROOT / "README.md").read_text()
  section = text.split("## Using it as a library", 1)[1]
  return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_library_snippet_runs_verbatim_outside_the_repo(tmp_path):
  env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
  script = tmp_path / "snippet.py"
  script.write_text(readme_snippet())
  out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=600)
  assert out.returncode == 0, out.stderr[-3000:]
  assert "(7, 25, 51) 5 StylePred" in out.stdout
  assert "step 6/6" in out.stderr                         # logging is on
  assert (tmp_path / "stylepred_demo" / "eval" / "results.json").is_file()


def test_load_predicts_what_evaluate_scored(smoke, tmp_path):
  """`load(W).predict` on the protocol's windows reproduces evaluate's per-window errors."""
  wd = str(tmp_path / "w")
  experiment.train_and_evaluate(smoke, wd)
  p = stylepred_jax.load(wd)
  assert p.num_cond == smoke.model.num_cond and p.layout.dim == 51 and p.step == smoke.train.num_steps
  ws = get_protocol("labelled")(experiment.setup(smoke).dataset, smoke, "test")[0]
  pred = p.predict(ws.windows[:, :ws.past], ws.horizon)
  assert pred.shape == (len(ws.windows), ws.horizon, 51)
  gt = p.norm.denormalize(p.norm.normalize(ws.windows[:, ws.past:]))
  err = np.asarray(metrics.euler_error(jnp.asarray(pred), jnp.asarray(gt), p.layout))
  saved = report.load_errors(wd)[f"{ws.name}/stylepred"]
  np.testing.assert_allclose(err, saved, atol=1e-5)
  with pytest.raises(ValueError, match=r"expected frames of shape \(B, T >= 5, 51\)"):
    p.predict(np.zeros((2, 5, 50)), 3)


def test_load_restores_params_only_with_no_optimiser(smoke, tmp_path, monkeypatch):
  """Inference reads the params alone: no optimiser is built, none of its state is read."""
  import jax
  from stylepred_jax import checkpoint, train_step
  wd = str(tmp_path / "w")
  exp = experiment.setup(smoke)
  state = experiment.train(exp, wd)

  def no_optimiser(*a, **k):
    raise AssertionError("an optimiser was built to load params")
  monkeypatch.setattr(train_step, "make_optimizer", no_optimiser)
  monkeypatch.setattr(train_step, "create_train_state", no_optimiser)
  p = stylepred_jax.load(wd)
  for a, b in zip(jax.tree_util.tree_leaves(p.params), jax.tree_util.tree_leaves(state.params)):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
  params, info = experiment.restore_params(exp, wd)
  assert info == {"step": smoke.train.num_steps, "selected_by": "last"}
  assert jax.tree_util.tree_structure(params) == jax.tree_util.tree_structure(state.params)
  wrong = jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape + (2,), x.dtype), params)
  with pytest.raises(stylepred_jax.errors.ConfigError, match="params do not fit"):
    checkpoint.restore_selected_params(wd, "last", wrong)


def test_models_are_built_from_their_config_block():
  """A module's fields are its config block's keys, and every default is the config's."""
  from stylepred_jax.configs.base import get_base_config
  from stylepred_jax.models import registry
  from stylepred_jax.models.rnn_baselines import TPRNN, Seq2Seq
  from stylepred_jax.models.simlpe import SiMLPe
  from stylepred_jax.models.stylepred import StylePred
  m = get_base_config().model
  blocks = {StylePred: m, Seq2Seq: m.seq2seq, TPRNN: m.tprnn, SiMLPe: m.simlpe}
  runtime = {"layout", "num_cond", "stateful", "sample_temperature", "space"}   # set by code, not config
  for cls, block in blocks.items():
    fields = set(registry.module_fields(cls)) - runtime
    assert fields <= set(block), (cls.__name__, fields - set(block))
    for f in fields:
      default = next(x.default for x in __import__("dataclasses").fields(cls) if x.name == f)
      assert default == block[f], (cls.__name__, f)
  from stylepred_jax.configs import synthetic
  lay = experiment.setup(synthetic.get_config()).layout
  built = registry.build_model(m, lay)
  assert built.lstm_hidden == m.lstm_hidden and built.fc_hidden == tuple(m.fc_hidden)


class _Damped(nn.Module):
  layout: object
  num_cond: int = 2

  @nn.compact
  def __call__(self, frames, train: bool = False):
    w = self.param("w", nn.initializers.constant(0.5), ())
    return {"pred": frames[:, -1] + w * (frames[:, -1] - frames[:, -2])}


def test_a_toy_baseline_is_one_module_and_one_registry_call(smoke, tmp_path):
  from stylepred_jax.models import register_model
  register_model("toy_damped", loss="mse")(lambda cfg, layout: _Damped(layout))
  smoke.model.name = "toy_damped"
  res = experiment.train_and_evaluate(smoke, str(tmp_path))
  avg = res["sets"]["labelled4"]["labels"]["average"]
  assert set(avg) == {"toy_damped", "zero_velocity"}
  w = stylepred_jax.load(str(tmp_path)).params["w"]
  assert float(w) != 0.5                                    # it trained
  assert res["checkpoint"]["step"] == smoke.train.num_steps


def test_no_module_outside_data_and_evaluation_names_a_dataset():
  """Datasets are named only by their own modules (data/), the protocols that read them
  (evaluation/), the per-dataset config files (configs/) and the command-line mains (cli/,
  which were experiments/: e.g. the Table 1 analysis reads two named datasets)."""
  pat = re.compile(r"""["'](h36m|stylized|synthetic)["']|import (h36m|stylized|synthetic)\b|"""
                   r"""data\.(h36m|stylized|synthetic)\b|from stylepred_jax\.data\.(h36m|stylized|synthetic)""")
  bad = []
  for path in (ROOT / "stylepred_jax").rglob("*.py"):
    rel = path.relative_to(ROOT / "stylepred_jax").parts
    if rel[0] in ("data", "evaluation", "configs", "cli"):
      continue
    for i, line in enumerate(path.read_text().splitlines(), 1):
      if pat.search(line):
        bad.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
  assert not bad, "\n".join(bad)


def test_print_config_shows_comments():
  out = subprocess.run([sys.executable, "-m", "experiments.train", "--config=configs/synthetic.py",
                        "--print_config"], cwd=ROOT, capture_output=True, text=True, timeout=120)
  assert out.returncode == 0, out.stderr[-2000:]
  assert re.search(r"train\.unroll\s+= 5\s+# K unrolled", out.stdout)
  assert re.search(r"model\.attention_scale\s+= \"head\"\s+#", out.stdout)


def test_code_cites_the_repository_docs_not_outside_files():
  bad = []
  for sub in ("stylepred_jax", "experiments", "benchmarks", "tests", "configs"):
    for path in (ROOT / sub).rglob("*.py"):
      for i, line in enumerate(path.read_text().splitlines(), 1):
        if re.search(r"SPEC(\.md| s\.)|BASELINES\.md|shared/SPEC", line) and "re.search" not in line:
          bad.append(f"{path.relative_to(ROOT)}:{i}")
  assert not bad, bad
  for doc in ("model", "training", "protocols", "data", "baselines", "workdir", "extending",
              "performance", "results", "scaling", "figures", "sampling"):
    assert (ROOT / "docs" / f"{doc}.md").is_file(), doc
  cited = {m for sub in ("stylepred_jax", "experiments", "benchmarks", "configs")
           for path in (ROOT / sub).rglob("*.py") for m in re.findall(r"docs/([\w-]+\.md)", path.read_text())}
  assert cited and not [c for c in cited if not (ROOT / "docs" / c).is_file()], cited
