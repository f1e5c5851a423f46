"""`pytest --jax-times=N`: where the suite's time goes inside JAX (docs/performance.md,
twenty-sixth round).

Per test, in the test's own process, from `jax.monitoring`'s duration events: tracing to
jaxprs (top-level traces only, as JAX records them), lowering to MLIR, and XLA compiles or
reads from the persistent compilation cache, with the number of each. Subprocesses a test
starts are not seen: their time shows in the wall column only. At the end the N tests with
the most wall time are printed, then each file's totals. Works with and without xdist
(the numbers travel to the controller in each report's `user_properties`).
"""
from __future__ import annotations

import collections
import time

import pytest

_EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace",
           "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
           "/jax/core/compile/backend_compile_duration": "xla"}
_HITS = "/jax/compilation_cache/cache_hits"
_KEY = "jax_times"
_now: collections.Counter = collections.Counter()     # this process's running totals
_start: dict[str, tuple[float, collections.Counter]] = {}
_rows: dict[str, dict] = {}                            # the controller's (or a lone process's) rows


def _on_duration(event: str, secs: float, **_) -> None:
  k = _EVENTS.get(event)
  if k:
    _now[k] += secs
    _now[k + "_n"] += 1


def _on_event(event: str, **_) -> None:
  if event == _HITS:
    _now["hits"] += 1


def pytest_addoption(parser):
  parser.addoption("--jax-times", type=int, default=0, metavar="N",
                   help="print the N slowest tests with their JAX tracing, lowering and XLA "
                        "compile time, and each file's totals (0: off)")


def pytest_configure(config):
  if config.getoption("--jax-times"):
    import jax.monitoring
    jax.monitoring.register_event_duration_secs_listener(_on_duration)
    jax.monitoring.register_event_listener(_on_event)


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
  if item.config.getoption("--jax-times"):
    _start[item.nodeid] = (time.perf_counter(), _now.copy())


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
  if call.when == "teardown" and item.nodeid in _start:
    t0, c0 = _start.pop(item.nodeid)
    d = _now.copy()
    d.subtract(c0)
    item.user_properties.append((_KEY, {"wall": time.perf_counter() - t0, **d}))
  yield


def pytest_runtest_logreport(report):
  if report.when == "teardown":
    for k, v in report.user_properties:
      if k == _KEY:
        _rows[report.nodeid] = v


def _line(wall, r, name):
  return (f"{wall:8.1f} {r.get('trace', 0):8.1f} {r.get('lower', 0):8.1f} {r.get('xla', 0):8.1f} "
          f"{int(r.get('xla_n', 0)) - int(r.get('hits', 0)):9d} {int(r.get('hits', 0)):6d}  {name}")


def pytest_terminal_summary(terminalreporter, config):
  n = config.getoption("--jax-times")
  if not n or hasattr(config, "workerinput") or not _rows:
    return
  tr = terminalreporter
  head = f"{'wall s':>8} {'trace s':>8} {'lower s':>8} {'XLA s':>8} {'compiles':>9} {'hits':>6}"
  tr.write_sep("-", f"JAX time of the {min(n, len(_rows))} slowest of {len(_rows)} tests "
                    "(in each test's process; subprocesses in wall only)")
  tr.write_line(head + "  test")
  for name, r in sorted(_rows.items(), key=lambda kv: -kv[1]["wall"])[:n]:
    tr.write_line(_line(r["wall"], r, name))
  files: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
  for name, r in _rows.items():
    files[name.split("::")[0]].update(r)
  tr.write_sep("-", "JAX time by file")
  tr.write_line(head + "  file")
  for name, r in sorted(files.items(), key=lambda kv: -kv[1]["wall"]):
    tr.write_line(_line(r["wall"], r, name))
  total = sum(files.values(), collections.Counter())
  tr.write_line(_line(total["wall"], total, f"all {len(_rows)} tests"))
