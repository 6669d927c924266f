"""The population study: per-bone group tests, the paper's tables and figures, the report.

- :func:`run_study` -- mesh table in, :class:`StudyResult` (DataFrames and arrays) out
  (:mod:`.runner`; spectra in :mod:`.spectra`, descriptors in :mod:`.features`, the
  per-bone-side tests in :mod:`.group_tests`, tables and corrections in :mod:`.tables`);
- :func:`write_report` -- Markdown, CSV, PNG figures and a self-contained HTML page;
- :func:`sensitivity_grid` -- MANOVA p over resolution x number of eigenvalues (GridSearchCV);
- the whitened, rank-capped PCA before each MANOVA is
  :class:`sklearn_gsgw.stats.RankCappedPCA`;
- :mod:`sklearn_gsgw.study.plotting` -- the figures, on plain matplotlib Figures.
"""

from .names import BONE_NAMES, DEFAULT_DESCRIPTORS, DESCRIPTORS, SIDE_NAMES
from .report import make_figures, methods_text, write_report
from .result import StudyResult
from .runner import run_study
from .sensitivity import sensitivity_grid

__all__ = [
    "BONE_NAMES",
    "DEFAULT_DESCRIPTORS",
    "DESCRIPTORS",
    "SIDE_NAMES",
    "StudyResult",
    "make_figures",
    "methods_text",
    "run_study",
    "sensitivity_grid",
    "write_report",
]
