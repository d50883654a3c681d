"""HTML report pages: a run folder, a study folder, a sweep folder, a validation folder.

Each page is ``DIR/index.html``, self-contained in its folder: the figures
(``<img>``), the movies (``<video>``), the tables and the run files, every
link relative, the style inline, no script and no network request, so the
folder can be copied, zipped or served as it is.
"""

import csv
import html
import json
from pathlib import Path

from .io.output import atomic_write_text

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1300px; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 2em; }
table { border-collapse: collapse; margin: .5em 0; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: right; }
th { background: #f2f2f2; } td.text, th.text { text-align: left; }
tr.fail td { background: #fde8e8; } tr.pass td.status { color: #166a1e; } tr.fail td.status { color: #a11; }
figure { display: inline-block; margin: .5em 1em .5em 0; vertical-align: top; }
figure img, figure video { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .85em; color: #555; }
pre { background: #f7f7f7; border: 1px solid #ddd; padding: .6em; overflow-x: auto; font-size: .85em; }
details { margin: .5em 0; } summary { cursor: pointer; }
"""


def _e(x):
    return html.escape(str(x))


def _page(title, body):
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">\n<title>{_e(title)}</title>\n'
        f"<style>{STYLE}</style>\n</head>\n<body>\n<h1>{_e(title)}</h1>\n{body}\n</body>\n</html>\n"
    )


def _fmt(v):
    if isinstance(v, bool) or v is None:
        return "" if v is None else ("yes" if v else "no")
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return " &rarr; ".join(_fmt(x) for x in v)
    return _e(v)


def _table(rows, columns, text_columns=(), row_class=None):
    head = "".join(f'<th class="{"text" if c in text_columns else ""}">{_e(c)}</th>' for c in columns)
    body = []
    for r in rows:
        cls = f' class="{row_class(r)}"' if row_class else ""
        cells = "".join(
            f'<td class="{"text" if c in text_columns else ""}{" status" if c == "passed" else ""}">'
            f"{_fmt(r.get(c)) if c in r else ''}</td>"
            for c in columns
        )
        body.append(f"<tr{cls}>{cells}</tr>")
    return f"<table>\n<tr>{head}</tr>\n" + "\n".join(body) + "\n</table>"


def _media(folder, paths):
    """Figures and movies under ``folder`` (paths relative to it): images as
    <img>, MP4s as <video controls>, each in a <figure> with its name."""
    out = []
    for p in paths:
        rel = Path(p).relative_to(folder).as_posix()
        if rel.endswith(".mp4"):
            item = f'<video controls preload="metadata" width="960" src="{_e(rel)}"></video>'
        else:
            item = f'<img src="{_e(rel)}" alt="{_e(rel)}" loading="eager">'
        out.append(f"<figure>{item}<figcaption>{_e(rel)}</figcaption></figure>")
    return "\n".join(out)


def _figures(folder, sub=""):
    base = Path(folder) / sub if sub else Path(folder)
    if not base.is_dir():
        return []
    files = sorted(p for p in base.iterdir() if p.suffix in (".png", ".gif", ".mp4"))
    # movie first, then the figures
    return sorted(files, key=lambda p: (p.suffix != ".mp4", p.name))


def _diagnostics_table(folder):
    path = Path(folder, "diagnostics.csv")
    if not path.exists():
        return ""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return ""
    first, last = rows[0], rows[-1]
    cols = ["quantity", "start", "end", "change"]
    out = []
    for key in ("time", "kinetic", "thermal", "potential", "total", "px", "py", "pz", "Lx", "Ly", "Lz"):
        if key in first:
            a, b = float(first[key]), float(last[key])
            out.append({"quantity": key, "start": a, "end": b, "change": b - a})
    out.insert(0, {"quantity": "step", "start": int(first["step"]), "end": int(last["step"]), "change": ""})
    return _table(out, cols, text_columns=("quantity",))


def _text_file(path, title):
    path = Path(path)
    if not path.exists():
        return ""
    return f"<details open><summary>{_e(title)}</summary><pre>{_e(path.read_text())}</pre></details>"


def _run_section(folder, root, heading=True):
    folder = Path(folder)
    parts = [f'<h2 id="{_e(folder.name)}">{_e(folder.name)}</h2>'] if heading else []
    parts.append(_diagnostics_table(folder))
    parts.append(_media(root, _figures(folder, "figures")))
    parts.append(_text_file(folder / "run.toml", "run.toml"))
    if (folder / "run.log").exists():
        parts.append(f"<details><summary>run.log</summary><pre>{_e((folder / 'run.log').read_text())}</pre></details>")
    return "\n".join(p for p in parts if p)


def run_report(folder):
    """``folder/index.html`` of a run folder; returns its path."""
    folder = Path(folder)
    if not (folder / "run.toml").exists():
        from .runner import OutputError

        raise OutputError(f"{folder}: not a toystar run folder (no run.toml)")
    body = _run_section(folder, folder, heading=False)
    path = folder / "index.html"
    atomic_write_text(path, _page(f"toystar run: {folder.name}", body))
    return path


def study_report(folder):
    """``folder/index.html`` of a study folder (summary.json, run folders); returns its path."""
    folder = Path(folder)
    summary = json.loads((folder / "summary.json").read_text())
    runs = summary["runs"]
    keys = []
    for r in runs:
        keys += [k for k in r if k not in keys and k != "description"]
    parts = [
        f"<p>Study <b>{_e(summary['study'])}</b>: {len(runs)} runs, {summary.get('simulation_seconds', 0):.1f} s "
        f"of simulation, {summary.get('total_wall_seconds', 0):.1f} s in all.</p>",
        "<h2>Summary</h2>",
        _table(runs, ["name", "description", *[k for k in keys if k != "name"]], text_columns=("name", "description")),
        _media(folder, _figures(folder)),
        "<p>Runs: " + ", ".join(f'<a href="#{_e(r["name"])}">{_e(r["name"])}</a>' for r in runs) + "</p>",
    ]
    for r in runs:
        parts.append(_run_section(folder / r["name"], folder))
    path = folder / "index.html"
    atomic_write_text(path, _page(f"toystar study: {summary['study']}", "\n".join(parts)))
    return path


def _number(text):
    """A CSV cell as a number where it is one (for the table's rounding), else the text."""
    try:
        return float(text)
    except ValueError:
        return text


def sweep_report(folder):
    """``folder/index.html`` of ``toystar sweep --out`` (sweep.csv, sweep.png,
    runs/NAME/), and the page of each run folder, which the table links to;
    returns its path."""
    folder = Path(folder)
    with open(folder / "sweep.csv") as f:
        reader = csv.DictReader(f)
        columns = list(reader.fieldnames or [])
        rows = [{k: _number(v) if k not in ("name", "status") else v for k, v in r.items()} for r in reader]
    from .sweep import finished

    done = sum(finished(r) for r in rows)
    links = []
    for r in rows:
        run = folder / "runs" / r["name"]
        if (run / "run.toml").exists():
            run_report(run)
            links.append(f'<a href="runs/{_e(r["name"])}/index.html">{_e(r["name"])}</a>')
    parts = [
        f"<p>{len(rows)} runs: {done} done, {len(rows) - done} failed or stopped (their status says why).</p>",
        _table(
            rows, columns, text_columns=("name", "status"),
            row_class=lambda r: "pass" if finished(r) else "fail",
        ),
        _media(folder, _figures(folder)),
        "<p>Run pages: " + ", ".join(links) + "</p>",
    ]  # fmt: skip
    path = folder / "index.html"
    atomic_write_text(path, _page(f"toystar sweep: {folder.name}", "\n".join(parts)))
    return path


def validation_report(folder):
    """``folder/index.html`` of ``toystar validate --out`` (validation.json, figures); returns its path."""
    from .validation import scaling

    folder = Path(folder)
    doc = json.loads((folder / "validation.json").read_text())
    cases = [{**c, "error ∝": scaling(c.get("order"), c.get("group"))} for c in doc["cases"]]
    failed = sum(not c["passed"] for c in cases)
    cols = ["name", "measured", "exact", "error", "tolerance", "error ∝", "passed", "reason"]
    parts = [
        f"<p>{len(cases) - failed} of {len(cases)} cases pass ({'quick' if doc.get('quick') else 'full'} plan, "
        f"{doc.get('seconds', 0):.0f} s). Each error is compared with its stated tolerance.</p>",
        _table(cases, cols, text_columns=("name", "reason"), row_class=lambda c: "pass" if c["passed"] else "fail"),
        "<h2>Figures</h2>",
        _media(folder, _figures(folder)),
    ]
    path = folder / "index.html"
    atomic_write_text(path, _page("toystar validation", "\n".join(parts)))
    return path


def report(folder):
    """The page of whatever ``folder`` holds: a study, a sweep, a validation or a run."""
    folder = Path(folder)
    if (folder / "summary.json").exists():
        return study_report(folder)
    if (folder / "sweep.csv").exists():
        return sweep_report(folder)
    if (folder / "validation.json").exists():
        return validation_report(folder)
    if not (folder / "run.toml").exists():
        from .runner import OutputError

        raise OutputError(
            f"{folder}: holds no toystar outputs (a run's run.toml, a study's summary.json, a sweep's sweep.csv "
            "or a validation's validation.json)"
        )
    return run_report(folder)
