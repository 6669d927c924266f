"""The gallery examples (examples/, run by the docs build) reach their stated results."""

from __future__ import annotations

import runpy
import warnings
from pathlib import Path

import pytest

from sklearn_gsgw.descriptors.gsgw import MixedResolutionWarning

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.slow
def test_classify_bone_type_reaches_95_percent_grouped_accuracy(capsys):
    example = runpy.run_path(str(EXAMPLES / "plot_classify_bone_type.py"), run_name="example")
    with warnings.catch_warnings():
        # The seed GSGW warns that mean vertex areas differ between bone types: that is
        # intended here (size is part of what tells the bones apart).
        warnings.simplefilter("ignore", MixedResolutionWarning)
        accuracies = example["main"](n_female=4, n_male=4, n_splits=4)
    assert set(accuracies) == {"GSGW (seed weighting)", "GSGW (normalized weighting)", "GPS"}
    assert accuracies["GSGW (seed weighting)"] >= 0.95
    assert accuracies["GSGW (normalized weighting)"] >= 0.95
    assert 0.5 < accuracies["GPS"] <= 1.0
    printed = capsys.readouterr().out
    assert "GSGW (seed weighting)" in printed and "144 meshes, 8 subjects" in printed

