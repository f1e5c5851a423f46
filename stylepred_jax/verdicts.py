"""The verdict table of docs/results.md: one row per claim of the paper, from `compare.json`.

A claim is a paired difference A - B on one window set (`Claim`). Its verdict
is read off the seed-aware paired summary that `compare` wrote (95 %
t-interval over test units and training seeds, Holm over the set's pairs x
horizons; docs/protocols.md), with these rules:

  lower   held       A - B significantly < 0 (Holm) at one horizon or more, > 0 at none
          not held   significantly > 0 at one horizon or more, < 0 at none
          undecided  neither (or both: the horizons disagree, named in the row)
  parity  held       every horizon's interval inside [-tol, +tol]
          not held   some horizon significant with |A - B| > tol
          undecided  otherwise

A cell whose interval could not be formed (too few units or seeds) counts as
not significant. The row carries the figure: the differences per horizon,
the share of seed pairs in which A is lower, the seeds and the units.
"""
from __future__ import annotations

import dataclasses
from typing import Sequence


@dataclasses.dataclass(frozen=True)
class Claim:
  text: str
  a: str
  b: str
  set_name: str
  kind: str = "lower"          # lower | parity
  tolerance: float = 0.0       # parity: |A - B| allowed, in the set's unit
  label: str = "average"
  source: str = ""             # which compare (a key of the `compares` mapping)


# The paper's claims, on the sets of the project's compare commands (docs/results.md).
PAPER_CLAIMS = (
    Claim("The style encoder helps (stylepred < w/o SE)", "stylepred", "stylepred_wo_se",
          "labelled256", source="walking"),
    Claim("Transformer + GMM beats FC + Gaussian", "stylepred", "stylepred_fc_gauss", "labelled256",
          source="walking"),
    Claim("Beats TP-RNN on stylized walking", "stylepred", "tprnn_adam", "labelled256",
          source="walking"),
    Claim("Beats Seq2seq (residual unsup.) on stylized walking", "stylepred", "seq2seq_unsup_adam",
          "labelled256", source="walking"),
    Claim("Beats Seq2seq (residual sup., privileged style one-hot) on stylized walking", "stylepred",
          "seq2seq_sup_adam", "labelled256", source="walking"),
    Claim("Parity with TP-RNN on H3.6M (every interval within ±0.05 rad)", "stylepred", "tprnn_adam",
          "srnn256", kind="parity", tolerance=0.05, source="h3.6m"),
)


def _pair(out: dict, claim: Claim) -> tuple[dict, float]:
  """(paired summary, sign): the entry A - B, or B - A with its sign flipped."""
  if claim.label not in out["paired"].get(claim.set_name, {}):
    raise KeyError(f"compare.json has no set {claim.set_name!r} (label {claim.label!r}); sets: "
                   f"{sorted(out['paired'])}")
  fam = out["paired"][claim.set_name][claim.label]
  if f"{claim.a} - {claim.b}" in fam:
    return fam[f"{claim.a} - {claim.b}"], 1.0
  if f"{claim.b} - {claim.a}" in fam:
    return fam[f"{claim.b} - {claim.a}"], -1.0
  raise KeyError(f"compare.json has no pair {claim.a} - {claim.b} in set {claim.set_name}, "
                 f"label {claim.label}; pairs: {sorted(fam)}")


def verdict(out: dict, claim: Claim) -> dict:
  """{"verdict", "at_ms", "diff", "ci95", "share_a_lower", "seeds", "units"} of one claim."""
  m, sign = _pair(out, claim)
  hms = out["horizons_ms"][claim.set_name]
  diff = [sign * x for x in m["mean"]]
  ci = [(None, None) if lo is None else tuple(sorted((sign * lo, sign * hi))) for lo, hi in m["ci95"]]
  sig = m.get("significant") or [False] * len(hms)
  share = m.get("share_a_lower")
  if share is not None and sign < 0:
    share = [None if s is None else 1.0 - s for s in share]
  lower = [h for h, d, s in zip(hms, diff, sig) if s and d < 0]
  higher = [h for h, d, s in zip(hms, diff, sig) if s and d > 0]
  if claim.kind == "parity":
    inside = all(lo is not None and -claim.tolerance <= lo and hi <= claim.tolerance for lo, hi in ci)
    beyond = [h for h, d, s in zip(hms, diff, sig) if s and abs(d) > claim.tolerance]
    v, at = ("held", hms) if inside else ("not held", beyond) if beyond else ("undecided", [])
  elif claim.kind == "lower":
    v, at = (("held", lower) if lower and not higher else ("not held", higher) if higher and not lower
             else ("undecided", lower + higher))
  else:
    raise ValueError(f"claim {claim.text!r}: kind {claim.kind!r}; expected lower or parity")
  return {"verdict": v, "at_ms": at, "diff": diff, "ci95": ci, "significant": sig,
          "share_a_lower": share, "seeds": tuple(m["n_seeds"][::int(sign)]),
          "units": m.get("n_clusters"), "unit": out.get("units", {}).get(claim.set_name, out.get("unit"))}


def _row(claim: Claim, r: dict, command: str) -> str:
  name = r["verdict"]
  if r["verdict"] != "undecided" and r["at_ms"]:
    name = f"**{name}** (at {', '.join(str(h) for h in r['at_ms'])} ms)"
  elif r["at_ms"]:
    name += f" (significant both ways: {', '.join(str(h) for h in r['at_ms'])} ms)"
  diffs = " ".join((f"**{d:+.3f}**" if s else f"{d:+.3f}") for d, s in zip(r["diff"], r["significant"]))
  share = ("" if r["share_a_lower"] is None else "; share of seed pairs with A lower "
           + " ".join("n/a" if s is None else f"{s:.2f}" for s in r["share_a_lower"]))
  seeds = r["seeds"]
  fig = (f"{claim.set_name}: {diffs} {r['unit']}{share}; seeds {seeds[0]} vs {seeds[1]}, "
         f"{r['units']} units")
  return f"| {claim.text} | {name} | {fig} | {command} |"


def verdict_table(compares: dict[str, dict], claims: Sequence[Claim] = PAPER_CLAIMS,
                  commands: dict[str, str] | None = None) -> str:
  """The markdown verdict table: one row per claim whose compare is in `compares`
  (source name -> compare.json), the rest listed as not run."""
  commands = commands or {}
  lines = ["| claim | verdict | paired figure (A - B; bold: significant after Holm) | made by |",
           "|---|---|---|---|"]
  for c in claims:
    if c.source not in compares:
      lines.append(f"| {c.text} | not run | no `{c.source}` compare given | |")
      continue
    try:
      r = verdict(compares[c.source], c)
    except KeyError as e:
      lines.append(f"| {c.text} | not run | {str(e).strip(chr(34))} | |")
      continue
    lines.append(_row(c, r, commands.get(c.source, f"{c.source} compare")))
  return "\n".join(lines)
