"""A small document model rendered to Markdown and to self-contained HTML.

Figures are written as PNG files beside the report (for the Markdown) and embedded as base64
data URIs in the HTML, so ``report.html`` reads offline on its own.
"""

from __future__ import annotations

import base64
import html
import io as _io
from dataclasses import dataclass, field
from pathlib import Path

from verification import io

__all__ = ["Report", "check_lines", "fmt"]

#: a checked claim's verdict by its ``held`` (None: the run cannot test it); the one wording
#: of every report
VERDICTS = {True: "held", False: "did not hold", None: "not tested"}


def verdict(held: bool | None) -> str:
    """The verdict of a checked claim: ``"held"``, ``"did not hold"`` or ``"not tested"``."""
    return VERDICTS[None if held is None else bool(held)]


def fmt(value, spec: str = ".4g") -> str:
    """Cell text: numbers formatted, None as a dash, lists joined."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return format(value, spec) if isinstance(value, float) else str(value)
    if isinstance(value, (list, tuple)):
        return ", ".join(fmt(v, spec) for v in value)
    return str(value)


def number(value, spec: str = ".3g") -> str:
    """A number of a sentence: formatted with ``spec``, ``"n/a"`` for None."""
    return "n/a" if value is None else format(value, spec)


def check_lines(checks: list[dict]) -> list[str]:
    """Markdown bullets of checked claims ``{"claim", "held", "detail"}``."""
    return [f"- {c['claim']}: **{verdict(c['held'])}** ({c['detail']})." for c in checks]


@dataclass
class Report:
    """A document of ordered blocks rendered to Markdown and HTML.

    Blocks are ``("h", level, text)``, ``("p", text)``, ``("table", headers, rows of cell
    text)`` and ``("fig", name, png bytes, caption)``.

    >>> r = Report("Demo")
    >>> r.text("area `2 T^3 / 3`")
    >>> r.table([{"T [s]": 1.0, "area": 0.6667}])
    >>> print(r.markdown())
    # Demo
    <BLANKLINE>
    area `2 T^3 / 3`
    <BLANKLINE>
    | T [s] | area |
    |---|---|
    | 1 | 0.6667 |
    <BLANKLINE>
    """

    title: str
    blocks: list = field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> None:
        """Add a heading of ``level`` (2 = section)."""
        self.blocks.append(("h", level, text))

    def text(self, text: str) -> None:
        """Add a paragraph (backticks mark code)."""
        self.blocks.append(("p", text))

    def table(self, rows: list[dict], columns: list[tuple[str, str]] | None = None,
              spec: str = ".4g") -> None:
        """Table of ``rows``; ``columns`` = [(key, header)] (default: all keys)."""
        cols = columns or [(k, k) for k in (rows[0] if rows else {})]
        body = [[fmt(r.get(k), spec) for k, _ in cols] for r in rows]
        self.blocks.append(("table", [h for _, h in cols], body))

    def figure(self, name: str, png: bytes, caption: str = "") -> None:
        """Add a PNG image (written as ``figures/NAME`` beside the Markdown)."""
        self.blocks.append(("fig", name, png, caption))

    def add_figure(self, name: str, fig, caption: str = "") -> None:
        """Render a matplotlib figure to PNG and add it."""
        import matplotlib.pyplot as plt

        buf = _io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
        plt.close(fig)
        self.figure(name, buf.getvalue(), caption)

    # --- rendering --------------------------------------------------------------------
    def markdown(self) -> str:
        """The report as Markdown (figures linked from ``figures/``)."""
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            if b[0] == "h":
                out += ["#" * b[1] + " " + b[2], ""]
            elif b[0] == "p":
                out += [b[1], ""]
            elif b[0] == "table":
                out.append("| " + " | ".join(b[1]) + " |")
                out.append("|" + "---|" * len(b[1]))
                out += ["| " + " | ".join(row) + " |" for row in b[2]]
                out.append("")
            else:
                out += [f"![{b[3] or b[1]}](figures/{b[1]})", ""]
                if b[3]:
                    out += [f"*{b[3]}*", ""]
        return "\n".join(out)

    def html(self) -> str:
        """The report as one self-contained HTML page (figures embedded)."""
        e = html.escape
        parts = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
                 f"<title>{e(self.title)}</title>", "<style>",
                 "body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;"
                 "color:#222}table{border-collapse:collapse;margin:1em 0;font-size:0.85em}"
                 "td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}"
                 "th{background:#eee}img{max-width:100%}figcaption{font-style:italic;"
                 "color:#555}code{background:#f3f3f3;padding:0 3px}",
                 "</style></head><body>", f"<h1>{e(self.title)}</h1>"]
        for b in self.blocks:
            if b[0] == "h":
                parts.append(f"<h{b[1]}>{e(b[2])}</h{b[1]}>")
            elif b[0] == "p":
                parts.append(f"<p>{_inline(b[1])}</p>")
            elif b[0] == "table":
                head = "".join(f"<th>{e(h)}</th>" for h in b[1])
                rows = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>"
                               for row in b[2])
                parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody>"
                             "</table>")
            else:
                data = base64.b64encode(b[2]).decode()
                parts.append(f"<figure><img alt='{e(b[3] or b[1])}' "
                             f"src='data:image/png;base64,{data}'>"
                             f"<figcaption>{e(b[3])}</figcaption></figure>")
        parts.append("</body></html>")
        return "\n".join(parts)

    def write(self, out: Path, stem: str = "report") -> dict[str, Path]:
        """Write ``stem.md``, ``stem.html`` and ``figures/*.png`` (each file atomically; stage
        the directory with :func:`verification.io.staged` to move them in together)."""
        out = Path(out)
        for b in self.blocks:
            if b[0] == "fig":
                io.write_bytes(out / "figures" / b[1], b[2])
        return {"md": io.write_text(out / f"{stem}.md", self.markdown()),
                "html": io.write_text(out / f"{stem}.html", self.html())}


def _inline(text: str) -> str:
    """Escape, then render `code` spans."""
    pieces = html.escape(text).split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(pieces))
