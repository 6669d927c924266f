"""The look of ``report.html``: its style sheet and the page around the sections."""

from __future__ import annotations

import base64
import html
import io

from PIL import Image, features

__all__ = ["CSS", "EMBEDDED_QUALITY", "embedded_image", "html_document", "html_figure"]

#: WebP quality of the figures embedded in ``report.html`` (the ``figures/*.png`` files
#: are the lossless originals).
EMBEDDED_QUALITY = 90

CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; max-width: 70em;
       margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.45; }
table { border-collapse: collapse; margin: 1em 0 2em; font-size: 0.9em; }
caption { caption-side: top; text-align: left; font-style: italic; padding-bottom: 0.4em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
thead th { background: #eef; text-align: center; }
tbody th { text-align: left; font-weight: normal; }
td.significant { background: #d9f2d9; }
sup { font-size: 0.75em; color: #a33; }
ul.legend { margin: -1.5em 0 2em; padding-left: 1.2em; font-size: 0.85em; color: #444; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-style: italic; font-size: 0.9em; }
.notes li, .methods { font-size: 0.92em; }
"""


def html_document(title: str, sections: list[str]) -> str:
    """A self-contained HTML page: ``title``, the inline :data:`CSS`, the ``sections``
    (HTML fragments) one per line."""
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>\n"
            + "\n".join(sections) + "\n</body></html>\n")


def embedded_image(png: bytes) -> str:
    """The ``data:`` URI of a figure for ``report.html``: lossy WebP at
    :data:`EMBEDDED_QUALITY` (the page stays small enough to send), or the PNG itself when
    Pillow cannot write WebP or the WebP would not be smaller."""
    data, mime = png, "image/png"
    if features.check("webp"):
        buffer = io.BytesIO()
        Image.open(io.BytesIO(png)).convert("RGB").save(buffer, format="WEBP",
                                                       quality=EMBEDDED_QUALITY)
        if buffer.tell() < len(png):
            data, mime = buffer.getvalue(), "image/webp"
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def html_figure(name: str, image: str, caption: str) -> str:
    """``<figure id="fig-{name}">``: the image (its ``data:`` URI, :func:`embedded_image`)
    and its caption."""
    return (f'<figure id="fig-{name}"><img alt="{html.escape(name)}" '
            f'src="{image}"><figcaption>{html.escape(caption)}'
            f"</figcaption></figure>")
