"""Named params sets beside the embedded default: ``learn`` (the CPU recipe that makes a policy
succeed, issue 24) and ``gpu`` (the same problem sized for one GPU).

A preset is a :class:`~motiontrans.findings.experiments.Preset`: a ``data`` part (synth: which
sessions exist; it must be in params.yaml before ``dvc repro synth`` and ``motiontrans index``,
since the session list is built outside DVC) and a ``run`` part (everything downstream, which a
DVC experiment may also set with ``-S``). ``motiontrans preset NAME --apply params.yaml`` writes
both into params.yaml, keeping its comments; ``make demo`` then builds it. ``--print`` shows the
preset as params lines and the equivalent ``dvc exp run`` line for the run part.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from motiontrans.errors import ConfigError
from motiontrans.findings.experiments import ROBOT_TASKS, Override, Preset, yaml_value
from motiontrans.registry import Registry

PRESETS: Registry[Preset] = Registry("preset")

# The model and recipe both presets share: keypoint encoder at full learning rate, clean-chunk
# prediction, rot6d normalised (the sampler's [-1, 1] clip then bounds orientation to the data's),
# the commanded anchor (evaluate's default).
_RECIPE: tuple[Override, ...] = (
    ("policy.encoder", "keypoint_cnn"),
    ("policy.cnn_channels", [32, 64, 64]),
    ("policy.keypoints", 32),
    ("policy.down_dims", [128, 256]),
    ("policy.prediction", "sample"),
    ("loader.normalize_rot6d", True),
    ("train.encoder_lr_scale", 1.0),
)

# Both presets' evaluation: the robot tasks, 10 held-out arrangements in the training scene, no
# clutter, at the recorded resolution, no rollout recordings.
_EVALUATION: tuple[Override, ...] = (
    ("evaluate.tasks", list(ROBOT_TASKS)),
    ("evaluate.arrangements", 10),
    ("evaluate.scene", "green_table"),
    ("evaluate.distractors", False),
    ("evaluate.width", 320),
    ("evaluate.height", 180),
    ("evaluate.record", False),
)

LEARN = Preset(
    name="learn",
    data=(
        ("synth.tasks", list(ROBOT_TASKS)),
        ("synth.episodes", 40),
        ("synth.scene", "green_table"),
        ("synth.distractor_share", 0.0),
        ("synth.width", 320),
        ("synth.height", 180),
    ),
    run=(
        *_RECIPE,
        # candidate B (docs/findings/learn.md): batch 64 on a 6,500-step cosine, SR 0.58 after 4,000
        # steps (50 CPU-min), against 0.35 for batch 32 on a 12,000-step schedule after 6,000 steps
        # (42 CPU-min)
        ("train.steps", 6500),
        ("train.batch_size", 64),
        ("train.warmup_steps", 500),
        ("train.checkpoint_every", 500),
        ("train.validate_every", 500),
        ("policy.inference_steps", 16),  # as measured (8 give the same held-out chunk error)
        *_EVALUATION,
    ),
    description=(
        "the six robot tasks x 40 scripted demos in one scene (green_table, no clutter) at 320x180; "
        "keypoint_cnn at 64x64, clean-chunk prediction, rot6d normalised, 6,500 steps of batch 64 "
        "on one CPU thread; 10 held-out arrangements a task in the training scene"
    ),
)
PRESETS.add(LEARN.name, LEARN)

GPU = Preset(
    name="gpu",
    data=LEARN.data,
    run=(
        *_RECIPE,
        ("policy.encoder", "dinov2_small"),  # transformers' Dinov2Model; pretrained_dir for weights
        ("policy.image_size", 224),
        ("policy.down_dims", [256, 512, 1024]),  # the paper's U-Net
        ("train.device", "auto"),
        ("train.threads", 0),
        ("train.num_workers", 8),
        ("train.batch_size", 256),
        ("train.steps", 20000),
        ("train.lr", 3e-4),
        ("train.encoder_lr_scale", 0.1),  # a pretrained encoder learns slowly (paper); 1.0 from scratch
        ("train.warmup_steps", 500),
        ("train.checkpoint_every", 1000),
        *_EVALUATION,
    ),
    description=(
        "the learn preset's data, DINOv2-S at 224x224 and the paper's U-Net, batch 256 on one GPU "
        "(train.device auto), 20,000 steps"
    ),
)
PRESETS.add(GPU.name, GPU)


def merged(overrides: Iterable[Override]) -> dict[str, Any]:
    """``section.key -> value``, a key set twice keeping its last value."""
    out: dict[str, Any] = {}
    for key, value in overrides:
        out.pop(key, None)
        out[key] = value
    return out


def preset_overrides(preset: Preset) -> dict[str, Any]:
    return merged((*preset.data, *preset.run))


def apply_preset(params: Mapping[str, Any], preset: Preset) -> list[str]:
    """Set every key of the preset in a parsed params document (in place); the changed keys.
    A section or key the document lacks is an error: a preset only changes known params."""
    changed = []
    for key, value in preset_overrides(preset).items():
        section, _, name = key.partition(".")
        block = params.get(section)
        if not isinstance(block, dict) or name not in block:
            raise ConfigError(f"preset {preset.name}: params has no {key}")
        if block[name] != value:
            changed.append(key)
        block[name] = _flow(value)
    return changed


def _flow(value: Any) -> Any:
    """Lists as flow sequences (``[a, b]``), as params.yaml writes them."""
    if isinstance(value, list):
        from ruamel.yaml.comments import CommentedSeq

        seq = CommentedSeq(value)
        seq.fa.set_flow_style()
        return seq
    return value


def apply_preset_file(path: Path, preset: Preset) -> list[str]:
    """:func:`apply_preset` on a params.yaml file, comments and order kept (ruamel round trip)."""
    import io

    from ruamel.yaml import YAML

    from motiontrans.io import write_bytes_atomic

    yaml = YAML()
    yaml.preserve_quotes = True
    yaml.width = 4096
    # null as params.yaml writes it (ruamel's default is an empty value)
    yaml.representer.add_representer(
        type(None), lambda rep, _: rep.represent_scalar("tag:yaml.org,2002:null", "null")
    )
    try:
        document = yaml.load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: params file not found") from None
    changed = apply_preset(document, preset)
    buffer = io.StringIO()
    yaml.dump(document, buffer)
    write_bytes_atomic(path, buffer.getvalue().encode())
    return changed


def preset_text(preset: Preset) -> str:
    """The preset as params lines, then the ``dvc exp run`` line of its run part."""
    lines = [f"# {preset.name}: {preset.description}", "# data (in params.yaml before synth + index):"]
    lines += [f"{key}: {yaml_value(value)}" for key, value in merged(preset.data).items()]
    lines.append("# run (params.yaml, or -S of a DVC experiment):")
    lines += [f"{key}: {yaml_value(value)}" for key, value in merged(preset.run).items()]
    sets = " ".join(f"-S '{key}={yaml_value(value)}'" for key, value in merged(preset.run).items())
    lines.append(f"# dvc exp run -n {preset.name} {sets}")
    return "\n".join(lines) + "\n"
