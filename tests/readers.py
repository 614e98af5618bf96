"""Reads a finished langshape build with every reader the dataset card promises (pyarrow,
pandas, DuckDB, polars, Hugging Face datasets), checks that each sees the row counts
dataset.json records, loads every table by name through the card's Hub front matter
(`load_dataset(DIR, config)`), validates croissant.json with mlcroissant and reads two of its
record sets, runs the card's own loading snippets, and runs examples/load_split.py.

usage: readers.py BUILD_DIR
"""
import atexit
import json
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

# Hugging Face datasets must not reach the network or write into the home folder.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
_cache = tempfile.mkdtemp(prefix="langshape-hf-")
atexit.register(shutil.rmtree, _cache, ignore_errors=True)
os.environ["HF_DATASETS_CACHE"] = _cache
os.environ["HF_HOME"] = _cache

import duckdb  # noqa: E402
import mlcroissant  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import polars as pl  # noqa: E402
import pyarrow.dataset as ds  # noqa: E402
from datasets import load_dataset  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "examples"))
import load_split  # noqa: E402

# Tables Hugging Face datasets converts (it copies into its Arrow cache: skip the big clouds).
HF_TABLES = ["objects", "grasp_parts", "grasp_labels", "language", "splits"]


def main() -> int:
    root = Path(sys.argv[1]).resolve()
    meta = json.loads((root / "dataset.json").read_text())
    tables = meta["tables"]
    assert "splits" in tables, "no splits table"
    for name, t in sorted(tables.items()):
        expected = t["rows"]
        glob = str(root / name / "*.parquet")
        counts = {
            "pyarrow": ds.dataset(root / name, format="parquet").count_rows(),
            "pandas": len(pd.read_parquet(root / name, columns=["object_id"])),
            "duckdb": duckdb.sql(f"SELECT count(*) FROM read_parquet('{glob}')").fetchall()[0][0],
            "polars": pl.scan_parquet(glob).select(pl.len()).collect().item(),
        }
        if name in HF_TABLES:
            counts["datasets"] = len(load_dataset("parquet", data_files={"train": glob},
                                                  split="train"))
        bad = {k: v for k, v in counts.items() if v != expected}
        assert not bad, f"{name}: dataset.json says {expected} rows, readers saw {bad}"
        print(f"{name:<13} {expected:>6} rows: {', '.join(sorted(counts))} agree")

    # The Hub's view of the folder: one config per table, from the card's front matter, and
    # row groups small enough for its dataset viewer (it refuses ones of hundreds of MB).
    card = (root / "README.md").read_text()
    assert card.startswith("---\n"), "the card has no Hugging Face front matter"
    configs = re.findall(r"^- config_name: (\S+)$", card.split("\n---\n", 1)[0], flags=re.M)
    assert sorted(configs) == sorted(tables), (configs, sorted(tables))
    for name in configs:
        rows = len(load_dataset(str(root), name, split="train"))
        assert rows == tables[name]["rows"], (name, rows, tables[name]["rows"])
        biggest = max(pq.ParquetFile(root / s["path"]).metadata.row_group(i).total_byte_size
                      for s in tables[name]["shards"]
                      for i in range(pq.ParquetFile(root / s["path"]).metadata.num_row_groups))
        assert biggest < 64 << 20, f"{name}: a row group of {biggest} bytes uncompressed"
    print(f"hub: load_dataset(DIR, config) loads all {len(configs)} tables")

    # MLCommons Croissant: croissant.json validates (constructing the Dataset checks it) and
    # its record sets read the same rows, nested fields included.
    croissant = mlcroissant.Dataset(jsonld=str(root / "croissant.json"))
    for name in ["splits", "objects"]:
        records = list(croissant.records(name))
        assert len(records) == tables[name]["rows"], (name, len(records))
    parts = records[0]["objects/parts"]
    assert parts and "objects/parts/part_name" in parts[0], parts
    print("croissant: validated; splits and objects read through mlcroissant")

    # Cross-reader agreement on values, not only counts: success ratio per category.
    duck = dict(duckdb.sql(f"""
        SELECT o.category, avg(g.success::INT)
        FROM read_parquet('{root}/grasp_labels/*.parquet') g
        JOIN read_parquet('{root}/objects/*.parquet') o USING (object_id)
        GROUP BY 1""").fetchall())
    polar = (pl.scan_parquet(f"{root}/grasp_labels/*.parquet")
             .join(pl.scan_parquet(f"{root}/objects/*.parquet").select("object_id", "category"),
                   on="object_id")
             .group_by("category").agg(pl.col("success").cast(pl.Float64).mean()).collect())
    for cat, ratio in polar.iter_rows():
        assert abs(duck[cat] - ratio) < 1e-12, (cat, duck[cat], ratio)

    # Every split key is an (object, part) of `objects` (pandas).
    objects = pd.read_parquet(root / "objects", columns=["object_id", "parts"])
    parts = {(o, p["part_label"]) for o, ps in zip(objects.object_id, objects.parts) for p in ps}
    splits = pd.read_parquet(root / "splits")
    keys = set(zip(splits.object_id, splits.part_label))
    assert keys == parts, (len(keys), len(parts))

    # The card's snippets run as printed, from inside the dataset folder.
    snippets = re.findall(r"```python\n(.*?)```", card, flags=re.S)
    assert len(snippets) >= 5, len(snippets)
    here = os.getcwd()
    os.chdir(root)
    try:
        for code in snippets:
            exec(compile(code, "README.md snippet", "exec"), {})
    finally:
        os.chdir(here)

    # The example: masks are exactly the points labelled with the instructed part.
    data = load_split.SplitDataset(root, "part_wise", "train", "full_data", "partial")
    assert len(data) > 0
    sample = data[0]
    assert sample["cloud"].shape == (4096, 3) and sample["cloud"].dtype == np.float32
    assert sample["mask"].shape == (4096,) and sample["mask"].dtype == bool
    assert sample["mask"].any(), "the instructed part is not visible in any point"
    labels = (pl.scan_parquet(f"{root}/clouds/*.parquet")
              .filter((pl.col("object_id") == sample["object_id"]) & (pl.col("kind") == "partial"))
              .sort("observation").select("labels").collect().item(0, 0))
    assert int(sample["mask"].sum()) == sum(1 for l in labels if l == sample["part_label"])
    train_sentences = sum(1 for _ in data.sentences)
    expected_sentences = duckdb.sql(f"""
        SELECT count(*) FROM read_parquet('{root}/language/*.parquet') l
        JOIN read_parquet('{root}/splits/*.parquet') s USING (object_id, part_label)
        WHERE s.part_wise = 'train' AND l.mode = 'full_data'""").fetchall()[0][0]
    assert train_sentences == expected_sentences, (train_sentences, expected_sentences)
    assert load_split.main([str(root)]) == 0
    print(f"readers: ok ({len(tables)} tables, {len(snippets)} card snippets, "
          f"{len(data)} part-wise train samples)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
