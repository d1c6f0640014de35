"""The results page: what ``reproduce``, ``evaluate``, ``tune`` and ``sweep`` wrote, as one static HTML file.

:func:`collect` finds the reports under a folder (CSV tables, PNG figures, ``tuned.json`` designs, the
captured text and the specs and fingerprints of sweeps); :func:`build_page` lays them out on one page
that needs nothing but itself: the figures are embedded as ``data:`` URIs, the tables sort with a few
lines of inline JavaScript, and nothing is fetched from the network, so the page works opened from disk.
"""

from __future__ import annotations

import base64
import csv
import html
import importlib.metadata
import io
import json
import os
import platform
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import AmfcPinError
from ..outputs import atomic_write, is_temporary

TABLE_ROWS = 300  # a CSV of more rows is listed (its size and columns), not laid out on the page
OPEN_ROWS = 30  # a table of at most this many rows is shown open; a longer one is folded
SUMMARY_NAMES = ("summary.csv", "robots.csv", "table2.csv", "table3.csv")  # the verdicts: first in a folder
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TEXT_SUFFIXES = (".txt", ".toml")  # captured command output, sweep specs: shown as they are


@dataclass
class Folder:
    """The reports found in one folder (not its subfolders).

    Attributes:
        name: The folder, relative to the page's root (``.`` for the root itself).
        tables: CSV files as (file name, header, rows).
        figures: PNG files as (file name, bytes).
        designs: Parsed ``tuned.json`` files as (file name, content).
        texts: Text files (captured output, specs, other JSON) as (file name, text).
    """

    name: str
    tables: list[tuple[str, list[str], list[list[str]]]] = field(default_factory=list)
    figures: list[tuple[str, bytes]] = field(default_factory=list)
    designs: list[tuple[str, dict]] = field(default_factory=list)
    texts: list[tuple[str, str]] = field(default_factory=list)

    def empty(self) -> bool:
        """Whether nothing was found here."""
        return not (self.tables or self.figures or self.designs or self.texts)


def files_read(root: str | Path, folders: list[Folder]) -> list[Path]:
    """Every file the page is built from, as paths under ``root`` (which no output may name)."""
    out = []
    for folder in folders:
        names = [n for n, _, _ in folder.tables] + [n for n, _ in folder.figures]
        names += [n for n, _ in folder.designs] + [n for n, _ in folder.texts]
        out.extend(Path(root) / folder.name / name for name in names)
    return out


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]] | None:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        return None
    return rows[0], rows[1:]


def _order(name: str) -> tuple[int, str]:
    return (SUMMARY_NAMES.index(name) if name in SUMMARY_NAMES else len(SUMMARY_NAMES), name)


def collect(root: str | Path) -> list[Folder]:
    """The reports under ``root``, one :class:`Folder` per folder that has any, in path order.

    Hidden folders and files, links, and the temporaries of killed runs are skipped.

    Raises:
        AmfcPinError: if ``root`` is not a folder, or holds no CSV, PNG or ``tuned.json`` file.
    """
    root = Path(root)
    if not root.is_dir():
        what = "is not a folder" if root.exists() else "does not exist"
        raise AmfcPinError(f"report: {str(root)!r} {what}; give the folder that reproduce, evaluate, tune or sweep"
                           " wrote (their --out)")  # fmt: skip
    found = []
    for here, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and not (Path(here) / d).is_symlink())
        folder = Folder(Path(here).relative_to(root).as_posix())
        for name in sorted(files, key=_order):
            path = Path(here) / name
            if name.startswith(".") or path.is_symlink() or is_temporary(name) is not None:
                continue
            if name.endswith(".csv"):
                table = _read_csv(path)
                if table is not None:
                    folder.tables.append((name, *table))
            elif name.endswith(".png"):
                data = path.read_bytes()
                if data.startswith(PNG_MAGIC):
                    folder.figures.append((name, data))
            elif name.endswith(".json"):
                try:
                    content = json.loads(path.read_text(encoding="utf-8"))
                except (OSError, UnicodeDecodeError, ValueError):
                    continue
                if isinstance(content, dict) and isinstance(content.get("designs"), dict):
                    folder.designs.append((name, content))
                else:
                    folder.texts.append((name, json.dumps(content, indent=2, sort_keys=True)))
            elif name.endswith(TEXT_SUFFIXES):
                try:
                    folder.texts.append((name, path.read_text(encoding="utf-8")))
                except (OSError, UnicodeDecodeError):
                    continue
        if not folder.empty():
            found.append(folder)
    if not any(f.tables or f.figures or f.designs for f in found):
        raise AmfcPinError(f"report: {str(root)!r} holds no CSV, PNG or tuned.json file to report; give the folder"
                           " that reproduce, evaluate, tune or sweep wrote (their --out)")  # fmt: skip
    return found


