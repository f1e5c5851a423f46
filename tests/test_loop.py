"""The training loop's parts (`stylepred_jax.loop`), each on its own."""
import json
import os

import jax.numpy as jnp
import numpy as np
import pytest

from stylepred_jax import host, loop
from stylepred_jax.errors import Interrupted, NonFiniteError


def test_itstime_is_every_kth_step_and_the_last():
  assert [s for s in range(1, 11) if loop.itstime(s, 4, 10)] == [4, 8, 10]
  assert [s for s in range(1, 11) if loop.itstime(s, 0, 10)] == []
  assert [s for s in range(1, 4) if loop.itstime(s, 100, 3)] == [3]


def test_prefetch_yields_every_batch_in_order_put_ahead():
  put_log = []

  def put(b):
    put_log.append(b)
    return b * 10

  got = []
  for x in loop.prefetch(iter(range(6)), put, size=2):
    got.append(x)
    # when batch i is handed out, batches up to i + 2 are already on their way
    assert len(put_log) == min(len(got) + 2, 6)
  assert got == [0, 10, 20, 30, 40, 50]
  assert list(loop.prefetch(iter([]), put)) == []


class _Ckpt:
  def __init__(self):
    self.saved, self.directory = {}, "/nowhere"

  def latest_step(self):
    return max(self.saved) if self.saved else None

  def save(self, step, state, rng, meta):
    self.saved[step] = meta


class _State:
  def __init__(self, step, p):
    self.step, self.params = step, {"w": jnp.asarray(p)}


def test_saver_saves_finite_params_with_the_data_position_and_refuses_others():
  ck = _Ckpt()
  s = loop.Saver(ck, 5, {"config": 1}, {"seed": 3})
  s.save(5, _State(5, [1.0]), None)
  assert ck.saved[5] == {"config": 1, "data": {"next_step": 5, "seed": 3}}
  with pytest.raises(NonFiniteError, match="step 6"):
    s.save(6, _State(6, [np.nan]), None)
  assert 6 not in ck.saved


def test_saver_on_interrupt_saves_the_current_step_once_and_raises():
  ck = _Ckpt()
  s = loop.Saver(ck, 100, {}, {})
  with pytest.raises(Interrupted, match="saved step 7") as e:
    s.on_interrupt(_State(7, [1.0]), None, 15)
  assert e.value.exit_code == 143 and list(ck.saved) == [7]
  with pytest.raises(Interrupted, match="saved step 7"):
    s.on_interrupt(_State(7, [1.0]), None, 2)            # already saved: not again
  assert list(ck.saved) == [7]


def test_best_val_keeps_the_lowest_finite_error():
  ck, best_ck = _Ckpt(), _Ckpt()
  vals = iter([0.5, 0.7, np.nan, 0.3])
  b = loop.BestVal(lambda params: next(vals), 10, best_ck, loop.Saver(ck, 10, {}, {}))
  recs = [b.run(s, _State(s, [1.0]), None, {"step": s} if s == 20 else None) for s in (10, 20, 30, 40)]
  assert [r["val_error"] for r in recs[:2]] == [0.5, 0.7] and recs[1]["step"] == 20
  assert sorted(best_ck.saved) == [10, 40] and best_ck.saved[40]["val_error"] == 0.3
  assert b.best == 0.3


def test_finite_watch_names_the_first_bad_step_and_counts_skips():
  w = loop.FiniteWatch(skip=False)
  traces = loop.FiniteWatch._update._cache_size()
  for step, loss in ((1, 1.0), (2, float("inf")), (3, float("nan"))):
    w.update(step, {"loss": jnp.asarray(loss), "grad_norm": jnp.asarray(1.0)})
  assert loop.FiniteWatch._update._cache_size() - traces <= 1     # the step number: no retrace
  with pytest.raises(NonFiniteError, match="at step 2"):
    w.check(_Ckpt())
  s = loop.FiniteWatch(skip=True)
  for step in (1, 2, 3):
    s.update(step, {"loss": jnp.asarray(np.nan), "grad_norm": jnp.asarray(1.0),
                    "skipped": jnp.asarray(1, jnp.int32)})
  s.check(_Ckpt())                                         # skip: no error
  assert s.skipped() == 3


def test_timing_record_sums_over_resumes(tmp_path):
  t = loop.Timing(0)
  t.record(str(tmp_path), 10)
  loop.Timing(10).record(str(tmp_path), 5)
  rec = json.loads((tmp_path / "train_time.json").read_text())
  assert rec["steps"] == 15 and rec["seconds"] >= 0
  assert rec["machine"] == host.machine()          # platform, devices, CPUs and CPU model
  assert rec["numerics"] == [host.numerics()]       # one entry for both processes


def test_timing_record_keeps_every_setting_a_run_trained_under(tmp_path, monkeypatch):
  loop.Timing(0).record(str(tmp_path), 10)
  monkeypatch.setattr(host, "numerics", lambda: "elsewhere; jax 0; XLA_FLAGS none")
  loop.Timing(10).record(str(tmp_path), 5)
  loop.Timing(15).record(str(tmp_path), 5)
  rec = json.loads((tmp_path / "train_time.json").read_text())
  assert rec["steps"] == 20
  assert rec["numerics"][1:] == ["elsewhere; jax 0; XLA_FLAGS none"] and len(rec["numerics"]) == 2


def test_metrics_log_drops_records_after_the_resume_step(tmp_path):
  m = loop.MetricsLog(str(tmp_path), 0)
  for s in (1, 2, 3):
    m.write({"step": s, "loss": float(s)})
  m.close()
  with open(os.path.join(tmp_path, "metrics.jsonl"), "a") as f:
    f.write('{"step": 4, "lo')                             # a line torn by a kill
  m = loop.MetricsLog(str(tmp_path), 2)
  m.close()
  lines = (tmp_path / "metrics.jsonl").read_text().splitlines()
  assert [json.loads(x)["step"] for x in lines] == [1, 2]
