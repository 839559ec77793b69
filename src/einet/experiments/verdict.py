"""The paper's claims against what the learning study measured (`einet experiments`,
`einet study verdict`).

Each claim is an order between two methods (A above B on test AR@1, or at every N of the self-supervised
curve). Measured over seeds, it *holds* when A's mean is above B's and their seed ranges [min, max] do not
overlap, *fails* when A's mean is below B's and the ranges do not overlap, and lies *inside the seed spread*
otherwise. A claim whose methods the results lack is *not measured*.
"""

from __future__ import annotations

import numpy as np

from ..nuscenes.schema import LOCATION_ABBR

# The paper's figures (Explicit Interaction for Fusion-Based Place Recognition, Tables I-IV, BS split).
PAPER_TABLE1 = {"netvlad": 73.98, "mrnetvlad": 75.31, "ot": 74.67, "cvtnet": 79.20, "adafusion": 80.90,
                "lcpr": 85.63, "einet": 91.40}
PAPER_ABLATION = {"einet_rl": 84.95, "einet_rc": 87.29, "einet": 91.40}
PAPER_GENERALISATION = "EINet > LCPR > AdaFusion zero-shot on SON, SQ, SHV"
PAPER_DECODER_MS = 58.23  # Table IV: the image decoder, the slowest module (the other four 12.63 ms together)
MODULES = ("image encoder", "image decoder (CVT + decoder)", "OT-C", "OT-L", "cross-modal transformer")


def order(a: list[float], b: list[float]) -> str:
    """holds / fails / inside the seed spread, for "a above b" (per-seed values)."""
    if np.mean(a) > np.mean(b) and min(a) > max(b):
        return "holds"
    if np.mean(a) < np.mean(b) and max(a) < min(b):
        return "fails"
    return "inside the seed spread"


def _ar1(payload: dict | None) -> dict[str, list[float]]:
    return {} if payload is None else {e["model"]: e["ar@1"] for e in payload["table"]}


def _pairs(values: dict[str, list[float]], chain: list[str]) -> tuple[str, str]:
    """The verdict of each neighbouring pair of `chain` (best first) and the measured means in that order."""
    if not set(chain) <= set(values):
        return "not measured", ""
    verdicts = [order(values[a], values[b]) for a, b in zip(chain, chain[1:])]
    worst = "fails" if "fails" in verdicts else "inside the seed spread" if "inside the seed spread" in verdicts \
        else "holds"
    ranked = sorted(chain, key=lambda m: -np.mean(values[m]))
    return worst, " > ".join(f"{m} {np.mean(values[m]):.1f}" for m in ranked)


def curve_verdict(payload: dict | None, chain: list[str]) -> tuple[str, str]:
    """Fig. 3: each neighbouring pair of `chain` ordered at every N of the self-supervised AR@N curve."""
    if payload is None or "recall_curves" not in payload or not set(chain) <= set(payload["recall_curves"]["rows"]):
        return "not measured", ""
    rows = {m: np.array(v) for m, v in payload["recall_curves"]["rows"].items()}  # (seeds, N)
    verdicts = [order(list(rows[a][:, i]), list(rows[b][:, i])) for a, b in zip(chain, chain[1:])
                for i in range(rows[a].shape[1])]
    worst = "fails" if "fails" in verdicts else "inside the seed spread" if "inside the seed spread" in verdicts \
        else "holds"
    seeds = rows[chain[0]].shape[0]
    worst += " (one seed: no spread to judge)" if seeds == 1 else ""
    return worst, ", ".join(f"{m} AR@1 {rows[m][:, 0].mean():.1f} AR@25 {rows[m][:, -1].mean():.1f}" for m in chain)


