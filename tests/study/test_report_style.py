"""The figures embedded in report.html: lossy WebP when smaller, else the PNG itself."""

from __future__ import annotations

import base64
import io

import numpy as np
from matplotlib.figure import Figure
from PIL import Image

import sklearn_gsgw.study.report_style as report_style
from sklearn_gsgw.study.plotting import figure_to_png


def _shaded_png() -> bytes:
    figure = Figure(figsize=(4.0, 3.0))
    x, y = np.meshgrid(np.linspace(-1, 1, 200), np.linspace(-1, 1, 150))
    figure.add_subplot().imshow(np.sin(4 * x) * np.cos(3 * y), cmap="RdBu_r")
    return figure_to_png(figure, dpi=100)


def _decoded(uri: str) -> tuple[str, bytes]:
    head, data = uri.split(",", 1)
    return head, base64.b64decode(data)


def test_a_shaded_figure_is_embedded_as_a_smaller_webp_of_the_same_picture():
    png = _shaded_png()
    head, data = _decoded(report_style.embedded_image(png))
    assert head == "data:image/webp;base64" and len(data) < len(png)
    original = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    shown = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=float)
    assert shown.shape == original.shape
    assert np.abs(shown - original).mean() <= 3.0


def test_without_webp_support_the_png_is_embedded_unchanged(monkeypatch):
    png = _shaded_png()
    monkeypatch.setattr(report_style.features, "check", lambda name: False)
    assert _decoded(report_style.embedded_image(png)) == ("data:image/png;base64", png)


def test_a_png_smaller_than_its_webp_is_kept():
    figure = Figure(figsize=(4.0, 3.0))  # a fine black-and-white checkerboard: PNG's best case
    axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
    axes.axis("off")
    axes.imshow(np.indices((50, 50)).sum(axis=0) % 2, cmap="gray", interpolation="nearest",
                aspect="auto")
    png = figure_to_png(figure, dpi=100)
    assert _decoded(report_style.embedded_image(png)) == ("data:image/png;base64", png)


def test_the_figure_element_escapes_its_caption():
    image = report_style.embedded_image(_shaded_png())
    html = report_style.html_figure("codes", image, "M < F & more")
    assert html.startswith(f'<figure id="fig-codes"><img alt="codes" src="{image}">')
    assert html.endswith("<figcaption>M &lt; F &amp; more</figcaption></figure>")
