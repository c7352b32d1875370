"""A run's report: ``report.md`` and ``report.html`` (self-contained: the plots embedded as
data URIs) in the run's folder, from what the run wrote there: summary.json (the scenario,
the parameter sets and overrides, the experiment, the status, the headline figures, the
notes and warnings), results.columns.json (the units), the plots (``*.png``) and the FMUs
named in summary.json (their modelName, FMI version, GUID or instantiation token, the
interface each component ran).  ``fltrack run`` writes it at the end of every run;
``fltrack report DIR`` writes it again (after a rerun of the plots, or for an older run)."""
import base64
import html
import json
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

#: what the report reads and writes in a run's folder
SUMMARY, COLUMNS, REPORT_MD, REPORT_HTML = ("summary.json", "results.columns.json",
                                            "report.md", "report.html")
#: the run's settings shown first, in this order (the rest of summary.json's scalars follow)
SETTINGS = ("scenario", "status", "system", "start", "stop", "algorithm", "step", "instances",
            "steps", "rows", "t_end", "wall_time_s", "load_time_s", "real_time_factor")


class ReportError(ValueError):
    """A folder without a run's summary.json (or with an unreadable one)."""


def _fmu_identity(path) -> dict:
    """modelName, fmiVersion, GUID / instantiationToken and interfaces of an FMU file."""
    root, kinds = None, []
    try:   # the root and the interface elements, which come before the (long) variables
        with zipfile.ZipFile(path) as zf, zf.open("modelDescription.xml") as f:
            for _, el in ET.iterparse(f, events=("start",)):
                if root is None:
                    root = el
                elif el.tag in ("ModelExchange", "CoSimulation", "ScheduledExecution"):
                    kinds.append(el.tag)
                elif el.tag == "ModelVariables":
                    break
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError) as exc:
        return {"error": f"unreadable ({type(exc).__name__})"}
    if root is None:
        return {"error": "unreadable (empty modelDescription.xml)"}
    return {"model": root.get("modelName", ""), "fmi": root.get("fmiVersion", ""),
            "guid": root.get("guid") or root.get("instantiationToken") or "",
            "tool": root.get("generationTool", ""), "interfaces": ", ".join(kinds)}


def _parameters(files) -> list:
    """[(file, [(name, value, unit)])] of the parameter sets (an unreadable one: its error)."""
    from ..ssp.files import read_ssv
    out = []
    for f in files:
        try:
            ps = read_ssv(f)
            out.append((str(f), [(n, p.value, p.unit) for n, p in ps.items()]))
        except Exception as exc:   # noqa: BLE001 -- the report says what it could not read
            out.append((str(f), [("(unreadable)", f"{type(exc).__name__}: {exc}", "")]))
    return out


def gather(folder) -> dict:
    """Everything the report shows, read from the run's folder."""
    folder = Path(folder)
    try:
        info = json.loads((folder / SUMMARY).read_text())
    except (OSError, ValueError) as exc:
        raise ReportError(f"{folder / SUMMARY}: no run's summary here ({exc})") from None
    if not isinstance(info, dict) or "scenario" not in info:
        raise ReportError(f"{folder / SUMMARY}: not a run's summary (no 'scenario')")
    try:
        side = json.loads((folder / COLUMNS).read_text())
    except (OSError, ValueError):
        side = {}
    if not isinstance(side, dict):
        side = {}
    side = {k: v if isinstance(v, dict) else {} for k, v in
            (("columns", side.get("columns")), ("summary", side.get("summary")))}
    # (a hand-edited or foreign file: whatever is not of the shape a run writes is left out)
    for key, kind in (("components", dict), ("fmus", dict), ("overrides", dict),
                      ("extensions", dict), ("parameter_sets", list), ("notes", list),
                      ("warnings", list)):
        if not isinstance(info.get(key), kind):
            info.pop(key, None)
    units = {k: u for k, u in side["summary"].items() if isinstance(u, dict)}
    figures = [(k, info[k], units[k].get("unit", ""), units[k].get("description", ""))
               for k in units if k in info and k not in SETTINGS]
    settings = [(k, info[k], units.get(k, {}).get("unit", "")) for k in SETTINGS if k in info]
    comps = info.get("components") or {}
    fmus = []
    for name, path in (info.get("fmus") or {}).items():
        fmus.append({"component": name, "path": path, "ran as": comps.get(name, ""),
                     **_fmu_identity(path)})
    plots = sorted(p.name for p in folder.glob("*.png"))
    return {"folder": str(folder), "info": info, "settings": settings, "figures": figures,
            "parameters": _parameters(info.get("parameter_sets", [])),
            "overrides": info.get("overrides") or {}, "fmus": fmus, "plots": plots,
            "notes": list(info.get("notes", [])) + ([info["summary_note"]]
                                                   if info.get("summary_note") else []),
            "warnings": [f"{k}: {v}" for k, v in (info.get("extensions") or {}).items()]
            + [str(w) for w in info.get("warnings", [])],
            "error": info.get("error"), "columns": side.get("columns", {})}


