# The motiontrans DAG. The per-session stages (calibrate, ingest, retarget, prepare) live in the
# session buckets' pipelines, pipelines/sessions/<bucket>/dvc.yaml, generated with sessions.yaml by
# `motiontrans index` (motiontrans/pipelines.py): each runs one process over a bucket's sessions and
# writes one output per session. DVC collects every dvc.yaml, so `dvc repro` runs them before the
# aggregates here, and adding sessions adds a bucket without rerunning the others. Params: one
# section per stage in params.yaml, mapped one-to-one onto the stage's frozen config dataclass.
stages:
  # The embedded default: simulated sessions (human + calibration + robot), deterministic.
  synth:
    cmd: motiontrans synth --params params.yaml --out data/raw/sim
    deps:
      - motiontrans/sim
      - motiontrans/robots
      - motiontrans/human
      - motiontrans/recording
      - motiontrans/calibration
      - motiontrans/workspace.py
      - motiontrans/mjcf_xml.py
      - motiontrans/geometry.py
      - motiontrans/config.py
      - motiontrans/errors.py
      - motiontrans/io.py
      - motiontrans/registry.py
      - motiontrans/contract/__init__.py
      - motiontrans/contract/poses.py
      - motiontrans/contract/types.py
      - stages/synth.py
      - stages/common.py
    params:
      - synth
    outs:
      - data/raw/sim

  shards:
    cmd: motiontrans shards --prepared data/prepared --out data/dataset --params params.yaml
    deps:
      - data/prepared
      - motiontrans/dataset/__init__.py
      - motiontrans/dataset/shards.py
      - motiontrans/dataset/stats.py
      - motiontrans/dataset/chunking.py
      - motiontrans/dataset/imagestore.py
      - motiontrans/dataset/poses.py
      - motiontrans/dataset/prepare.py
      - motiontrans/dataset/timeline.py
      - motiontrans/dataset/images.py
      - motiontrans/dataset/schema.py
      - motiontrans/interim.py
      - motiontrans/geometry.py
      - motiontrans/buckets.py
      - motiontrans/config.py
      - motiontrans/errors.py
      - motiontrans/io.py
      - motiontrans/registry.py
      - motiontrans/contract/__init__.py
      - motiontrans/contract/poses.py
      - motiontrans/contract/types.py
      - stages/shards.py
      - stages/common.py
    params:
      - shards
      - chunking
    outs:
      - data/dataset:
          persist: true  # rewritten incrementally: new episodes' files only (motiontrans/dataset/shards.py)

  report:
    cmd: >-
      motiontrans report --ingest data/ingest --retarget data/retarget --calibration data/calibration
      --dataset data/dataset --truth data/raw --out data/report --params params.yaml
    deps:
      - data/raw
      - data/ingest
      - data/retarget
      - data/calibration
      - data/dataset
      - motiontrans/report.py
      - motiontrans/dataset/__init__.py
      - motiontrans/dataset/schema.py
      - motiontrans/retarget
      - motiontrans/robots
      - motiontrans/human
      - motiontrans/recording
      - motiontrans/workspace.py
      - motiontrans/mjcf_xml.py
      - motiontrans/interim.py
      - motiontrans/geometry.py
      - motiontrans/buckets.py
      - motiontrans/config.py
      - motiontrans/errors.py
      - motiontrans/io.py
      - motiontrans/registry.py
      - motiontrans/contract/__init__.py
      - motiontrans/contract/poses.py
      - motiontrans/contract/types.py
      - stages/report.py
      - stages/common.py
    params:
      - report
    outs:
      - data/report/report.md
      - data/report/sessions.csv
    metrics:
      - data/report/metrics.json:
          cache: true
    plots:
      - data/report/wrist_coverage.png:
          cache: true
      - data/report/episodes_per_task.png:
          cache: true
      - data/report/quality.png:
          cache: true

  # The shards as the loader sees them under the `loader` section: the data ablations' effect.
  dataset_view:
    cmd: motiontrans dataset-view --dataset data/dataset --out data/training_view --params params.yaml
    deps:
      - data/dataset
      - motiontrans/dataset/__init__.py
      - motiontrans/dataset/loader.py
      - motiontrans/dataset/chunking.py
      - motiontrans/dataset/poses.py
      - motiontrans/dataset/normalize.py
      - motiontrans/dataset/view.py
      - motiontrans/dataset/imagestore.py
      - motiontrans/dataset/images.py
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
      - stages/dataset_view.py
      - stages/common.py
    params:
      - loader
      - chunking
    outs:
      - data/training_view/actions.json
    metrics:
      - data/training_view/metrics.json:
          cache: true
    plots:
      - data/training_view/actions.png:
          cache: true

  # The multi-task Diffusion Policy on the shards (resumable from data/models/default.state).
  train:
    cmd: >-
      motiontrans train --dataset data/dataset --out data/models/default --state data/models/default.state
      --params params.yaml
    deps:
      - data/dataset
      - motiontrans/policy
      - motiontrans/train
      - motiontrans/dataset/__init__.py
      - motiontrans/dataset/loader.py
      - motiontrans/dataset/chunking.py
      - motiontrans/dataset/poses.py
      - motiontrans/dataset/normalize.py
      - motiontrans/dataset/prepare.py
      - motiontrans/dataset/timeline.py
      - motiontrans/dataset/imagestore.py
      - motiontrans/dataset/images.py
      - motiontrans/dataset/schema.py
      - motiontrans/dataset/stats.py
      - motiontrans/interim.py
      - motiontrans/geometry.py
      - motiontrans/config.py
      - motiontrans/errors.py
      - motiontrans/io.py
      - motiontrans/registry.py
      - motiontrans/version.py
      - motiontrans/contract/__init__.py
      - motiontrans/contract/actions.py
      - motiontrans/contract/poses.py
      - motiontrans/contract/types.py
      - stages/train.py
      - stages/common.py
    params:
      - train
      - policy
      - loader
      - chunking
      - prepare
    outs:
      - data/models/default/model.safetensors
      - data/models/default/ema.safetensors
      - data/models/default/policy.json
      - data/models/default/card.md
      - data/models/default/validation.png
    metrics:
      - data/models/default/metrics.json:
          cache: true
    plots:
      - data/models/default/plots/metrics:
          x: step
          cache: true
  finetune:
    cmd: >-
      motiontrans finetune --from data/models/default --dataset data/dataset --out data/models/finetuned
      --state data/models/finetuned.state --params params.yaml
    deps:
      - data/dataset
      - data/models/default/ema.safetensors
      - data/models/default/policy.json
      - motiontrans/policy
      - motiontrans/train
      - motiontrans/dataset/__init__.py
      - motiontrans/dataset/loader.py
      - motiontrans/dataset/chunking.py
      - motiontrans/dataset/poses.py
      - motiontrans/dataset/normalize.py
      - motiontrans/dataset/imagestore.py
      - motiontrans/dataset/images.py
      - motiontrans/dataset/schema.py
      - motiontrans/dataset/stats.py
      - motiontrans/contract/__init__.py
      - motiontrans/contract/actions.py
      - motiontrans/contract/poses.py
      - motiontrans/contract/types.py
      - motiontrans/geometry.py
      - motiontrans/config.py
      - motiontrans/errors.py
      - motiontrans/io.py
      - motiontrans/registry.py
      - motiontrans/version.py
      - stages/finetune.py
      - stages/common.py
    params:
      - finetune
    outs:
      - data/models/finetuned/model.safetensors
      - data/models/finetuned/ema.safetensors
      - data/models/finetuned/policy.json
      - data/models/finetuned/card.md
      - data/models/finetuned/validation.png
    metrics:
      - data/models/finetuned/metrics.json:
          cache: true
    plots:
      - data/models/finetuned/plots/metrics:
          x: step
          cache: true
  evaluate_scripted:
    cmd: >-
      motiontrans evaluate --policy scripted --out data/evaluate/scripted --params params.yaml
    deps:
      - motiontrans/sim
      - motiontrans/evaluate
      - motiontrans/policy
      - motiontrans/robots
      - motiontrans/human
      - motiontrans/calibration
      - motiontrans/recording
      - motiontrans/dataset/__init__.py
      - motiontrans/dataset/chunking.py
      - motiontrans/dataset/images.py
      - motiontrans/dataset/imagestore.py
      - motiontrans/dataset/loader.py
      - motiontrans/dataset/normalize.py
      - motiontrans/dataset/poses.py
      - motiontrans/dataset/schema.py
      - motiontrans/dataset/stats.py
      - motiontrans/buckets.py
      - motiontrans/config.py
      - motiontrans/errors.py
      - motiontrans/geometry.py
      - motiontrans/contract/__init__.py
      - motiontrans/contract/actions.py
      - motiontrans/contract/openpi.py
      - motiontrans/contract/poses.py
      - motiontrans/contract/protocol.py
      - motiontrans/contract/safety.py
      - motiontrans/contract/types.py
      - motiontrans/contract/wire.py
      - motiontrans/deploy/robot/__init__.py
      - motiontrans/deploy/robot/client.py
      - motiontrans/deploy/robot/executor.py
      - motiontrans/deploy/robot/loop.py
      - motiontrans/deploy/robot/robot.py
      - motiontrans/deploy/serve/__init__.py
      - motiontrans/deploy/serve/config.py
      - motiontrans/deploy/serve/local.py
      - motiontrans/deploy/serve/process.py
      - motiontrans/deploy/serve/server.py
      - motiontrans/deploy/serve/session.py
      - motiontrans/io.py
      - motiontrans/mjcf_xml.py
      - motiontrans/registry.py
      - motiontrans/workspace.py
      - motiontrans/deploy/__init__.py
      - motiontrans/version.py
      - commands/cli.py
      - commands/serve_policy.py
      - stages/evaluate.py
      - stages/common.py
    params:
      - evaluate
    outs:
      - data/evaluate/scripted/rollouts
      - data/evaluate/scripted/rollouts.parquet
      - data/evaluate/scripted/table.md
      - data/evaluate/scripted/contact_sheet.png
    metrics:
      - data/evaluate/scripted/metrics.json:
          cache: true
    plots:
      - data/evaluate/scripted/tasks.png:
          cache: true
  evaluate_replay:
    cmd: >-
      motiontrans evaluate --policy replay --prepared data/prepared --raw data/raw
      --calibration data/calibration --out data/evaluate/replay --params params.yaml
    deps:
      - data/prepared
      - data/raw
      - data/calibration
      - motiontrans/sim
      - motiontrans/evaluate
      - motiontrans/policy
      - motiontrans/robots
      - motiontrans/human
      - motiontrans/calibration
      - motiontrans/recording
      - motiontrans/dataset/__init__.py
      - motiontrans/dataset/chunking.py
      - motiontrans/dataset/images.py
      - motiontrans/dataset/imagestore.py
      - motiontrans/dataset/loader.py
      - motiontrans/dataset/normalize.py
      - motiontrans/dataset/poses.py
      - motiontrans/dataset/schema.py
      - motiontrans/dataset/stats.py
      - motiontrans/buckets.py
      - motiontrans/config.py
      - motiontrans/errors.py
      - motiontrans/geometry.py
      - motiontrans/contract/__init__.py
      - motiontrans/contract/actions.py
      - motiontrans/contract/openpi.py
      - motiontrans/contract/poses.py
      - motiontrans/contract/protocol.py
      - motiontrans/contract/safety.py
      - motiontrans/contract/types.py
      - motiontrans/contract/wire.py
      - motiontrans/deploy/robot/__init__.py
      - motiontrans/deploy/robot/client.py
      - motiontrans/deploy/robot/executor.py
      - motiontrans/deploy/robot/loop.py
      - motiontrans/deploy/robot/robot.py
      - motiontrans/deploy/serve/__init__.py
      - motiontrans/deploy/serve/config.py
      - motiontrans/deploy/serve/local.py
      - motiontrans/deploy/serve/process.py
      - motiontrans/deploy/serve/server.py
      - motiontrans/deploy/serve/session.py
      - motiontrans/io.py
      - motiontrans/mjcf_xml.py
      - motiontrans/registry.py
      - motiontrans/workspace.py
      - motiontrans/deploy/__init__.py
      - motiontrans/version.py
      - commands/cli.py
      - commands/serve_policy.py
      - stages/evaluate.py
      - stages/common.py
    params:
      - evaluate
    outs:
      - data/evaluate/replay/rollouts
      - data/evaluate/replay/rollouts.parquet
      - data/evaluate/replay/table.md
      - data/evaluate/replay/contact_sheet.png
    metrics:
      - data/evaluate/replay/metrics.json:
          cache: true
    plots:
      - data/evaluate/replay/tasks.png:
          cache: true
  # The oracle: each robot episode's own action chunks (the dataset's labels) through the policy path.
  evaluate_labels:
    cmd: >-
      motiontrans evaluate --policy labels --dataset data/dataset --raw data/raw
      --out data/evaluate/labels --params params.yaml
    deps:
      - data/dataset
      - data/raw
      - motiontrans/sim
      - motiontrans/evaluate
      - motiontrans/policy
      - motiontrans/robots
      - motiontrans/human
      - motiontrans/calibration
      - motiontrans/recording
      - motiontrans/dataset/__init__.py
      - motiontrans/dataset/chunking.py
      - motiontrans/dataset/images.py
      - motiontrans/dataset/imagestore.py
      - motiontrans/dataset/loader.py
      - motiontrans/dataset/normalize.py
      - motiontrans/dataset/poses.py
      - motiontrans/dataset/schema.py
      - motiontrans/dataset/stats.py
      - motiontrans/buckets.py
      - motiontrans/config.py
      - motiontrans/errors.py
      - motiontrans/geometry.py
      - motiontrans/contract/__init__.py
      - motiontrans/contract/actions.py
      - motiontrans/contract/openpi.py
      - motiontrans/contract/poses.py
      - motiontrans/contract/protocol.py
      - motiontrans/contract/safety.py
      - motiontrans/contract/types.py
      - motiontrans/contract/wire.py
      - motiontrans/deploy/robot/__init__.py
      - motiontrans/deploy/robot/client.py
      - motiontrans/deploy/robot/executor.py
      - motiontrans/deploy/robot/loop.py
      - motiontrans/deploy/robot/robot.py
      - motiontrans/deploy/serve/__init__.py
      - motiontrans/deploy/serve/config.py
      - motiontrans/deploy/serve/local.py
      - motiontrans/deploy/serve/process.py
      - motiontrans/deploy/serve/server.py
      - motiontrans/deploy/serve/session.py
      - motiontrans/io.py
      - motiontrans/mjcf_xml.py
      - motiontrans/registry.py
      - motiontrans/workspace.py
      - motiontrans/deploy/__init__.py
      - motiontrans/version.py
      - commands/cli.py
      - commands/serve_policy.py
      - stages/evaluate.py
      - stages/common.py
    params:
      - evaluate
    outs:
      - data/evaluate/labels/rollouts
      - data/evaluate/labels/rollouts.parquet
      - data/evaluate/labels/table.md
      - data/evaluate/labels/contact_sheet.png
    metrics:
      - data/evaluate/labels/metrics.json:
          cache: true
    plots:
      - data/evaluate/labels/tasks.png:
          cache: true
  evaluate:
    cmd: >-
      motiontrans evaluate --model data/models/default --replayable data/evaluate/replay/metrics.json
      --out data/evaluate/default --params params.yaml
    deps:
      - data/models/default/ema.safetensors
      - data/models/default/policy.json
      - data/evaluate/replay/metrics.json
      - motiontrans/sim
      - motiontrans/evaluate
      - motiontrans/policy
      - motiontrans/robots
      - motiontrans/human
      - motiontrans/calibration
      - motiontrans/recording
      - motiontrans/dataset/__init__.py
      - motiontrans/dataset/chunking.py
      - motiontrans/dataset/images.py
      - motiontrans/dataset/imagestore.py
      - motiontrans/dataset/loader.py
      - motiontrans/dataset/normalize.py
      - motiontrans/dataset/poses.py
      - motiontrans/dataset/schema.py
      - motiontrans/dataset/stats.py
      - motiontrans/buckets.py
      - motiontrans/config.py
      - motiontrans/errors.py
      - motiontrans/geometry.py
      - motiontrans/contract/__init__.py
      - motiontrans/contract/actions.py
      - motiontrans/contract/openpi.py
      - motiontrans/contract/poses.py
      - motiontrans/contract/protocol.py
      - motiontrans/contract/safety.py
      - motiontrans/contract/types.py
      - motiontrans/contract/wire.py
      - motiontrans/deploy/robot/__init__.py
      - motiontrans/deploy/robot/client.py
      - motiontrans/deploy/robot/executor.py
      - motiontrans/deploy/robot/loop.py
      - motiontrans/deploy/robot/robot.py
      - motiontrans/deploy/serve/__init__.py
      - motiontrans/deploy/serve/config.py
      - motiontrans/deploy/serve/local.py
      - motiontrans/deploy/serve/process.py
      - motiontrans/deploy/serve/server.py
      - motiontrans/deploy/serve/session.py
      - motiontrans/io.py
      - motiontrans/mjcf_xml.py
      - motiontrans/registry.py
      - motiontrans/workspace.py
      - motiontrans/deploy/__init__.py
      - motiontrans/version.py
      - commands/cli.py
      - commands/serve_policy.py
      - stages/evaluate.py
      - stages/common.py
    params:
      - evaluate
    outs:
      - data/evaluate/default/rollouts
      - data/evaluate/default/rollouts.parquet
      - data/evaluate/default/table.md
      - data/evaluate/default/contact_sheet.png
    metrics:
      - data/evaluate/default/metrics.json:
          cache: true
    plots:
      - data/evaluate/default/tasks.png:
          cache: true
