"""Policy evaluation: rollouts in the simulated world (and real-robot rubric sheets), scored by the
tasks' rubrics, summarised the same way for both (:mod:`motiontrans.evaluate.metrics`)."""