def generalisation_verdict(payload: dict | None, chain: list[str]) -> tuple[str, str]:
    """Table III: each neighbouring pair of `chain` ordered on every unseen location (per-seed AR@1)."""
    if payload is None or not set(chain) <= set(payload["summary"]):
        return "not measured", ""
    locations = [loc for loc in next(iter(payload["summary"].values())) if loc != "trained"]
    verdicts = [_pairs({m: payload["summary"][m][loc]["per_seed"] for m in chain}, chain)[0] for loc in locations]
    worst = "fails" if "fails" in verdicts else "inside the seed spread" if "inside the seed spread" in verdicts \
        else "holds"
    summary = payload["summary"]
    measured = "; ".join(f"{LOCATION_ABBR[loc].upper()}: "
                         + ", ".join(f"{m} {summary[m][loc]['mean']:.1f}" for m in chain) for loc in locations)
    return worst, measured


def verdicts(supervised: dict | None, self_supervised: dict | None, runtime: dict | None,
             generalisation: dict | None = None) -> list[dict]:
    """One row per claim: the claim, the paper's figures, what was measured, the verdict."""
    ar1 = _ar1(supervised)
    table1 = sorted(PAPER_TABLE1, key=lambda m: -PAPER_TABLE1[m])
    rows = []
    verdict, measured = _pairs(ar1, table1)
    rows.append({"claim": "supervised ranking (Table I): " + " > ".join(table1),
                 "paper": ", ".join(f"{m} {PAPER_TABLE1[m]:.1f}" for m in table1), "measured": measured,
                 "verdict": verdict})
    best = [m for m in table1 if m != "einet" and m in ar1]
    if "einet" in ar1 and best:
        top = max(best, key=lambda m: np.mean(ar1[m]))
        rows.append({"claim": "EINet above every baseline (Table I)", "paper": "91.4 against LCPR's 85.6",
                     "measured": f"einet {np.mean(ar1['einet']):.1f}, best baseline {top} {np.mean(ar1[top]):.1f}",
                     "verdict": order(ar1["einet"], ar1[top])})
    fusion = ["einet", "lcpr", "adafusion"]
    verdict, measured = curve_verdict(self_supervised, fusion)
    rows.append({"claim": "self-supervised (Fig. 3): EINet > LCPR > AdaFusion at every N", "paper": "EINet on top "
                 "at every N (a figure without printed values)", "measured": measured, "verdict": verdict})
    verdict, measured = _pairs(ar1, ["einet", "einet_rc", "einet_rl"])
    rows.append({"claim": "ablation (Table II): EINet > EINet-rC > EINet-rL",
                 "paper": ", ".join(f"{m} {v:.1f}" for m, v in PAPER_ABLATION.items()), "measured": measured,
                 "verdict": verdict})
    verdict, measured = generalisation_verdict(generalisation, fusion)
    rows.append({"claim": "generalisation (Table III): EINet > LCPR > AdaFusion on every unseen location",
                 "paper": PAPER_GENERALISATION, "measured": measured, "verdict": verdict})
    rows.append(runtime_row(runtime))
    return rows


def runtime_row(runtime: dict | None) -> dict:
    """Table IV's claim: the image decoder is the slowest of the five modules (the pseudo-depth transform is
    not one of them) — from benchmarks/einet_runtime.py's result ({"device", "runs": {"fp32": {module: ms}}})."""
    row = {"claim": "runtime (Table IV): the image decoder is the slowest of the five modules",
           "paper": f"decoder {PAPER_DECODER_MS} ms, the other four 12.6 ms", "measured": "", "verdict": "not measured"}
    if runtime:
        times = {m: ms for m, ms in runtime["runs"]["fp32"].items() if m in MODULES}
        slowest = max(times, key=times.get)
        row.update(measured=", ".join(f"{m} {v:.1f} ms" for m, v in times.items()) +
                   f" ({runtime['device']}, preset {runtime['preset']})",
                   verdict="holds" if slowest.startswith("image decoder") else "fails")
    return row


def markdown(rows: list[dict]) -> str:
    lines = ["| claim | paper | measured here (test AR@1 %, mean over seeds) | verdict |", "|---|---|---|---|"]
    lines += [f"| {r['claim']} | {r['paper']} | {r['measured'] or '-'} | {r['verdict']} |" for r in rows]
    return "\n".join(lines) + "\n"
