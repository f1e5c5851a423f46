"""Every numeric config key has a range, and a bad value is one line naming key, value and range."""
import pytest

from stylepred_jax import config_check
from stylepred_jax.configs import h36m, h36m_3d, stylized_walk, synthetic
from stylepred_jax.errors import ConfigError
from stylepred_jax.workdir import flatten

CONFIGS = [(m, a) for m in (synthetic, h36m, h36m_3d, stylized_walk) for a in (None, "cpu", "smoke")
           if not (m is synthetic and a == "cpu")]


def _numeric(v):
  if isinstance(v, bool):
    return False
  if isinstance(v, (int, float)):
    return True
  return isinstance(v, (tuple, list)) and bool(v) and all(_numeric(x) for x in v)


def _set(c, key, value):
  *path, last = key.split(".")
  for k in path:
    c = c[k]
  c[last] = value


@pytest.mark.parametrize("module,arg", CONFIGS)
def test_every_numeric_key_has_a_range(module, arg):
  flat = flatten(module.get_config(arg).to_dict())
  missing = [k for k, v in flat.items() if _numeric(v) and k not in config_check.RANGES]
  assert not missing, f"numeric keys without a range in config_check.RANGES: {missing}"


@pytest.mark.parametrize("module,arg", CONFIGS)
def test_each_key_rejects_a_bad_value_in_one_line(module, arg):
  config_check.check_ranges(module.get_config(arg))            # the shipped values are in range
  flat = flatten(module.get_config(arg).to_dict())
  for key, rng in config_check.RANGES.items():
    if key not in flat or flat[key] is None:
      continue
    bad = rng.lo - 1 if rng.lo > -config_check.INF else rng.hi + 1
    c = module.get_config(arg)
    with c.unlocked():
      _set(c, key, (bad,) if isinstance(flat[key], (tuple, list)) else
           (int(bad) if isinstance(flat[key], int) else float(bad)))
    with pytest.raises(ConfigError) as e:
      config_check.check_ranges(c)
    msg = str(e.value)
    assert f"config.{key}=" in msg and str(rng) in msg and "\n" not in msg, msg


def test_negative_num_steps_is_refused(smoke):
  smoke.train.num_steps = -5
  with pytest.raises(ConfigError, match=r"config\.train\.num_steps=-5: expected an integer in \[0, inf\)"):
    config_check.validate(smoke)


def test_integer_ranges_refuse_fractions():
  assert not config_check.Range(1).ok(2.5) and config_check.Range(1).ok(2)
  assert str(config_check.Range(0.0, 1.0, integer=False, open_hi=True)) == "a number in [0, 1)"
