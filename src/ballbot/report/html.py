"""A report as a list of blocks, written as one self-contained HTML page and as Markdown.

Blocks are plain data (:class:`Heading`, :class:`Paragraph`, :class:`Table`,
:class:`Figures`, :class:`MarkdownText`); :func:`to_html` and :func:`to_markdown` render the same
list, so the two copies always say the same. The HTML page has its style sheet inline and every
figure as a base64 PNG ``data:`` URI: it loads nothing from anywhere. The Markdown copy links the
figures' PNG files by relative path.

Markdown (the inline Markdown of the blocks, and ``docs/validation.md`` embedded with
:class:`MarkdownText`) is rendered by markdown-it-py: CommonMark (paragraphs, headings, ordered
and unordered lists, fenced and indented code, emphasis, links, ...) plus GitHub's pipe tables,
with raw HTML in the text escaped rather than passed through.
"""

from __future__ import annotations

import base64
import functools
import html
from collections.abc import Sequence
from dataclasses import dataclass, field

from markdown_it import MarkdownIt
from markdown_it.token import Token


# --------------------------------------------------------------------------- blocks
@dataclass(frozen=True)
class Heading:
    """A heading; ``level`` 1 (title) to 6; ``anchor`` an optional id."""

    text: str
    level: int = 2
    anchor: str = ""


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of inline Markdown (``code``, **bold**, *italic*); ``css`` an HTML class."""

    text: str
    css: str = ""


@dataclass(frozen=True)
class Table:
    """A table; cells are inline Markdown. ``verdict_column``: index of a column to colour."""

    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    verdict_column: int | None = None


@dataclass(frozen=True)
class Figure:
    """One PNG figure: its bytes, a caption and its file path relative to the report."""

    png: bytes
    caption: str
    path: str


@dataclass(frozen=True)
class Figures:
    """Figures laid out side by side (two per row in HTML)."""

    items: tuple[Figure, ...] = field(default_factory=tuple)


@dataclass(frozen=True)
class MarkdownText:
    """Markdown embedded as is; headings shifted down by ``shift`` levels."""

    text: str
    shift: int = 0


Block = Heading | Paragraph | Table | Figures | MarkdownText


# --------------------------------------------------------------------------- markdown
@functools.cache
def _parser() -> MarkdownIt:
    """CommonMark with pipe tables; raw HTML in the Markdown is shown as text, not markup."""
    return MarkdownIt("commonmark", {"html": False}).enable("table")


def _render(tokens: list[Token], *, relative_links: bool, shift: int = 0) -> str:
    """HTML of parsed tokens: headings shifted down by ``shift`` levels (capped at 6), and,
    with ``relative_links=False``, links to anything but ``http(s)`` addresses as their text."""
    for tok in tokens:
        if shift and tok.type in ("heading_open", "heading_close"):
            tok.tag = f"h{min(6, int(tok.tag[1:]) + shift)}"
        if not relative_links and tok.children:
            tok.children = _drop_relative_links(tok.children)
    md = _parser()
    return md.renderer.render(tokens, md.options, {})


def _drop_relative_links(children: list[Token]) -> list[Token]:
    """Inline tokens without the link markup of relative links (their text stays)."""
    out: list[Token] = []
    dropped: list[bool] = []  # per open link: was it dropped (links do not nest, images may)
    for tok in children:
        if tok.type == "link_open":
            href = str(tok.attrGet("href") or "")
            dropped.append(not href.startswith(("http://", "https://")))
            if dropped[-1]:
                continue
        elif tok.type == "link_close" and dropped and dropped.pop():
            continue
        out.append(tok)
    return out


def inline(text: str, *, relative_links: bool = True) -> str:
    """HTML of inline Markdown (code spans, emphasis, links; special characters escaped).

    With ``relative_links=False`` only links to ``http(s)`` addresses stay links and relative
    ones (e.g. other docs of the repository, which a report does not carry) become their text.
    """
    return _render(_parser().parseInline(text), relative_links=relative_links).strip()


def markdown_to_html(text: str, shift: int = 0) -> str:
    """HTML of a Markdown document (CommonMark and pipe tables, see the module docstring).

    Parameters
    ----------
    text : str
        Markdown.
    shift : int
        Added to every heading level (capped at 6).

    Relative links become their text (the report does not carry the files they point to).
    """
    return _render(_parser().parse(text), relative_links=False, shift=shift).strip()


def _table_html(header: Sequence[str], rows: Sequence[Sequence[str]],
                verdict_column: int | None = None, *, relative_links: bool = True) -> str:
    head = "".join(f"<th>{inline(h, relative_links=relative_links)}</th>" for h in header)
    body = []
    for row in rows:
        cells = []
        for j, cell in enumerate(row):
            css = ""
            if j == verdict_column:
                css = f' class="{verdict_class(cell)}"'
            cells.append(f"<td{css}>{inline(cell, relative_links=relative_links)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return ("<table><thead><tr>" + head + "</tr></thead><tbody>" + "".join(body)
            + "</tbody></table>")


def verdict_class(verdict: str) -> str:
    """CSS class of a verdict cell."""
    v = verdict.strip().lower()
    if v.startswith("not reproduced") or v.startswith("error") or v.startswith("failed"):
        return "bad"
    if v.startswith("reproduced"):
        return "good"
    return "neutral"


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _shift_headings(text: str, shift: int) -> str:
    """Markdown with its headings ``shift`` levels down, as ATX headings (``###``).

    The headings are found by the parser, so a ``#`` line inside fenced code stays as it is.
    """
    if shift == 0:
        return text
    lines: list[str | None] = list(text.splitlines())
    tokens = _parser().parse(text)
    for tok, content in zip(tokens, tokens[1:], strict=False):
        if tok.type == "heading_open" and tok.map is not None:
            level = min(6, int(tok.tag[1:]) + shift)
            first, end = tok.map
            # an underlined (setext) heading spans two lines: both become the one ATX line
            lines[first:end] = ["#" * level + " " + content.content] + [None] * (end - first - 1)
    return "\n".join(line for line in lines if line is not None)


# --------------------------------------------------------------------------- rendering
_STYLE = """
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; color: #1d232a;
  max-width: 1180px; margin: 0 auto; padding: 16px 24px 64px; }
