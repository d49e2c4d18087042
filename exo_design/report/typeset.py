"""Tables as a reader sees them: Markdown in a notebook, a fitted LaTeX table in the PDF.

The review functions write GitHub-flavoured Markdown tables (and the numbers in them through
:func:`exo_design.fmt.fmt`). :func:`display_markdown` shows such Markdown in a notebook with a
second representation for the PDF: every table becomes a ``longtable`` whose columns fit their
content (numbers right-aligned at their natural width, never wrapped) and, when the natural
widths do not fit the line, an ``xltabular`` whose text columns share what is left in proportion
to their content and wrap at spaces. nbconvert prefers ``text/latex`` when it renders the PDF, so
the report gets the fitted tables and the notebook keeps its Markdown.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["MarkdownTable", "parse_blocks", "latex_table", "latex_inline", "display_markdown", "is_number",
           "table_numbers"]

#: Characters of the line at the table's font size (A4, 1 in margins, DejaVu Serif): \small, \footnotesize.
LINE_CHARS = {"small": 78, "footnotesize": 88}
#: A column of at most this many characters is never wrapped.
SHORT = 14

_NUMBER = re.compile(r"^[-+−]?(\d+(\.\d*)?|\.\d+)(e[-+]?\d+)?( ?%)?$|^[-+]?∞$|^NaN$")


def is_number(text: str) -> bool:
    """Whether a cell is one number (as :func:`exo_design.fmt.fmt` writes it, a percentage included)."""
    return bool(_NUMBER.match(text.strip()))


@dataclass(frozen=True)
class MarkdownTable:
    """A table read from Markdown: header cells and rows of cells (Markdown inline text)."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


def _split_row(line: str) -> list[str]:
    s = line.strip()
    s = s[1:] if s.startswith("|") else s
    s = s[:-1] if s.endswith("|") and not s.endswith("\\|") else s
    cells, cur, i, math = [], [], 0, False
    while i < len(s):
        if s[i] == "\\" and i + 1 < len(s):
            cur.append(s[i:i + 2])
            i += 2
            continue
        if s[i] == "$":
            math = not math
        if s[i] == "|" and not math:
            cells.append("".join(cur).strip())
            cur = []
        else:
            cur.append(s[i])
        i += 1
    cells.append("".join(cur).strip())
    return cells


_SEPARATOR = re.compile(r"^\s*\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")


def parse_blocks(markdown: str) -> list[str | MarkdownTable]:
    """Split Markdown into its tables and the text between them (in order)."""
    lines = markdown.splitlines()
    out: list[str | MarkdownTable] = []
    text: list[str] = []
    i = 0
    while i < len(lines):
        if lines[i].lstrip().startswith("|") and i + 1 < len(lines) and _SEPARATOR.match(lines[i + 1]):
            if any(t.strip() for t in text):
                out.append("\n".join(text).strip("\n"))
            text = []
            header = _split_row(lines[i])
            i += 2
            rows = []
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                cells = _split_row(lines[i])
                cells = (cells + [""] * len(header))[: len(header)]
                rows.append(tuple(cells))
                i += 1
            out.append(MarkdownTable(tuple(header), tuple(rows)))
        else:
            text.append(lines[i])
            i += 1
    if any(t.strip() for t in text):
        out.append("\n".join(text).strip("\n"))
    return out


_LATEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                  "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}  # fmt: skip
_INLINE = re.compile(r"(\$[^$]+\$|`[^`]+`|(?<!\\)\*\*[^*]+\*\*|\[[^\]]+\]\(#[^)]+\))")


_BREAK_AFTER = set("*+(,/=^_")


def _escape(text: str) -> str:
    """Text for LaTeX; a long word (an expression) may break after its operators."""
    out = []
    for word in re.split(r"(\s+)", text):
        word = re.sub(r"\\(.)", r"\1", word)  # Markdown's escapes (\*, \|, \_) are the characters themselves
        esc = [_LATEX_SPECIAL.get(ch, ch) for ch in word]
        if len(word) > SHORT:
            esc = [e + (r"\allowbreak{}" if ch in _BREAK_AFTER else "") for e, ch in zip(esc, word, strict=True)]
        out.append("".join(esc))
    return "".join(out)


def latex_inline(cell: str) -> str:
    """One Markdown cell as LaTeX: math kept, code in typewriter, bold, links to sections, escapes."""
    out = []
    for part in _INLINE.split(cell):
        if not part:
            continue
        if part.startswith("$") and part.endswith("$") and len(part) > 1:
            out.append(part)
        elif part.startswith("`"):
            out.append(r"\texttt{" + _escape(part[1:-1]) + "}")
        elif part.startswith("**"):
            out.append(r"\textbf{" + latex_inline(part[2:-2]) + "}")
        elif part.startswith("[") and "](#" in part:
            label, target = part[1:].split("](#", 1)
            out.append(r"\hyperref[" + target[:-1] + "]{" + latex_inline(label) + "}")
        else:
            out.append(_escape(part))
    return "".join(out)


