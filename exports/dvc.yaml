# Stages outside the default target: a plain `dvc repro` in the repository root runs only the
# root dvc.yaml. Run these with `cd exports && dvc repro` (or `dvc repro exports/dvc.yaml:export_lerobot`);
# DVC still sees the whole graph, so a stale data/dataset is rebuilt first. wdir: .. makes every
# path below relative to the repository root, like the root dvc.yaml's.
stages:
  # The shards as a LeRobotDataset v3.0 folder (never uploaded by the project; README: the
  # huggingface-cli upload line).
  export_lerobot:
    wdir: ..
    cmd: motiontrans export-lerobot --dataset data/dataset --out data/lerobot --params params.yaml
    deps:
      - data/dataset
      - motiontrans/lerobot/__init__.py
      - motiontrans/lerobot/export.py
      - motiontrans/lerobot/layout.py
      - motiontrans/dataset/__init__.py
      - motiontrans/dataset/chunking.py
      - motiontrans/dataset/images.py
      - motiontrans/dataset/imagestore.py
      - motiontrans/dataset/loader.py
      - motiontrans/dataset/normalize.py
      - motiontrans/dataset/poses.py
      - motiontrans/dataset/schema.py
      - motiontrans/dataset/stats.py
      - motiontrans/contract/__init__.py
      - motiontrans/contract/poses.py
      - motiontrans/contract/types.py
      - motiontrans/geometry.py
      - motiontrans/config.py
      - motiontrans/errors.py
      - motiontrans/io.py
      - motiontrans/registry.py
      - stages/export_lerobot.py
      - stages/common.py
    params:
      - export_lerobot
      - loader
    outs:
      - data/lerobot
