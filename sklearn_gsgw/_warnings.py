"""Warnings that name the user's line, however deep in the package (or in scikit-learn) they
are raised."""

from __future__ import annotations

import inspect
import os
import warnings

import joblib
import sklearn

#: This package, scikit-learn (``Pipeline``, ``TransformerMixin.fit_transform``, the searches
#: call the package's methods) and joblib (``Memory`` wraps the cached per-mesh function).
_SKIPPED_DIRS = tuple(os.path.dirname(path) + os.sep
                      for path in (__file__, sklearn.__file__, joblib.__file__))


def user_stacklevel() -> int:
    """The ``stacklevel`` for a :func:`warnings.warn` made by the caller of this function
    that names the first frame outside :data:`_SKIPPED_DIRS`."""
    frame = inspect.currentframe().f_back
    level = 1
    try:
        # up to the outermost frame when the whole stack is ours (the ``gsgw`` command)
        while frame.f_back is not None and frame.f_code.co_filename.startswith(_SKIPPED_DIRS):
            frame, level = frame.f_back, level + 1
    finally:
        del frame
    return level


def warn(message: str, category: type[Warning]) -> None:
    """:func:`warnings.warn` at the user's line (:func:`user_stacklevel`)."""
    warnings.warn(message, category, stacklevel=user_stacklevel())
