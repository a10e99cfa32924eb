# The documentation site: `make docs` builds it strictly (mkdocs build --strict) into site/;
# `.venv/bin/mkdocs serve` previews it. CI (.ci/run) builds it after the tests.
site_name: motiontrans
site_description: Human VR demonstrations to robot manipulation policies (MotionTrans), as one reproducible DVC + Prefect pipeline.
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.details
validation:
  links:
    anchors: warn
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_submodules: true
            show_source: false
            members_order: source
            heading_level: 2
            show_labels: false
            filters: ["!^_"]
nav:
  - Home: index.md
  - Getting around:
      - The pipeline: pipeline.md
      - Commands: commands.md
      - Layout: layout.md
      - Reproducibility: reproducibility.md
  - Stages:
      - synth: stages/synth.md
      - calibrate: stages/calibrate.md
      - ingest: stages/ingest.md
      - retarget: stages/retarget.md
      - prepare: stages/prepare.md
      - shards: stages/shards.md
      - report: stages/report.md
      - dataset-view: stages/dataset-view.md
      - train: stages/train.md
      - finetune: stages/finetune.md
      - evaluate: stages/evaluate.md
      - export-lerobot: stages/export-lerobot.md
  - Formats:
      - Recording (MCAP v1): recording-format.md
      - Dataset and shards: dataset-format.md
      - Checkpoint (policy.json): formats/checkpoint.md
      - Wire protocol: formats/wire-protocol.md
      - Rollouts and metrics: formats/rollouts.md
  - Model:
      - The policy and training: policy.md
      - Experiments: experiments.md
      - Evaluation: evaluation.md
  - Deployment:
      - Serving and the robot loop: deployment.md
      - The robot PC: deploy-robot.md
      - Real devices: devices.md
  - Operations:
      - Orchestration: orchestration.md
      - Reliability: reliability.md
  - Results:
      - Findings: findings/index.md
      - Paper claims in simulation: findings/paper-sim.md
      - The learn preset: findings/learn.md
      - The paper-sim table: findings/paper-sim/results.md
      - Replay failure analysis: findings/replay/index.md
      - Benchmarks: benchmarks.md
      - What is not here yet: status.md
  - API reference:
      - reference/index.md
      - motiontrans.contract: reference/contract.md
      - motiontrans.deploy: reference/deploy.md
      - motiontrans.policy: reference/policy.md
      - motiontrans.train: reference/train.md
      - motiontrans.evaluate: reference/evaluate.md
      - motiontrans.dataset: reference/dataset.md
      - motiontrans.recording: reference/recording.md
      - motiontrans.calibration: reference/calibration.md
      - motiontrans.ingest: reference/ingest.md
      - motiontrans.retarget: reference/retarget.md
      - motiontrans.sim: reference/sim.md
      - motiontrans.robots: reference/robots.md
      - motiontrans.human: reference/human.md
      - motiontrans.lerobot: reference/lerobot.md
      - motiontrans.findings: reference/findings.md
      - Pipeline plumbing: reference/pipeline.md
      - Stages and flows: reference/stages.md