def versions() -> dict[str, str]:
    """The versions of amfc-pin, Python, Pinocchio and numpy on this machine (the page's builder)."""
    import numpy
    import pinocchio

    try:
        own = importlib.metadata.version("amfc-pin")
    except importlib.metadata.PackageNotFoundError:
        own = "unknown (not installed)"
    return {
        "amfc-pin": own,
        "Python": platform.python_version(),
        "Pinocchio": str(pinocchio.__version__),
        "numpy": str(numpy.__version__),
    }


def commands(folder: Folder) -> list[str]:
    """The command lines the folder's files record, in the order found.

    A ``tuned.json``'s ``command``; in captured output and specs, a line that is a command (``$ ...``,
    ``amfc-pin ...``, or ``# amfc-pin ...`` in a spec's comment, cut at the first double space), and
    ``designs: amfc-pin ...``, the line by which ``evaluate`` names the designs it ran.
    """
    found = [str(content["command"]) for _, content in folder.designs if content.get("command")]
    for _, text in folder.texts:
        for raw in text.splitlines():
            line = raw.strip()
            if line.startswith("$ "):
                found.append(line[2:].strip())
            elif line.startswith(("amfc-pin ", "designs: amfc-pin ")):
                found.append(line)
            elif line.startswith("#") and line.lstrip("# ").startswith("amfc-pin "):
                found.append(line.lstrip("# ").split("  ")[0])
    return list(dict.fromkeys(found))


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 84em; padding: 0 1em; color: #222; }
h2 { border-bottom: 1px solid #ccc; margin-top: 2em; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0 1em; }
th, td { border: 1px solid #ddd; padding: 0.2em 0.5em; text-align: right; white-space: nowrap; }
td.text, th.text { text-align: left; }
th { background: #f3f3f3; cursor: pointer; user-select: none; }
th[aria-sort=ascending]::after { content: " ▲"; }
th[aria-sort=descending]::after { content: " ▼"; }
figure { margin: 1em 0; }
figure img { max-width: 100%; border: 1px solid #eee; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; font-size: 0.85em; }
code { background: #f3f3f3; padding: 0 0.2em; }
.note { color: #666; font-size: 0.9em; }
.wide { overflow-x: auto; }
"""

# Click a header to sort its table by that column; again to reverse. A column whose non-empty cells are
# all numbers sorts as numbers, any other as text; empty cells go last either way.
_SCRIPT = """
document.querySelectorAll("table.sortable th").forEach(function (th, index) {
  th.addEventListener("click", function () {
    var table = th.closest("table"), body = table.tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    var cells = rows.map(function (r) { return r.cells[index].textContent.trim(); });
    var numeric = cells.every(function (c) { return c === "" || isFinite(Number(c)); });
    var up = th.getAttribute("aria-sort") !== "ascending";
    table.querySelectorAll("th").forEach(function (h) { h.removeAttribute("aria-sort"); });
    th.setAttribute("aria-sort", up ? "ascending" : "descending");
    rows.sort(function (a, b) {
      var x = a.cells[index].textContent.trim(), y = b.cells[index].textContent.trim();
      if (x === "" || y === "") { return (x === "") - (y === ""); }
      var d = numeric ? Number(x) - Number(y) : x.localeCompare(y);
      return up ? d : -d;
    });
    rows.forEach(function (r) { body.appendChild(r); });
  });
});
"""


def _number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _table(name: str, header: list[str], rows: list[list[str]]) -> str:
    if len(rows) > TABLE_ROWS:
        columns = ", ".join(header)
        return (f'<p class="note"><code>{html.escape(name)}</code>: {len(rows)} rows, too many to lay out here;'
                f" columns {html.escape(columns)}.</p>")  # fmt: skip
    text_columns = {i for i in range(len(header)) if not all(_number(r[i]) for r in rows if i < len(r) and r[i])}
    head = "".join(
        f'<th class="text">{html.escape(h)}</th>' if i in text_columns else f"<th>{html.escape(h)}</th>"
        for i, h in enumerate(header)
    )
    body = []
    for row in rows:
        cells = [row[i] if i < len(row) else "" for i in range(len(header))]
        body.append(
            "<tr>"
            + "".join(
                f'<td class="text">{html.escape(c)}</td>' if i in text_columns else f"<td>{html.escape(c)}</td>"
                for i, c in enumerate(cells)
            )
            + "</tr>"
        )
    table = f'<div class="wide"><table class="sortable"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody>'\
            "</table></div>"  # fmt: skip
    summary = f"<code>{html.escape(name)}</code> ({len(rows)} rows; click a header to sort)"
    state = " open" if len(rows) <= OPEN_ROWS else ""
    return f"<details{state}><summary>{summary}</summary>{table}</details>"


def _designs(name: str, content: dict) -> str:
    status = content.get("status", {}) if isinstance(content.get("status"), dict) else {}
    worst = content.get("worst_max_error_deg", {})
    worst = worst if isinstance(worst, dict) else {}
    chosen = content.get("chosen") if isinstance(content.get("chosen"), dict) else None
    scores = content.get("validation_objective") if isinstance(content.get("validation_objective"), dict) else {}
    rows = []
    for controller, values in content["designs"].items():
        design = " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in sorted(values.items()))
        if chosen is not None:  # tune's choice between the default and the tuned design, on the validation set
            ships = chosen.get(controller, "")
            score = scores.get(controller, {}).get(ships) if isinstance(scores.get(controller), dict) else None
            score_text = f"{score:.3f}" if isinstance(score, (int, float)) else ""
            rows.append([str(controller), design, str(ships), score_text, str(status.get(controller, ""))])
            continue
        error = worst.get(controller)
        error_text = f"{error:.3f}" if isinstance(error, (int, float)) else ""
        rows.append([str(controller), design, error_text, str(status.get(controller, ""))])
    if chosen is not None:
        return _table(name, ["controller", "design", "ships", "validation objective [deg]", "status"], rows)
    return _table(name, ["controller", "design", "worst training error [deg]", "status"], rows)


def _figure(name: str, data: bytes) -> str:
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    return f'<figure><img src="{uri}" alt="{html.escape(name)}"><figcaption><code>{html.escape(name)}</code>'\
           "</figcaption></figure>"  # fmt: skip


def build_page(folders: list[Folder], title: str, built_with: dict[str, str]) -> str:
    """The HTML text of the results page.

    Args:
        folders: What :func:`collect` found.
        title: The page's title (e.g. the folder's name).
        built_with: Name → version of the software that built the page (:func:`versions`).
    """
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        '<p class="note">One static page built by <code>amfc-pin report</code> from the files below; the figures are'
        " embedded and nothing is fetched from the network. Built with "
        + ", ".join(f"{html.escape(k)} {html.escape(v)}" for k, v in built_with.items())
        + ".</p>",
        "<nav><ul>"
        + "".join(f'<li><a href="#f{i}">{html.escape(f.name)}/</a></li>' for i, f in enumerate(folders))
        + "</ul></nav>",
    ]
    for i, folder in enumerate(folders):
        parts.append(f'<section id="f{i}"><h2>{html.escape(folder.name)}/</h2>')
        found = commands(folder)
        if found:
            parts.append("<h3>Commands recorded in these files</h3><pre>" + html.escape("\n".join(found)) + "</pre>")
        if folder.tables:
            parts.append("<h3>Tables</h3>")
            parts.extend(_table(name, header, rows) for name, header, rows in folder.tables)
        if folder.designs:
            parts.append("<h3>Designs</h3>")
            parts.extend(_designs(name, content) for name, content in folder.designs)
        if folder.figures:
            parts.append("<h3>Figures</h3>")
            parts.extend(_figure(name, data) for name, data in folder.figures)
        if folder.texts:
            parts.append("<h3>Output and specs</h3>")
            parts.extend(
                f"<details><summary><code>{html.escape(name)}</code></summary><pre>{html.escape(text)}</pre></details>"
                for name, text in folder.texts
            )
        parts.append("</section>")
    parts.append(f"<script>{_SCRIPT}</script></body></html>")
    return "\n".join(parts) + "\n"


def write_page(root: str | Path, out: str | Path, folders: list[Folder] | None = None) -> Path:
    """Write the page of the reports under ``root`` to ``out`` atomically; returns its path.

    Args:
        root: The folder reported on.
        out: The HTML file to write.
        folders: What :func:`collect` found under ``root``; collected here if None.

    Raises:
        AmfcPinError: if ``root`` has nothing to report, or ``out`` cannot be written.
    """
    folders = collect(root) if folders is None else folders
    text = build_page(folders, f"amfc-pin results: {Path(root).resolve().name}", versions()).encode("utf-8")
    return atomic_write(out, lambda handle: handle.write(text))
