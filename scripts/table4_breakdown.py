#!/usr/bin/env python3
"""Where Table IV's instructions go: reads `langshape benchmark-grasping --json` reports and
prints, per configuration, how many instructions had a candidate, how the executed grasps
ended (the MuJoCo trial's failure reasons) and how many lifted grasps held another part;
and, for a learned region, its precision on the instructed part (`region_on_part /
region_points`, per instruction and pooled) and how many instructions it put wholly on
another part (precision under 0.2). Reports with `mesh_check` (2026-12-22 on) add, per
configuration, how many initial penetrations had the open hand meet the object's true mesh
(geometry the view did not show) rather than only its convex decomposition. Last, for
part grounding, which parts most often had no candidate on them (flat parts lying on the
table, parts narrower or wider than the jaw can take in that placement), named by the
report's `category` (a report from before that field names the object's synset).

Usage: python3 scripts/table4_breakdown.py REPORT.json [REPORT.json ...]
Standard library only, so any Python 3.8+ runs it.
"""

import json
import sys
from collections import Counter


def describe(row):
    obp = ", one_best_part" if row["one_best_part"] else ""
    return f"{row['area'].replace('_', ' ')}, {row['selection'].replace('_', '-')}{obp}"


def breakdown(path):
    with open(path, encoding="utf-8") as f:
        report = json.load(f)
    rows = report["rows"]
    print(f"{path}: {report['split_mode']} {report['split']}, region {report['grounding']}, "
          f"scorer {report['scorer']}")
    per_row = [
        {"n": 0, "sampled": 0, "candidates": 0, "executed": 0, "lifted": 0, "on_part": 0,
         "lifted_off_part": 0, "failures": Counter(), "pen_mesh": 0, "checked": False}
        for _ in rows
    ]
    for ins in report["instructions"]:
        for o in ins["outcomes"]:
            r = per_row[o["row"]]
            r["n"] += 1
            r["sampled"] += bool(o["sampled"])
            r["candidates"] += o["candidates"] > 0
            if not o["executed"]:
                continue
            r["executed"] += 1
            if o["lifted"]:
                r["lifted"] += 1
                if o["on_part"]:
                    r["on_part"] += 1
                else:
                    r["lifted_off_part"] += 1
            else:
                r["failures"][o["failure"] or "unknown"] += 1
            if o.get("mesh_check") is not None:
                r["checked"] = True
                if o["failure"] == "initial_penetration" and o["mesh_check"] != "free":
                    r["pen_mesh"] += 1
    reasons = sorted({k for r in per_row for k in r["failures"]})
    checked = any(r["checked"] for r in per_row)
    head = (["configuration", "instr.", "no cand.", "executed", "lifted", "on part",
             "lifted, off part"] + reasons
            + (["penetration on the mesh"] if checked else []))
    lines = [head]
    for row, r in zip(rows, per_row):
        lines.append([describe(row), r["n"], r["n"] - r["candidates"], r["executed"], r["lifted"],
                      r["on_part"], r["lifted_off_part"]]
                     + [r["failures"].get(k, 0) for k in reasons]
                     + ([r["pen_mesh"]] if checked else []))
    widths = [max(len(str(line[i])) for line in lines) for i in range(len(head))]
    for line in lines:
        print("  " + "  ".join(str(v).rjust(w) if i else str(v).ljust(w)
                               for i, (v, w) in enumerate(zip(line, widths))))
    # The region of each instruction once (it does not depend on the configuration).
    seen = {}
    for ins in report["instructions"]:
        key = (ins["object_id"], ins["part_label"], ins["sentence_id"], ins["observation"])
        seen[key] = (ins["region_points"], ins["region_on_part"])
    with_region = [(p, q) for p, q in seen.values() if p > 0]
    if with_region:
        precision = [q / p for p, q in with_region]
        pooled = sum(q for _, q in with_region) / sum(p for p, _ in with_region)
        wrong = sum(1 for v in precision if v < 0.2)
        print(f"  region: {len(with_region)} of {len(seen)} instructions have one; precision on "
              f"the instructed part {sum(precision) / len(precision):.3f} per instruction, "
              f"{pooled:.3f} pooled; {wrong} under 0.2 (grounded on another part)")
    else:
        print(f"  region: none of {len(seen)} instructions has one")
    no_candidate_by_part(report)
    coverage_by_part(report)


def part_grounding_by_part(report):
    """The first part-grounding row without one_best_part, and per part ("category part"):
    instructions, those without a candidate, those with a candidate on the part (reports from
    2026-12-25 on), and the detections' rejections summed; None without such a row."""
    part_rows = [i for i, row in enumerate(report["rows"])
                 if row["area"] == "part_grounding" and not row["one_best_part"]]
    if not part_rows:
        return None
    first = part_rows[0]
    total, empty, covered, rejected = Counter(), Counter(), Counter(), Counter()
    for ins in report["instructions"]:
        # Reports from before 2026-12-22's `category` field name the object's synset instead.
        category = ins.get("category") or ins["object_id"].split("/")[0]
        key = f"{category} {ins['part_name']}"
        for o in ins["outcomes"]:
            if o["row"] != first:
                continue
            total[key] += 1
            empty[key] += o["candidates"] == 0
            if "candidates_on_part" in o:
                covered[key] += o["candidates_on_part"] > 0
                rejected.update(o["rejected"])
    has_coverage = any("candidates_on_part" in o for ins in report["instructions"]
                       for o in ins["outcomes"])
    return first, total, empty, (covered if has_coverage else None), rejected


def ranked_parts(total, count, worst_first, shown):
    """`count` per part as "part n/total", the parts `worst_first` ranks first."""
    ranked = sorted((k for k in total if worst_first(k) is not None), key=worst_first)
    listed = ", ".join(f"{k} {count[k]}/{total[k]}" for k in ranked[:shown])
    more = f" (and {len(ranked) - shown} more parts)" if len(ranked) > shown else ""
    return ranked, listed + more


def no_candidate_by_part(report, shown=8):
    """The parts whose instructions most often found no candidate under part grounding."""
    counts = part_grounding_by_part(report)
    if counts is None:
        return
    first, total, empty, _, _ = counts
    ranked, listed = ranked_parts(
        total, empty, lambda k: (-empty[k] / total[k], -total[k], k) if empty[k] else None, shown)
    if not ranked:
        print("  no candidate, by part: every instruction had one")
        return
    print(f"  no candidate, by part ({describe(report['rows'][first])}): {listed}")


def coverage_by_part(report, shown=12):
    """Part grounding's coverage (reports from 2026-12-25 on): the share of instructions with a
    candidate whose contacts both lie on the instructed part, overall and for the parts that
    have it least, and why the detections turned trials down, summed."""
    counts = part_grounding_by_part(report)
    if counts is None or counts[3] is None:
        return
    first, total, _, covered, rejected = counts
    n, c = sum(total.values()), sum(covered.values())
    print(f"  coverage ({describe(report['rows'][first])}): {c} of {n} instructions "
          f"({100 * c / n:.1f}%) have a candidate on the instructed part")
    ranked, listed = ranked_parts(
        total, covered,
        lambda k: (covered[k] / total[k], -total[k], k) if covered[k] < total[k] else None, shown)
    if ranked:
        print(f"  coverage, lowest parts: {listed}")
    reasons = ", ".join(f"{k} {v}" for k, v in rejected.most_common() if v)
    print(f"  rejected (trials and approaches, summed): {reasons}")


def main():
    if len(sys.argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        sys.exit(2)
    for path in sys.argv[1:]:
        breakdown(path)


if __name__ == "__main__":
    main()
