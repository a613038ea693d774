"""The rows of an information analysis (`analysis.mi.pipeline.analyse`) as Markdown summary tables."""

from __future__ import annotations

import math
from collections.abc import Sequence

from analysis.mi.spec import TARGETS


def _first_label(rows: Sequence[dict[str, object]], *prefixes: str) -> str | None:
    return next((str(r["label"]) for r in rows if str(r["label"]).startswith(prefixes)), None)


def _nan(value: object) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def markdown_tables(rows: Sequence[dict[str, object]]) -> str:
    """Per robot and target: raw paper-style ASH (labelled: it grows with the dimension), its null and corrected
    value, the k-NN estimate (KSG, or the mixed KSG for the reward) less its null, and the decoder lower bound,
    bits with intervals; under each level the nesting check of each estimate
    (`analysis.mi.pipeline.annotate_nesting`)."""
    ash = _first_label(rows, "ash")
    index = {(r["robot"], r["level"], r["sensors"], r["target"], r["label"]): r for r in rows}

    def ci(r) -> str:
        return "" if _nan(r["ci_low"]) else f" [{r['ci_low']:.2f}, {r['ci_high']:.2f}]"

    out = []
    for robot in dict.fromkeys(r["robot"] for r in rows):
        for target in TARGETS:
            keys = [k for k in index if k[0] == robot and k[3] == target]
            if not keys:
                continue
            mine = [index[k] for k in keys]
            knn, bound = _first_label(mine, "ksg", "mksg"), _first_label(mine, "bound")
            out.append(f"\n{robot}, I(observations; {target}):\n")
            head = "| level | sensors | dims |"
            if ash:
                head += f" raw {ash} (paper; grows with dims) | {ash} null | {ash} corrected [CI] |"
            if knn:
                head += f" {knn} corrected [CI] |"
            if bound:
                head += f" {bound} lower bound [CI] |"
            out += [head, "|" + "---|" * (head.count("|") - 1)]
            notes = []
            for level in sorted({k[1] for k in keys}):
                for s in dict.fromkeys(k[2] for k in keys if k[1] == level):
                    a, k, b = (index.get((robot, level, s, target, lab)) for lab in (ash, knn, bound))
                    some = a or k or b
                    if some is None:
                        continue
                    line = f"| {level} | {s} | {some['x_dims']}x{some['y_dims']} |"
                    if ash:
                        line += (f" {a['estimate']:.2f} | {a['null_mean']:.2f} | {a['corrected']:.2f}{ci(a)} |"
                                 if a else " | | |")
                    if knn:
                        line += f" {k['corrected']:.2f}{ci(k)} |" if k else " |"
                    if bound:
                        line += f" {b['corrected']:.2f}{ci(b)} |" if b else " |"
                    out.append(line)
                for lab in (ash, knn, bound):
                    r = next((index[k] for k in keys if k[1] == level and k[4] == lab), None)
                    if r is not None and r.get("nesting"):
                        text = f"{r['nesting']}" + (f" ({r['nesting_note']})" if r.get("nesting_note") else "")
                        notes.append(f"- level {level}, {lab}: both >= angles, imu {text}")
            out += ["", *notes]
    return "\n".join(out) + "\n"
