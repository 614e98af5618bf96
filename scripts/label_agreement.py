"""How far two builds' grasp labels agree on the same grasps (issue 27's second setup).

Usage: .tools/venv/bin/python scripts/label_agreement.py BUILD_A BUILD_B

Both builds must hold the same `grasps` (the same manifest up to the label stage's
settings: a decomposition, a time step, a gripper). Joins `grasp_labels` per (object_id,
part_label, grasp_index) and prints the success rates, the share of grasps labelled alike,
Cohen's kappa on the nominal label and on the robust majority (a robust probability of at
least 0.5), and the failure reasons of A against those of B.
"""

import glob
import sys

import pandas as pd
import pyarrow.parquet as pq

KEYS = ["object_id", "part_label", "grasp_index"]


def labels(root):
    files = sorted(glob.glob(f"{root}/grasp_labels/*.parquet"))
    if not files:
        sys.exit(f"{root}: no grasp_labels shards; build it with `langshape build`")
    return pd.concat([pq.read_table(f).to_pandas() for f in files], ignore_index=True)


def kappa(a, b):
    """Share alike and Cohen's kappa of two boolean series."""
    a, b = a.astype(int), b.astype(int)
    observed = float((a == b).mean())
    pa, pb = a.mean(), b.mean()
    expected = pa * pb + (1 - pa) * (1 - pb)
    return observed, (observed - expected) / (1 - expected) if expected < 1 else 1.0


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    a, b = labels(sys.argv[1]), labels(sys.argv[2])
    m = a.merge(b, on=KEYS, suffixes=("_a", "_b"))
    print(f"grasps: A {len(a)}, B {len(b)}, in both {len(m)}")
    if m.empty:
        sys.exit("no grasp in both builds: are they built from the same manifest?")
    alike, k = kappa(m.success_a, m.success_b)
    print(
        f"nominal success: A {m.success_a.mean():.4f}, B {m.success_b.mean():.4f}; "
        f"alike {alike:.4f}, kappa {k:.3f}"
    )
    if (m.robust_trials_a > 0).all() and (m.robust_trials_b > 0).all():
        ra = m.robust_success_probability_a >= 0.5
        rb = m.robust_success_probability_b >= 0.5
        alike, k = kappa(ra, rb)
        print(f"robust majority: alike {alike:.4f}, kappa {k:.3f}")
    pd.set_option("display.width", 200)
    pd.set_option("display.max_columns", 20)
    print("failure reasons, A (rows) against B (columns):")
    print(
        pd.crosstab(
            m.failure_reason_a.fillna("success"),
            m.failure_reason_b.fillna("success"),
            margins=True,
        )
    )


if __name__ == "__main__":
    main()
