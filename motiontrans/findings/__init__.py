"""The paper's findings as DVC experiments (issue 18): the experiment set declared once as data
(:mod:`~motiontrans.findings.experiments`), the statistics over training seeds
(:mod:`~motiontrans.findings.stats`) and the results table built from the experiments' own
metrics files (:mod:`~motiontrans.findings.results`). The commands are ``motiontrans
findings-queue`` and ``motiontrans findings-table``."""
