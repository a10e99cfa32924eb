"""motiontrans: human VR demonstrations -> robot manipulation policies (MotionTrans).

Domain code lives in this package; the pipeline stages that compose it live in the top-level
``stages`` package and the Prefect flows in ``flows``.
"""

__version__ = "0.1.0"
