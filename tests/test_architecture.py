"""The import graph keeps the layers of docs/architecture.md: no import runs back up, no circles."""
import ast
import collections
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1] / "stylepred_jax"

# Lowest first; a module may import its own layer and the ones below (docs/architecture.md).
LAYERS = [
    ("base", ("errors", "io_util", "log_util", "layout", "rotations", "plugins", "parallel",
              "host", "configs", "workdir", "registry")),
    ("metrics", ("metrics", "losses")),
    ("data", ("data",)),
    ("models", ("models", "rollout", "train_step", "checkpoint")),
    ("evaluation", ("evaluation",)),
    ("experiment", ("config_check", "loop", "experiment", "predictor")),
    ("applications", ("compare", "export", "presets", "plotting", "sample", "style_space", "analysis",
                      "verdicts")),
    ("cli", ("cli", "")),                      # "" = the package itself (stylepred_jax/__init__.py)
]


def _layer(mod: str) -> int:
  rel = mod.removeprefix("stylepred_jax").removeprefix(".")
  top = rel.split(".")[0]
  for i, (_, names) in enumerate(LAYERS):
    if top in names:
      return i
  raise AssertionError(f"{mod}: in no layer of docs/architecture.md")


def _graph():
  mods = {}
  for p in ROOT.rglob("*.py"):
    rel = p.relative_to(ROOT.parent).with_suffix("").parts
    mods[".".join(rel[:-1] if rel[-1] == "__init__" else rel)] = p
  graph = collections.defaultdict(set)
  for name, p in mods.items():
    for node in ast.walk(ast.parse(p.read_text())):         # module- and function-level imports
      if isinstance(node, ast.Import):
        targets = [a.name for a in node.names]
      elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
        targets = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in mods else node.module
                   for a in node.names]
      else:
        continue
      graph[name] |= {t for t in targets if t in mods and t != name}
  return mods, graph


def test_no_import_runs_back_up():
  mods, graph = _graph()
  up = [f"{a} ({LAYERS[_layer(a)][0]}) imports {b} ({LAYERS[_layer(b)][0]})"
        for a in sorted(graph) for b in sorted(graph[a]) if _layer(b) > _layer(a)]
  assert not up, "\n".join(up)
  for m in mods:
    _layer(m)                                               # every module is in a layer


def test_no_import_circles():
  _, graph = _graph()
  index, low, stack, on, cycles, counter = {}, {}, [], set(), [], [0]

  def visit(v):
    index[v] = low[v] = counter[0]
    counter[0] += 1
    stack.append(v)
    on.add(v)
    for w in graph.get(v, ()):
      if w not in index:
        visit(w)
        low[v] = min(low[v], low[w])
      elif w in on:
        low[v] = min(low[v], index[w])
    if low[v] == index[v]:
      comp = []
      while True:
        w = stack.pop()
        on.discard(w)
        comp.append(w)
        if w == v:
          break
      if len(comp) > 1:
        cycles.append(sorted(comp))

  for v in list(graph):
    if v not in index:
      visit(v)
  assert not cycles, cycles


def test_no_function_is_over_60_lines():
  long = []
  for p in sorted(ROOT.rglob("*.py")):
    for node in ast.walk(ast.parse(p.read_text())):
      if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
        n = node.end_lineno - node.lineno + 1
        if n > 60:
          long.append(f"{p.relative_to(ROOT.parent)}:{node.lineno} {node.name}: {n} lines")
  assert not long, "\n".join(long)


def test_mains_are_thin():
  """Every experiments/*.py is argument parsing plus one library call: <= 60 code lines."""
  thick = []
  for p in sorted((ROOT.parent / "experiments").glob("*.py")):
    code = [l for l in p.read_text().splitlines() if l.strip() and not l.strip().startswith("#")]
    if len(code) > 60:
      thick.append(f"{p.name}: {len(code)} code lines")
  assert not thick, thick


def test_checkpoint_choice_lives_in_one_module():
  """The best-val directory's name and the values of train.select are spelled in checkpoint.py only."""
  spelled = sorted(str(p.relative_to(ROOT.parent)) for p in ROOT.rglob("*.py")
                   if '"checkpoints_best"' in p.read_text() or "'checkpoints_best'" in p.read_text())
  assert spelled == ["stylepred_jax/checkpoint.py"], spelled
  tests = sorted(str(p.relative_to(ROOT.parent)) for p in ROOT.rglob("*.py")
                 if "select ==" in p.read_text() or "select !=" in p.read_text())
  assert tests == ["stylepred_jax/checkpoint.py"], tests
