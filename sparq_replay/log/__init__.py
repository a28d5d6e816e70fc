"""The Parquet log: schemas, atomic chunk writer and compaction, manifest, validated reader."""
