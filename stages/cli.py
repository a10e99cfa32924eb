"""The ``motiontrans`` command line: thin wrappers over the stage functions.

Each stage module registers its own command(s) through ``register(app)`` so that stages stay
self-contained; this module only assembles them.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys

import typer

# Rendering is CPU-only on the project's machines; must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

# Stage modules are discovered: every module of the ``stages`` package with a ``register(app)``
# function contributes its command, named like the module (``serve_ingest`` -> ``serve-ingest``).
# Adding a stage never edits this file.
_NOT_STAGES = frozenset({"cli", "common"})


def stage_modules() -> list[str]:
    import stages

    names = (info.name for info in pkgutil.iter_modules(stages.__path__))
    return sorted(f"stages.{name}" for name in names if name not in _NOT_STAGES)


def _modules_for(argv: list[str]) -> list[str]:
    """Only the invoked stage's module when it is known (DVC runs one stage per process, and
    importing every stage would pay for torch and mujoco each time); all of them otherwise."""
    modules = stage_modules()
    if len(argv) > 1:
        wanted = f"stages.{argv[1].replace('-', '_')}"
        if wanted in modules:
            return [wanted]
    return modules


app = typer.Typer(
    name="motiontrans",
    help="MotionTrans pipeline: human VR + robot recordings -> shards -> cotrained policies.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """MotionTrans pipeline: human VR + robot recordings -> shards -> cotrained policies."""
    # An explicit root keeps the app a command group even when only the invoked stage's module
    # is registered (otherwise Typer would run that single command with the stage name as input).


def _register_all() -> None:
    for module_name in _modules_for(sys.argv):
        module = importlib.import_module(module_name)
        if hasattr(module, "register"):
            module.register(app)


_register_all()


def main() -> None:
    app()


if __name__ == "__main__":
    main()
