"""Reads a langshape build back with pyarrow, as a consumer would, and checks its shape.

usage: read_back.py BUILD_DIR EXPECTED_OBJECTS
"""
import json
import sys
from collections import Counter
from pathlib import Path

import pyarrow.dataset as ds
import pyarrow.parquet as pq


def main() -> int:
    root = Path(sys.argv[1])
    expected = int(sys.argv[2])
    meta = json.loads((root / "dataset.json").read_text())

    objects = ds.dataset(root / "objects", format="parquet").to_table()
    clouds = ds.dataset(root / "clouds", format="parquet").to_table(
        columns=["object_id", "kind", "observation", "points", "labels", "hit_count"]
    )
    assert objects.num_rows == expected, (objects.num_rows, expected)
    assert objects.num_rows == meta["tables"]["objects"]["rows"]
    assert clouds.num_rows == 13 * expected, clouds.num_rows
    assert clouds.num_rows == meta["tables"]["clouds"]["rows"]

    per_object = Counter(clouds.column("object_id").to_pylist())
    assert set(per_object.values()) == {13}, per_object
    kinds = clouds.column("kind").to_pylist()
    npoints = [len(p) for p in clouds.column("points").to_pylist()]
    for k, n in zip(kinds, npoints):
        assert n == (10000 if k == "full" else 4096), (k, n)
    nlabels = [len(l) for l in clouds.column("labels").to_pylist()]
    assert nlabels == npoints

    # Grasps: at most 60 per (object, part), every row keyed by an object of the build.
    if (root / "grasps").exists():
        grasps = ds.dataset(root / "grasps", format="parquet").to_table(
            columns=["object_id", "part_label", "width_m", "reachable"]
        )
        assert grasps.num_rows == meta["tables"]["grasps"]["rows"], grasps.num_rows
        per_part = Counter(zip(grasps.column("object_id").to_pylist(),
                               grasps.column("part_label").to_pylist()))
        assert max(per_part.values(), default=0) <= 60, per_part
        ids = set(objects.column("object_id").to_pylist())
        assert {o for o, _ in per_part} <= ids

    # Grasp labels: one per grasp, a failure reason exactly when the grasp failed.
    if (root / "grasp_labels").exists():
        labels = ds.dataset(root / "grasp_labels", format="parquet").to_table(
            columns=["object_id", "success", "failure_reason", "mass_kg"]
        )
        assert labels.num_rows == meta["tables"]["grasp_labels"]["rows"], labels.num_rows
        assert labels.num_rows == grasps.num_rows, (labels.num_rows, grasps.num_rows)
        for ok, reason in zip(labels.column("success").to_pylist(),
                              labels.column("failure_reason").to_pylist()):
            assert ok == (reason is None), (ok, reason)

    # Key-value metadata carries the schema version and fingerprint.
    first = sorted((root / "clouds").glob("*.parquet"))[0]
    kv = pq.ParquetFile(first).metadata.metadata
    assert kv[b"langshape.schema_version"] == meta["schema_version"].encode()
    assert len(kv[b"langshape.fingerprint"]) == 64
    print(f"pyarrow: {objects.num_rows} objects, {clouds.num_rows} observations, "
          f"{sum(npoints)} points: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
