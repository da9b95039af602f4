"""A self-contained HTML page from a markdown report: the figures embedded, nothing to fetch.

The markdown is rendered by Python-Markdown (``tables`` extension); every image whose source is
a file beside the report is read and put in the page as a ``data:`` URI, so ``report.html`` can
be mailed or archived alone. An image that cannot be read is a :class:`BagError` naming it.
"""

from __future__ import annotations

import base64
import html
import mimetypes
from pathlib import Path
from xml.etree.ElementTree import Element

import markdown
from markdown.extensions import Extension
from markdown.treeprocessors import Treeprocessor

from ck_contract.errors import BagError

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 72rem; margin: 2rem auto; padding: 0 1rem; line-height: 1.45; }
table { border-collapse: collapse; margin: 0.5rem 0 1rem; font-size: 0.9rem; }
th, td { border: 1px solid #bbb; padding: 0.2rem 0.5rem; text-align: left; vertical-align: top; }
th { background: #eee; }
img { max-width: 100%; display: block; margin: 0.5rem 0 1.5rem; }
code { background: #f3f3f3; padding: 0 0.2rem; }
"""


def data_uri(path: Path) -> str:
    """``data:<type>;base64,...`` of the file at ``path``."""
    kind = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
    try:
        payload = path.read_bytes()
    except OSError as exc:
        raise BagError(f"cannot embed figure {str(path)!r}: {exc}") from None
    return f"data:{kind};base64,{base64.b64encode(payload).decode('ascii')}"


class _EmbedImages(Treeprocessor):
    """Replace the ``src`` of every local ``<img>`` with the file's data URI."""

    def __init__(self, md: markdown.Markdown, base_dir: Path) -> None:
        super().__init__(md)
        self.base_dir = base_dir

    def run(self, root: Element) -> None:
        for img in root.iter("img"):
            src = img.get("src", "")
            if src and "://" not in src and not src.startswith("data:"):
                img.set("src", data_uri(self.base_dir / src))


class _Embed(Extension):
    def __init__(self, base_dir: Path) -> None:
        super().__init__()
        self.base_dir = base_dir

    def extendMarkdown(self, md: markdown.Markdown) -> None:
        md.treeprocessors.register(_EmbedImages(md, self.base_dir), "ckdrive_embed_images", 0)


def render_html(markdown_text: str, base_dir: Path, title: str) -> str:
    """The whole HTML page of ``markdown_text``; images relative to ``base_dir`` are embedded."""
    body = markdown.markdown(markdown_text, extensions=["tables", _Embed(Path(base_dir))])
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f"<title>{html.escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{body}\n</body>\n</html>\n")