def _plain(cell: str) -> str:
    """The text a cell shows (what its width depends on)."""
    s = re.sub(r"\[([^\]]+)\]\(#[^)]+\)", r"\1", cell)
    s = re.sub(r"\$([^$]+)\$", lambda m: re.sub(r"\\[a-zA-Z]+|[{}^_]", "", m.group(1)) + "x", s)
    return s.replace("**", "").replace("`", "").replace("\\", "")


def latex_table(table: MarkdownTable) -> str:
    """The table as LaTeX: a ``longtable`` that fits, or an ``xltabular`` whose text columns wrap."""
    k = len(table.header)
    body = [[_plain(c) for c in row] for row in table.rows]
    natural = [max([len(table.header[j])] + [len(r[j]) for r in body]) for j in range(k)]
    numeric = [all(is_number(r[j]) or not r[j].strip() or r[j].strip() in ("–", "-") for r in body) and
               any(r[j].strip() for r in body) for j in range(k)]  # fmt: skip
    # A header may wrap at its spaces; its longest word is what it needs.
    cell_natural = [max([max((len(w) for w in table.header[j].split()), default=0)] + [len(r[j]) for r in body])
                    for j in range(k)]  # fmt: skip
    size = "small"
    total = sum(cell_natural) + 2 * k
    if total > LINE_CHARS["small"]:
        size = "footnotesize"
    head = " & ".join(r"\textbf{" + latex_inline(h) + "}" for h in table.header)
    rows = [" & ".join(latex_inline(c) for c in row) for row in table.rows]
    if total <= LINE_CHARS[size]:
        spec = "".join("r" if numeric[j] else "l" for j in range(k))
        if sum(natural) + 2 * k > LINE_CHARS[size]:  # the headers wrap: give them the cells' widths
            head = " & ".join(_header_box(h, cell_natural[j], numeric[j]) for j, h in enumerate(table.header))
        env, spec_arg = "longtable", "{" + spec + "}"
    else:
        fixed = [numeric[j] or cell_natural[j] <= SHORT for j in range(k)]
        flex = [j for j in range(k) if not fixed[j]]
        # A column's share: its typical cell, stretched towards its longest one, never below its longest word.
        mean_len = [sum(len(r[j]) for r in body) / max(1, len(body)) for j in range(k)]
        word = [max([len(w) for r in body for w in r[j].split()] + [len(w) for w in table.header[j].split()])
                for j in range(k)]  # fmt: skip
        weights = [max(word[j], mean_len[j] + 0.35 * (cell_natural[j] - mean_len[j])) for j in flex]
        mean = sum(weights) / len(weights)
        cols = []
        for j in range(k):
            if fixed[j]:
                cols.append("r" if numeric[j] else "l")
            else:
                w = weights[flex.index(j)] / mean
                cols.append(r">{\raggedright\arraybackslash\hsize=" + f"{w:.3f}" + r"\hsize}X")
        head = " & ".join((_header_box(h, cell_natural[j], numeric[j]) if fixed[j] else r"\textbf{" + latex_inline(h)
                           + "}") for j, h in enumerate(table.header))  # fmt: skip
        env, spec_arg = "xltabular", r"{\linewidth}{" + "".join(cols) + "}"
    lines = ["\\begingroup\\" + size, r"\setlength{\tabcolsep}{4pt}", rf"\begin{{{env}}}{spec_arg}", r"\toprule",
             head + r" \\", r"\midrule", r"\endhead"]  # fmt: skip
    lines += [r + r" \\" for r in rows]
    lines += [r"\bottomrule", rf"\end{{{env}}}", r"\endgroup"]
    return "\n".join(lines) + "\n"


def _header_box(header: str, width: int, right: bool) -> str:
    """A header that wraps at its spaces within ``width`` characters (its column's cells)."""
    text = r"\textbf{" + latex_inline(header) + "}"
    if len(_plain(header)) <= width:
        return text
    align = r"\raggedleft" if right else r"\raggedright"
    longest = max(len(w) for w in _plain(header).split())
    em = max(width, longest) * 0.62  # a bold DejaVu character is about 0.62 em
    return r"\parbox[b]{" + f"{em:.2f}" + "em}{" + align + r"\hyphenpenalty=10000 " + text + "}"


def display_markdown(markdown: str) -> None:
    """Show Markdown in the notebook; its tables also carry their LaTeX (what the PDF uses)."""
    from IPython.display import display

    for block in parse_blocks(markdown):
        if isinstance(block, MarkdownTable):
            md = "| " + " | ".join(block.header) + " |\n|" + "---|" * len(block.header) + "\n"
            md += "\n".join("| " + " | ".join(r) + " |" for r in block.rows) + "\n"
            display({"text/markdown": md, "text/latex": latex_table(block), "text/plain": md}, raw=True)
        else:
            display({"text/markdown": block, "text/plain": block}, raw=True)


def table_numbers(markdown: str) -> list[str]:
    """Every cell of the tables of ``markdown`` that is a single number (as the reader sees it)."""
    out: list[str] = []
    for block in parse_blocks(markdown):
        if isinstance(block, MarkdownTable):
            out += [_plain(c).strip() for r in block.rows for c in r if is_number(_plain(c))]
    return out
