# Stages outside the default target, for experiments (the paper-sim findings set,
# motiontrans/findings): a plain `dvc repro` in the repository root does not run them. Run one with
# `dvc repro experiments/dvc.yaml:evaluate_finetuned`; DVC still sees the whole graph, so a stale
# finetuned policy is rebuilt first. wdir: .. makes every path relative to the repository root.
stages:
  # The few-shot finetuned policy (stage finetune) in simulation, like `evaluate` does the default.
  evaluate_finetuned:
    wdir: ..
    cmd: >-
      motiontrans evaluate --model data/models/finetuned --replayable data/evaluate/replay/metrics.json
      --out data/evaluate/finetuned --params params.yaml
    deps:
      - data/models/finetuned/ema.safetensors
      - data/models/finetuned/policy.json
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
      - data/evaluate/finetuned/rollouts
      - data/evaluate/finetuned/rollouts.parquet
      - data/evaluate/finetuned/table.md
      - data/evaluate/finetuned/contact_sheet.png
    metrics:
      - data/evaluate/finetuned/metrics.json:
          cache: true
    plots:
      - data/evaluate/finetuned/tasks.png:
          cache: true
  # Generalisation, beside the default evaluation (the training scene distribution, no clutter): the
  # default policy in one fixed scene for every arrangement, with the scene's clutter props. Run it
  # on data synthesised without that scene (synth.scene: another one) for an unseen background; the
  # demo's synth.scene: mixed has seen every scene.
  evaluate_generalization:
    wdir: ..
    cmd: >-
      motiontrans evaluate --model data/models/default --replayable data/evaluate/replay/metrics.json
      --scene green_table --distractors --out data/evaluate/generalization --params params.yaml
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
      - data/evaluate/generalization/rollouts
      - data/evaluate/generalization/rollouts.parquet
      - data/evaluate/generalization/table.md
      - data/evaluate/generalization/contact_sheet.png
    metrics:
      - data/evaluate/generalization/metrics.json:
          cache: true
    plots:
      - data/evaluate/generalization/tasks.png:
          cache: true
