"""The verdict rules of docs/results.md (`stylepred_jax.verdicts`) on hand-made paired summaries."""
import json
import subprocess
import sys

import pytest

from stylepred_jax import verdicts
from stylepred_jax.verdicts import Claim

HMS = [80, 160, 320, 400, 560, 1000]


def _out(diff, half=0.01, sig=None, key="a - b", n_seeds=(5, 5)):
  sig = sig if sig is not None else [abs(d) > half for d in diff]
  entry = {"mean": list(diff), "ci95": [[d - half, d + half] for d in diff], "significant": sig,
           "share_a_lower": [1.0 if d < 0 else 0.0 for d in diff], "n_seeds": list(n_seeds),
           "n_clusters": 25}
  return {"horizons_ms": {"s": HMS}, "units": {"s": "radians"}, "paired": {"s": {"average": {key: entry}}}}


LOWER = Claim("a beats b", "a", "b", "s")


def test_lower_claims():
  assert verdicts.verdict(_out([-0.05] * 6), LOWER)["verdict"] == "held"
  r = verdicts.verdict(_out([-0.05, -0.04, 0.0, 0.0, 0.0, 0.0]), LOWER)
  assert r["verdict"] == "held" and r["at_ms"] == [80, 160]
  assert verdicts.verdict(_out([0.0] * 6), LOWER)["verdict"] == "undecided"
  r = verdicts.verdict(_out([0.0, 0.0, 0.0, 0.0, 0.05, 0.06]), LOWER)
  assert r["verdict"] == "not held" and r["at_ms"] == [560, 1000]
  r = verdicts.verdict(_out([-0.05, 0.0, 0.0, 0.0, 0.0, 0.06]), LOWER)
  assert r["verdict"] == "undecided" and r["at_ms"] == [80, 1000]          # the horizons disagree
  # a difference without Holm significance decides nothing, however large
  assert verdicts.verdict(_out([-0.2] * 6, sig=[False] * 6), LOWER)["verdict"] == "undecided"


def test_a_pair_stored_the_other_way_round_flips_sign_and_share():
  r = verdicts.verdict(_out([0.05] * 6, key="b - a", n_seeds=(3, 5)), LOWER)
  assert r["verdict"] == "held" and r["diff"][0] == -0.05 and r["share_a_lower"][0] == 1.0
  assert r["seeds"] == (5, 3) and r["ci95"][0] == pytest.approx((-0.06, -0.04))
  with pytest.raises(KeyError, match="no pair a - c"):
    verdicts.verdict(_out([0.0] * 6), Claim("x", "a", "c", "s"))


def test_parity_claims():
  par = Claim("a ~ b", "a", "b", "s", kind="parity", tolerance=0.05)
  assert verdicts.verdict(_out([0.01, -0.02, 0.0, 0.02, 0.03, 0.0], half=0.015), par)["verdict"] == "held"
  assert verdicts.verdict(_out([0.0, 0.0, 0.0, 0.0, 0.0, 0.04], half=0.03), par)["verdict"] == "undecided"
  r = verdicts.verdict(_out([0.0, 0.0, 0.0, 0.0, 0.0, 0.09], half=0.02), par)
  assert r["verdict"] == "not held" and r["at_ms"] == [1000]
  out = _out([0.0] * 6)
  out["paired"]["s"]["average"]["a - b"]["ci95"][2] = [None, None]         # too few units: no interval
  assert verdicts.verdict(out, par)["verdict"] == "undecided"


def test_verdict_table_from_a_smoke_compare(smoke, tmp_path):
  from stylepred_jax.compare import compare
  smoke.train.num_steps = 2
  compare(smoke, str(tmp_path), ["stylepred", "stylepred_wo_se"], seeds=(0, 1))
  claim = Claim("The style encoder helps", "stylepred", "stylepred_wo_se", "labelled4", source="toy")
  table = verdicts.verdict_table({"toy": json.load(open(tmp_path / "compare.json"))},
                                 [claim, Claim("not run", "a", "b", "s", source="h3.6m")])
  rows = table.splitlines()
  assert rows[2].startswith("| The style encoder helps | ") and "seeds 2 vs 2" in rows[2]
  assert rows[3] == "| not run | not run | no `h3.6m` compare given | |"
  out = subprocess.run([sys.executable, "-m", "experiments.verdicts", f"--compare=walking={tmp_path}"],
                       capture_output=True, text=True, timeout=120)
  assert out.returncode == 0, out.stderr[-1000:]
  assert ("| The style encoder helps (stylepred < w/o SE) | not run | compare.json has no set "
          "'labelled256'") in out.stdout                                  # the smoke compare scores labelled4
  assert "| Parity with TP-RNN on H3.6M (every interval within ±0.05 rad) | not run | no `h3.6m`" in out.stdout
