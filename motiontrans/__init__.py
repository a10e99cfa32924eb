"""motiontrans: human VR demonstrations -> robot manipulation policies (MotionTrans).

Domain code lives in this package; the pipeline stages that compose it live in the top-level
``stages`` package and the Prefect flows in ``flows``. The version is
:data:`motiontrans.version.__version__` (not here: every stage imports this file, see there).
"""
