"""The ``motiontrans`` command line: thin wrappers over the stage functions.

Each stage module registers its own command(s) through ``register(app)`` so that stages stay
self-contained; this module only assembles them.
"""

from __future__ import annotations

import importlib
import os

import typer

# Rendering is CPU-only on the project's machines; must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

# Modules under ``stages`` that contribute commands, in --help order.
STAGE_MODULES: tuple[str, ...] = (
    "stages.validate",
)

app = typer.Typer(
    name="motiontrans",
    help="MotionTrans pipeline: human VR + robot recordings -> shards -> cotrained policies.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _register_all() -> None:
    for module_name in STAGE_MODULES:
        importlib.import_module(module_name).register(app)


_register_all()


def main() -> None:
    app()


if __name__ == "__main__":
    main()