def _fmt(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _cell(v) -> str:
    """A markdown table cell: its value, a '|' in it escaped (||y|| in a meaning)."""
    return _fmt(v).replace("|", "\\|")


def markdown(r: dict) -> str:
    info = r["info"]
    out = [f"# Run report: {info['scenario']}", "", f"Folder: `{r['folder']}`", "",
           "## Settings", "", "| setting | value | unit |", "|---|---|---|"]
    out += [f"| {k} | {_cell(v)} | {u} |" for k, v, u in r["settings"]]
    if r["error"]:
        out += ["", f"**Error:** {r['error']}"]
    out += ["", "## Headline figures", "", "| figure | value | unit | meaning |",
            "|---|---|---|---|"]
    out += [f"| {k} | {_cell(v)} | {u} | {_cell(d)} |" for k, v, u, d in r["figures"]]
    if not r["figures"]:
        out.append("| (none: see the notes) | | | |")
    out += ["", "## Parameter sets and overrides", ""]
    for f, params in r["parameters"]:
        out += [f"`{f}`:", "", "| parameter | value | unit |", "|---|---|---|"]
        out += [f"| {n} | {_cell(v)} | {u} |" for n, v, u in params] + [""]
    out += ["Overrides (`--set` and the scenario's [parameters]): "
            + (", ".join(f"`{k} = {v}`" for k, v in r["overrides"].items()) or "none"), ""]
    out += ["## FMUs", "", "| component | FMU | model | FMI | GUID / token | interfaces | ran as |",
            "|---|---|---|---|---|---|---|"]
    out += [f"| {f['component']} | `{f['path']}` | {f.get('model', '')} | {f.get('fmi', '')} | "
            f"`{f.get('guid', f.get('error', ''))}` | {f.get('interfaces', '')} | {f['ran as']} |"
            for f in r["fmus"]]
    if not r["fmus"]:
        out.append("| (the model cores in-process: no FMU) | | | | | | |")
    out += ["", "## Notes and warnings", ""]
    out += [f"* note: {n}" for n in r["notes"]] + [f"* warning: {w}" for w in r["warnings"]]
    if not (r["notes"] or r["warnings"]):
        out.append("none")
    out += ["", "## Plots", ""]
    out += [f"![{p}]({p})" for p in r["plots"]] or ["none (`--no-plots`, or the run stopped "
                                                    "before its plots)"]
    return "\n".join(out) + "\n"


def _table(head, rows) -> str:
    e = html.escape
    return ("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>"
            + "".join("<tr>" + "".join(f"<td>{e(_fmt(c))}</td>" for c in row) + "</tr>"
                      for row in rows) + "</table>")


def html_page(r: dict, folder: Path) -> str:
    e = html.escape
    info = r["info"]
    parts = [f"<h1>Run report: {e(info['scenario'])}</h1>",
             f"<p>Folder: <code>{e(r['folder'])}</code></p>", "<h2>Settings</h2>",
             _table(("setting", "value", "unit"), r["settings"])]
    if r["error"]:
        parts.append(f"<p class='error'><b>Error:</b> {e(str(r['error']))}</p>")
    parts += ["<h2>Headline figures</h2>",
              _table(("figure", "value", "unit", "meaning"), r["figures"])]
    parts.append("<h2>Parameter sets and overrides</h2>")
    for f, params in r["parameters"]:
        parts += [f"<p><code>{e(f)}</code></p>", _table(("parameter", "value", "unit"), params)]
    parts.append("<p>Overrides: " + (e(", ".join(f"{k} = {v}" for k, v in r["overrides"].items()))
                                     or "none") + "</p>")
    parts += ["<h2>FMUs</h2>", _table(
        ("component", "FMU", "model", "FMI", "GUID / token", "interfaces", "ran as"),
        [(f["component"], f["path"], f.get("model", ""), f.get("fmi", ""),
          f.get("guid", f.get("error", "")), f.get("interfaces", ""), f["ran as"])
         for f in r["fmus"]])]
    parts.append("<h2>Notes and warnings</h2><ul>" + "".join(
        f"<li>note: {e(n)}</li>" for n in r["notes"]) + "".join(
        f"<li>warning: {e(w)}</li>" for w in r["warnings"]) + "</ul>")
    parts.append("<h2>Plots</h2>")
    for p in r["plots"]:
        data = base64.b64encode((folder / p).read_bytes()).decode()
        parts.append(f"<figure><img alt='{e(p)}' src='data:image/png;base64,{data}'>"
                     f"<figcaption>{e(p)}</figcaption></figure>")
    style = ("body{font-family:sans-serif;max-width:70em;margin:2em auto}table{border-collapse:"
             "collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:2px 6px;text-align:"
             "left}img{max-width:100%}.error{color:#b00}")
    return (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>"
            f"{e(info['scenario'])}: fltrack run report</title><style>{style}</style></head>"
            f"<body>{''.join(parts)}</body></html>\n")


def write_report(folder, write=None) -> list:
    """Write report.md and report.html into the run's folder; returns their paths.
    write(path, text): how to write (fltrack.studies.output.write_text's warn-on-failure
    writer in a run; plain writes for ``fltrack report``)."""
    folder = Path(folder)
    r = gather(folder)
    md, page = markdown(r), html_page(r, folder)
    out = []
    for name, text in ((REPORT_MD, md), (REPORT_HTML, page)):
        path = folder / name
        if write is None:
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_text(text)
            tmp.replace(path)
            out.append(path)
        elif write(path, text):
            out.append(path)
    return out