h1 { font-size: 1.7em; border-bottom: 2px solid #d0d7de; padding-bottom: 6px; }
h2 { font-size: 1.4em; border-bottom: 1px solid #d0d7de; padding-bottom: 4px;
  margin-top: 2.2em; }
h3 { font-size: 1.18em; margin-top: 1.8em; }
h4, h5, h6 { font-size: 1.02em; }
code { font: 0.9em ui-monospace, Menlo, Consolas, monospace; background: #f3f4f6;
  padding: 1px 4px; border-radius: 3px; }
table { border-collapse: collapse; margin: 10px 0 18px; font-size: 0.9em; }
th, td { border: 1px solid #d0d7de; padding: 4px 8px; vertical-align: top; text-align: left; }
th { background: #f6f8fa; }
td.good { background: #e6f4ea; }
td.bad { background: #fdecea; }
td.neutral { background: #f6f8fa; }
.figs { display: flex; flex-wrap: wrap; gap: 14px; }
figure { margin: 0; flex: 1 1 460px; max-width: 560px; }
figure img { width: 100%; height: auto; border: 1px solid #e5e7eb; }
figcaption { font-size: 0.86em; color: #4b5563; }
p.note { background: #fff8e1; border-left: 4px solid #f0b400; padding: 6px 10px; }
p.error { background: #fdecea; border-left: 4px solid #d93025; padding: 6px 10px; }
p.meta { color: #4b5563; font-size: 0.92em; }
nav ul { columns: 2; }
"""


def to_html(blocks: Sequence[Block], title: str) -> str:
    """The self-contained HTML page of a list of blocks."""
    parts = []
    for b in blocks:
        if isinstance(b, Heading):
            level = min(max(b.level, 1), 6)
            anchor = f' id="{html.escape(b.anchor)}"' if b.anchor else ""
            parts.append(f"<h{level}{anchor}>{inline(b.text)}</h{level}>")
        elif isinstance(b, Paragraph):
            css = f' class="{html.escape(b.css)}"' if b.css else ""
            parts.append(f"<p{css}>{inline(b.text)}</p>")
        elif isinstance(b, Table):
            parts.append(_table_html(b.headers, b.rows, b.verdict_column))
        elif isinstance(b, Figures):
            figs = []
            for f in b.items:
                data = base64.b64encode(f.png).decode("ascii")
                figs.append(f'<figure><img alt="{html.escape(f.caption)}" '
                            f'src="data:image/png;base64,{data}">'
                            f"<figcaption>{inline(f.caption)}</figcaption></figure>")
            parts.append('<div class="figs">' + "".join(figs) + "</div>")
        elif isinstance(b, MarkdownText):
            parts.append(markdown_to_html(b.text, b.shift))
        else:  # pragma: no cover - the Block union is closed
            raise TypeError(f"unknown block {b!r}")
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
            + "\n".join(parts) + "\n</body>\n</html>\n")


def to_markdown(blocks: Sequence[Block]) -> str:
    """The Markdown copy of a list of blocks (figures linked by their relative paths)."""
    parts = []
    for b in blocks:
        if isinstance(b, Heading):
            parts.append("#" * min(max(b.level, 1), 6) + " " + b.text)
        elif isinstance(b, Paragraph):
            parts.append(("> " if b.css in ("note", "error") else "") + b.text)
        elif isinstance(b, Table):
            lines = ["| " + " | ".join(_md_cell(h) for h in b.headers) + " |",
                     "|" + "|".join("---" for _ in b.headers) + "|"]
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows]
            parts.append("\n".join(lines))
        elif isinstance(b, Figures):
            parts.append("\n\n".join(f"![{f.caption}]({f.path})\n\n*{f.caption}*"
                                     for f in b.items))
        elif isinstance(b, MarkdownText):
            parts.append(_shift_headings(b.text.strip(), b.shift))
        else:  # pragma: no cover
            raise TypeError(f"unknown block {b!r}")
    return "\n\n".join(parts) + "\n"
