"""One internal document structure rendered both to Markdown and to self-contained HTML.

Blocks: :class:`Para` (inline Markdown: ``code``, **bold**, *italic*, [links](url)),
:class:`Table` and :class:`Figure` (both numbered and captioned), :class:`Raw` (a Markdown
fragment, e.g. the nightly's "changes since baseline", converted by :func:`md_to_html`), and
:class:`Section` (a heading and its blocks).
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field


@dataclass
class Para:
    text: str


@dataclass
class Raw:
    markdown: str


@dataclass
class Table:
    headers: list[str]
    rows: list[list[str]]
    caption: str
    align: list[str] | None = None  # "l" / "r" per column
    csv: str = ""  # the table as CSV beside the report (report/exports.py), "" = none


@dataclass
class Figure:
    path: str  # relative to the report folder
    caption: str


@dataclass
class Section:
    title: str
    blocks: list = field(default_factory=list)
    level: int = 2

    def add(self, *blocks) -> Section:
        self.blocks.extend(b for b in blocks if b is not None)
        return self


@dataclass
class Doc:
    title: str
    sections: list[Section] = field(default_factory=list)

    def figures(self) -> list[str]:
        out = []

        def walk(blocks):
            for b in blocks:
                if isinstance(b, Figure):
                    out.append(b.path)
                elif isinstance(b, Section):
                    walk(b.blocks)

        walk(self.sections)
        return out


def _slug(s: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", s.lower()).strip("-") or "section"


def figure_tables(doc: Doc) -> dict[int, int]:
    """``id(figure)`` → the number of the table it summarises: the last table before it in
    its own section, else the first after it there (every section shows a table, then the
    figures drawn from it). Tables are numbered in document order, as rendered."""
    out: dict[int, int] = {}
    n = 0

    def walk(sec: Section) -> None:
        nonlocal n
        last, pending = 0, []
        for b in sec.blocks:
            if isinstance(b, Table):
                n += 1
                last = n
                out.update({id(f): n for f in pending})
                pending = []
            elif isinstance(b, Figure):
                if last:
                    out[id(b)] = last
                else:
                    pending.append(b)
            elif isinstance(b, Section):
                walk(b)

    for s in doc.sections:
        walk(s)
    return out


def _csv_link(t: Table, md: bool) -> str:
    if not t.csv:
        return ""
    return f" [CSV]({t.csv})" if md else f' <a href="{html.escape(t.csv)}">CSV</a>'


def _md_cell(s) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


# ---------------------------------------------------------------- Markdown


def render_md(doc: Doc) -> str:
    n = {"table": 0, "figure": 0}
    lines = [f"# {doc.title}", ""]
    of = figure_tables(doc)

    def block(b, level):
        if isinstance(b, Section):
            lines.extend([f"{'#' * level} {b.title}", ""])
            for c in b.blocks:
                block(c, level + 1)
        elif isinstance(b, Para):
            lines.extend([b.text, ""])
        elif isinstance(b, Raw):
            lines.extend([b.markdown.strip(), ""])
        elif isinstance(b, Table):
            n["table"] += 1
            al = b.align or ["l"] * len(b.headers)
            lines.append("| " + " | ".join(_md_cell(h) for h in b.headers) + " |")
            lines.append("|" + "|".join("---:" if a == "r" else "---" for a in al) + "|")
            for r in b.rows:
                lines.append("| " + " | ".join(_md_cell(c) for c in r) + " |")
            lines.extend(["", f"*Table {n['table']}. {b.caption}{_csv_link(b, True)}*", ""])
        elif isinstance(b, Figure):
            n["figure"] += 1
            lines.extend(
                [
                    f"![Figure {n['figure']}]({b.path})",
                    "",
                    f"*Figure {n['figure']}. {b.caption}"
                    + (f" Summarises Table {of[id(b)]}." if id(b) in of else "")
                    + "*",
                    "",
                ]
            )

    for s in doc.sections:
        block(s, s.level)
    return "\n".join(lines).rstrip() + "\n"


# ---------------------------------------------------------------- HTML

_INLINE = [
    (re.compile(r"`([^`]+)`"), lambda m: f"<code>{m.group(1)}</code>"),
    (re.compile(r"\*\*([^*]+)\*\*"), lambda m: f"<strong>{m.group(1)}</strong>"),
    (re.compile(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])"), lambda m: f"<em>{m.group(1)}</em>"),
    (
        re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)"),
        lambda m: f'<a href="{_href(m.group(2))}">{m.group(1)}</a>',
    ),
]


def _href(url: str) -> str:
    """A link target as an attribute value: quotes escaped, and a scheme other than http(s)
    (``javascript:`` ...) dropped — a message in a shared run folder's CSV is data."""
    scheme = re.match(r"^([A-Za-z][A-Za-z0-9+.-]*):", html.unescape(url))
    if scheme and scheme.group(1).lower() not in ("http", "https"):
        return "#"
    return url.replace('"', "&quot;")


def inline(text: str) -> str:
    """Inline Markdown to HTML (escape first; code spans are not re-formatted)."""
    parts = re.split(r"(`[^`]+`)", str(text))
    out = []
    for p in parts:
        if p.startswith("`") and p.endswith("`") and len(p) > 1:
            out.append(f"<code>{html.escape(p[1:-1])}</code>")
            continue
        s = html.escape(p, quote=False)
        for rx, fn in _INLINE[1:]:
            s = rx.sub(fn, s)
        out.append(s)
    return "".join(out)


def _split_row(line: str) -> list[str]:
    s = line.strip()
    s = s.removeprefix("|")
    if s.endswith("|") and not s.endswith("\\|"):
        s = s[:-1]
    cells = re.split(r"(?<!\\)\|", s)
    return [c.strip().replace("\\|", "|") for c in cells]


def md_to_html(md: str) -> str:
    """A small Markdown subset: headings, paragraphs, lists, pipe tables, images, code fences."""
    lines = md.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        ln = lines[i]
        st = ln.strip()
        if not st:
            i += 1
            continue
        if st.startswith("```"):
            j = i + 1
            while j < len(lines) and not lines[j].strip().startswith("```"):
                j += 1
            out.append("<pre>" + html.escape("\n".join(lines[i + 1 : j])) + "</pre>")
            i = j + 1
            continue
        m = re.match(r"^(#{1,6})\s+(.*)$", st)
        if m:
            lv = len(m.group(1))
            out.append(f"<h{lv}>{inline(m.group(2))}</h{lv}>")
            i += 1
            continue
        m = re.match(r"^!\[([^\]]*)\]\(([^)\s]+)\)$", st)
        if m:
            out.append(f'<img src="{html.escape(m.group(2))}" alt="{html.escape(m.group(1))}">')
            i += 1
            continue
        if (
            st.startswith("|")
            and i + 1 < len(lines)
            and re.match(r"^\|?\s*:?-{3,}", lines[i + 1].strip())
        ):
            hdr = _split_row(st)
            rows = []
            j = i + 2
            while j < len(lines) and lines[j].strip().startswith("|"):
                rows.append(_split_row(lines[j]))
                j += 1
            t = [
                "<table><thead><tr>"
                + "".join(f"<th>{inline(h)}</th>" for h in hdr)
                + "</tr></thead><tbody>"
            ]
            for r in rows:
                t.append("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in r) + "</tr>")
            t.append("</tbody></table>")
            out.append("".join(t))
            i = j
            continue
        if re.match(r"^([-*+]|\d+\.)\s+", st):
            tag = "ol" if re.match(r"^\d+\.", st) else "ul"
            items = []
            while i < len(lines) and re.match(r"^\s*([-*+]|\d+\.)\s+", lines[i]):
                items.append(re.sub(r"^\s*([-*+]|\d+\.)\s+", "", lines[i]))
                i += 1
            out.append(f"<{tag}>" + "".join(f"<li>{inline(x)}</li>" for x in items) + f"</{tag}>")
            continue
        para = []
        while (
            i < len(lines)
            and lines[i].strip()
            and not re.match(r"^(#{1,6}\s|\||```|([-*+]|\d+\.)\s)", lines[i].strip())
        ):
            para.append(lines[i].strip())
            i += 1
        out.append("<p>" + inline(" ".join(para)) + "</p>")
    return "\n".join(out)


CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0 auto;max-width:1200px;
padding:1em 2em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #345;padding-bottom:.2em}h2{border-bottom:1px solid #ccc;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0;font-size:13px}
th,td{border:1px solid #ccc;padding:3px 7px;vertical-align:top}
th{background:#eef2f6;position:sticky;top:0}tr:nth-child(even) td{background:#fafafa}
td.r{text-align:right;font-variant-numeric:tabular-nums}
.tablewrap{max-height:560px;overflow:auto;display:inline-block;max-width:100%}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption,.caption{font-size:13px;color:#444;font-style:italic;margin:.2em 0 1em;max-width:1000px}
code{background:#f3f3f3;padding:0 3px;border-radius:3px}
nav>ul{columns:2;font-size:14px}nav ul ul{font-size:13px;margin:0}
"""

# Sets document.title to "images-ok" once every <img> has loaded (the test reads it back).
CHECK_SCRIPT = """
<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); });
  document.title = bad.length ? 'images-missing: ' + bad.map(function (i) {
    return i.getAttribute('src'); }).join(' ') : 'images-ok';
});
</script>
"""


def render_html(doc: Doc) -> str:
    n = {"table": 0, "figure": 0}
    body: list[str] = []
    toc: list[str] = []  # the sections of levels 2 and 3, nested
    seen: dict[str, int] = {}
    of = figure_tables(doc)

    def block(b, level):
        if isinstance(b, Section):
            sid = _slug(b.title)
            seen[sid] = seen.get(sid, 0) + 1
            if seen[sid] > 1:  # "Solvers" of every family: one anchor each
                sid = f"{sid}-{seen[sid]}"
            if level == 2:
                toc.append(f'<li><a href="#{sid}">{inline(b.title)}</a><ul>')
                toc.append("</ul></li>")
            elif level == 3 and toc:
                toc.insert(len(toc) - 1, f'<li><a href="#{sid}">{inline(b.title)}</a></li>')
            lv = min(level, 6)
            body.append(f'<h{lv} id="{sid}">{inline(b.title)}</h{lv}>')
            for c in b.blocks:
                block(c, level + 1)
        elif isinstance(b, Para):
            body.append(f"<p>{inline(b.text)}</p>")
        elif isinstance(b, Raw):
            body.append(md_to_html(b.markdown))
        elif isinstance(b, Table):
            n["table"] += 1
            al = b.align or ["l"] * len(b.headers)
            t = [f'<div class="tablewrap"><table id="table-{n["table"]}"><thead><tr>']
            t += [f"<th>{inline(h)}</th>" for h in b.headers]
            t.append("</tr></thead><tbody>")
            for r in b.rows:
                t.append(
                    "<tr>"
                    + "".join(f'<td class="{a}">{inline(c)}</td>' for c, a in zip(r, al))
                    + "</tr>"
                )
            t.append("</tbody></table></div>")
            body.append("".join(t))
            body.append(
                f'<p class="caption">Table {n["table"]}. {inline(b.caption)}'
                f"{_csv_link(b, False)}</p>"
            )
        elif isinstance(b, Figure):
            n["figure"] += 1
            k = of.get(id(b))
            link = f' <a href="#table-{k}">Summarises Table {k}.</a>' if k else ""
            body.append(
                f'<figure id="figure-{n["figure"]}"><img src="{html.escape(b.path)}" '
                f'alt="Figure {n["figure"]}">'
                f"<figcaption>Figure {n['figure']}. {inline(b.caption)}{link}</figcaption>"
                "</figure>"
            )

    for s in doc.sections:
        block(s, s.level)
    nav = f"<nav><strong>Contents</strong><ul>{''.join(toc)}</ul></nav>" if toc else ""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(doc.title)}</title><style>{CSS}</style></head><body>"
        f"<h1>{inline(doc.title)}</h1>{nav}\n" + "\n".join(body) + CHECK_SCRIPT + "</body></html>\n"
    )
