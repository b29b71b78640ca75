"""``hevdp reproduce``: run (or resume) every chapter-6 study listed in ``studies.yaml`` and write
``report.md`` and a self-contained ``report.html`` (figures embedded) with, per thesis table,
the thesis value, ours, the relative deviation and the documented reason above 2 %."""

from __future__ import annotations

import base64
import glob
import html
import os
import platform
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..errors import InputError, Interrupted
from ..io.text import write_text_atomic
from ..studies import thesis_values as tv
from . import tables as rt
from .entries import StudyRun, config_path, run_entry, study_entries
from .warm import WarmUp


def run_studies(root: Path, quick: bool, only: list[str] | None = None, jobs: int | None = None,
                progress: Callable[[str, float], None] = lambda m, f: None, log=print) -> dict[str, StudyRun]:
    """Every study of ``studies.yaml`` (or the ``only`` ones): run, resume or skip with a reason."""
    spec = study_entries()
    ids = [e["id"] for e in spec["studies"]]
    unknown = [o for o in only or [] if o not in ids]
    if unknown:
        raise InputError(f"--only {', '.join(unknown)}: not a study of the report ({', '.join(ids)})")
    runs: dict[str, StudyRun] = {}
    todo = [i for i in ids if not only or i in only]
    # full mode: a background process fills the kernel cache for the later studies (warm.py)
    with WarmUp(todo if not quick else []):
        _run_each(spec, runs, root, quick, only, jobs, progress, log)
    return runs


def _run_each(spec: dict, runs: dict[str, StudyRun], root: Path, quick: bool, only, jobs, progress, log) -> None:
    for e in spec["studies"]:
        if only and e["id"] not in only:
            continue
        cfg = config_path(e)   # relative to the working directory, else to the checkout
        sets = list((e.get("quick") or {}).get("set", [])) if quick else []
        run = StudyRun(e["id"], cfg, Path(root) / e["id"], sets, entry=e)
        runs[e["id"]] = run
        if not cfg.is_file():
            run.status = "skipped"
            run.reason = e.get("absent") if e.get("optional") else f"{cfg} not found"
            if not e.get("optional"):
                run.status = "failed"
            continue
        if quick and (e.get("quick") or {}).get("skip"):
            run.status, run.reason = "skipped", f"quick mode: {e['quick']['skip']}"
            continue
        log(f"{e['id']}: {cfg}{' (quick)' if quick else ''} -> {run.out}")
        try:
            run_entry(run, spec.get("quick_cycles") if quick else None, progress, jobs)
        except (Interrupted, KeyboardInterrupt) as exc:
            done = [i for i, r in runs.items() if r.status == "ok"]
            kept, total = (exc.kept, exc.total) if isinstance(exc, Interrupted) else (0, None)
            raise Interrupted(kept, total, getattr(exc, "signum", None),
                              f"in study {e['id']}; studies done and kept: {', '.join(done) or 'none'}; no report "
                              f"written (hevdp reproduce again resumes)") from None
        log(f"{e['id']}: {run.status} in {run.seconds:.0f} s{(': ' + run.reason) if run.reason else ''}")


# ---- rendering -----------------------------------------------------------------------------

def _fmt(v) -> str:
    if v is None:
        return "–"
    if tv.is_withheld(v):
        return "[withheld]"
    if isinstance(v, str):
        return v
    v = float(v)
    if v != v:
        return "–"
    if v == int(v) and abs(v) < 1e7:
        return f"{int(v)}"
    return f"{v:.1f}" if abs(v) >= 1e4 else f"{v:.4g}"


def _dev(r: rt.Row) -> str:
    d = r.deviation
    return "" if d is None else f"{100 * d:+.2f} %"


def _reason(rep: rt.TableReport, r: rt.Row) -> tuple[str, str]:
    d = r.deviation
    if d is None or abs(d) <= rt.DEVIATION_LIMIT:
        return "", ""
    why = rep.reason_for(r.note)
    return (why["reason"], why["ref"]) if why else ("no documented reason", "")


@dataclass
class Figure:
    study: str
    number: str
    caption: str
    path: Path | None
    missing: str = ""


def collect_figures(runs: dict[str, StudyRun]) -> list[Figure]:
    figs = []
    for run in runs.values():
        for f in run.entry.get("figures", []):
            found = sorted(glob.glob(str(run.out / f["file"])))
            if found:
                figs += [Figure(run.id, f["figure"], f["caption"], Path(p)) for p in found]
                continue
            if run.status != "ok":
                why = f"{run.id} {run.status}: {run.reason}"
            else:
                why = "not written" + (f" ({'; '.join(run.warnings)})" if run.warnings else "")
            figs.append(Figure(run.id, f["figure"], f["caption"], None, why))
    return figs


def _table_reports(runs: dict[str, StudyRun]) -> list[rt.TableReport]:
    configs = {e["id"]: config_path(e) for e in study_entries()["studies"] if config_path(e).is_file()}
    out = rt.Outputs(runs, configs)
    reps = []
    for n in tv.table_numbers():
        rep = rt.build(n, out)
        studies = [r for r in runs.values() if n in r.entry.get("tables", [])]
        for r in studies:
            rep.notes += [f"{r.id}: {w}" for w in r.notes()]
        reps.append(rep)
    return reps


def _md_table(rep: rt.TableReport) -> list[str]:
    lines = [f"### Table {rep.number}: {rep.title}", "", f"Thesis section {rep.section}.", ""]
    if rep.missing:
        lines += [f"**Not made:** {rep.missing}", ""]
    if rep.rows:
        lines += ["| case | quantity | thesis | ours | deviation | reason (> 2 %) |", "|---|---|---|---|---|---|"]
        for r in rep.rows:
            why, ref = _reason(rep, r)
            lines.append(f"| {r.keys} | {r.quantity} | {_fmt(r.thesis)} | {_fmt(r.ours)} | {_dev(r)} | "
                         f"{why}{f' ({ref})' if ref else ''} |")
        lines.append("")
    lines += [f"- {n}" for n in rep.notes] + ([""] if rep.notes else [])
    return lines


def _summary_lines(reps: list[rt.TableReport]) -> list[str]:
    lines = ["| table | compared values | within 2 % | largest deviation | withheld values (ours shown) | state |",
             "|---|---|---|---|---|---|"]
    for rep in reps:
        devs = [r.deviation for r in rep.rows if r.deviation is not None]
        wh = sum(1 for r in rep.rows if tv.is_withheld(r.thesis))
        big = max(devs, key=abs) if devs else None
        state = "not made" if rep.missing else ("partial" if any(r.ours is None for r in rep.rows) else "made")
        lines.append(f"| {rep.number} | {len(devs)} | {sum(abs(d) <= rt.DEVIATION_LIMIT for d in devs)} | "
                     f"{'' if big is None else f'{100 * big:+.2f} %'} | {wh} | {state} |")
    return lines


def _study_lines(runs: dict[str, StudyRun]) -> list[str]:
    lines = ["| study | config | make target | state | time (s) | notes |", "|---|---|---|---|---|---|"]
    for r in runs.values():
        notes = "; ".join(r.notes()).replace("|", "/")
        lines.append(f"| {r.id} | {r.config} | `{r.entry.get('make', '')}` | {r.status} | "
                     f"{r.seconds:.0f} | {notes} |")
    return lines


def _includes(runs: dict[str, StudyRun]) -> list[tuple[str, str]]:
    out = []
    for r in runs.values():
        for inc in r.entry.get("include", []):
            p = r.out / inc
            text = p.read_text() if p.is_file() else f"*Not made:* {r.reason or 'the study wrote no ' + inc}"
            # the study's own headings sit below the report's
            out.append((f"{r.id}: {inc}", "\n".join("###" + ln if ln.startswith("# ") else ln for ln in text.splitlines())))
    return out


def machine(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The machine the studies ran on, for the report: cores, the CPU's model name (Linux's
    ``cpuinfo``, else ``platform``), the LLVM target numba compiles for and whether the host has
    AVX-512 (the kernels' speed depends on it, ``BENCHMARKS.md``)."""
    model = ""
    try:
        for line in cpuinfo.read_text(errors="replace").splitlines():
            if line.lower().startswith("model name") and ":" in line:
                model = " ".join(line.split(":", 1)[1].split())
                break
    except OSError:
        pass
    model = model or platform.processor() or platform.machine()
    try:
        import llvmlite.binding as ll
        target = ll.get_host_cpu_name()
        wide = "AVX-512" if "+avx512f" in ll.get_host_cpu_features().flatten().split(",") else "no AVX-512"
        isa = f", LLVM target {target}, {wide}"
    except (ImportError, RuntimeError):
        isa = ""
    return f"{os.cpu_count()} cores ({model}{isa})"


def write_report(runs: dict[str, StudyRun], dest: Path, quick: bool, wall_s: float) -> tuple[Path, Path]:
    """``report.md`` (figures copied beside it) and the self-contained ``report.html``."""
    dest = Path(dest)
    fig_dir = dest / "figures"
    reps = _table_reports(runs)
    figs = collect_figures(runs)
    head = [f"# hevdp reproduction of the thesis, chapter 6{' (QUICK MODE)' if quick else ''}", "",
            (f"**Quick mode:** coarse grids and fewer sweep points (`hevdp reproduce --quick`); the values below "
             f"check that every study runs, they are **not** the reproduction. Run `make reproduce` for it." if quick
             else "Full run (`make reproduce`): the scenario files of `configs/` as they are."), "",
            f"Wall time {wall_s:.0f} s on {machine()}; studies resumed from finished cases where unchanged "
            f"(each study's own time: the table below).", "",
            "Thesis values: `hevdp/studies/thesis_values.yaml` (read by hand from the thesis; `[withheld]`: the project's "
            "copy withholds the value, ours is shown, nothing is guessed). Reasons for deviations above 2 % are quoted "
            "from the documents named.", ""]
    md = head + ["## Studies", "", *_study_lines(runs), "", "## Tables: overview", "", *_summary_lines(reps), "",
                 "## Tables", ""]
    for rep in reps:
        md += _md_table(rep)
    for title, text in _includes(runs):
        md += [f"### {title}", "", text, ""]
    md += ["## Figures", ""]
    if fig_dir.exists():
        shutil.rmtree(fig_dir)
    fig_dir.mkdir(parents=True, exist_ok=True)
    for f in figs:
        label = f"Fig. {f.number}" if f.number[0].isdigit() or f.number[0] == "C" else f.number
        if f.path is None:
            md += [f"**{label}** ({f.caption}): *not made*: {f.missing}", ""]
            continue
        name = f"{f.study}__{f.path.name}"
        shutil.copyfile(f.path, fig_dir / name)
        md += [f"**{label}**: {f.caption} ({f.study})", "", f"![{label}](figures/{name})", ""]
    md_path = write_text_atomic(dest / "report.md", "\n".join(md) + "\n")
    html_path = write_text_atomic(dest / "report.html", _html(head, runs, reps, figs))
    return md_path, html_path


_CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1em;font-size:0.9em}th,td{border:1px solid #ccc;padding:2px 6px}
th{background:#f2f2f2}td.num{text-align:right;font-variant-numeric:tabular-nums}tr.big td{background:#fff4e5}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #eee}.missing{color:#a00}
.note{color:#555;font-size:0.9em}code{background:#f5f5f5}"""


def _esc(s) -> str:
    return html.escape(str(s))


def _html_md_table(lines: list[str]) -> str:
    """A pipe table of our own Markdown (no escaping inside cells) as HTML."""
    rows = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in lines if ln.startswith("|")]
    if len(rows) < 2:
        return ""
    out = ["<table><tr>" + "".join(f"<th>{_esc(c)}</th>" for c in rows[0]) + "</tr>"]
    out += ["<tr>" + "".join(f"<td>{_esc(c.strip('`'))}</td>" for c in r) + "</tr>" for r in rows[2:]]
    return "\n".join(out) + "</table>"


def _data_uri(p: Path) -> str:
    mime = {".png": "image/png", ".svg": "image/svg+xml"}.get(p.suffix, "application/octet-stream")
    svg = p.with_suffix(".svg")
    if svg.is_file():
        p, mime = svg, "image/svg+xml"
    return f"data:{mime};base64,{base64.b64encode(p.read_bytes()).decode()}"


def _html(head: list[str], runs, reps, figs) -> str:
    b = [f"<!doctype html><html><head><meta charset='utf-8'><title>hevdp reproduction</title><style>{_CSS}</style></head><body>"]
    b.append(f"<h1>{_esc(head[0].lstrip('# '))}</h1>")
    b += [f"<p>{_esc(p).replace('**', '')}</p>" for p in head[1:] if p]
    b += ["<h2>Studies</h2>", _html_md_table(_study_lines(runs)), "<h2>Tables: overview</h2>",
          _html_md_table(_summary_lines(reps)), "<h2>Tables</h2>"]
    for rep in reps:
        b.append(f"<h3 id='table-{_esc(rep.number)}'>Table {_esc(rep.number)}: {_esc(rep.title)}</h3>"
                 f"<p class='note'>Thesis section {_esc(rep.section)}.</p>")
        if rep.missing:
            b.append(f"<p class='missing'><b>Not made:</b> {_esc(rep.missing)}</p>")
        if rep.rows:
            b.append("<table><tr><th>case</th><th>quantity</th><th>thesis</th><th>ours</th><th>deviation</th>"
                     "<th>reason (&gt; 2 %)</th></tr>")
            for r in rep.rows:
                why, ref = _reason(rep, r)
                cls = " class='big'" if why else ""
                b.append(f"<tr{cls}><td>{_esc(r.keys)}</td><td>{_esc(r.quantity)}</td><td class='num'>{_esc(_fmt(r.thesis))}</td>"
                         f"<td class='num'>{_esc(_fmt(r.ours))}</td><td class='num'>{_esc(_dev(r))}</td>"
                         f"<td>{_esc(why)}{f' (<code>{_esc(ref)}</code>)' if ref else ''}</td></tr>")
            b.append("</table>")
        if rep.notes:
            b.append("<ul class='note'>" + "".join(f"<li>{_esc(n)}</li>" for n in rep.notes) + "</ul>")
    for title, text in _includes(runs):
        b.append(f"<h3>{_esc(title)}</h3>")
        block: list[str] = []
        for ln in text.splitlines() + [""]:   # pipe tables as tables, other lines as paragraphs
            if ln.startswith("|"):
                block.append(ln)
                continue
            if block:
                b.append(_html_md_table(block))
                block = []
            if ln.strip():
                b.append(f"<p class='note'>{_esc(ln.lstrip('#').strip())}</p>")
    b.append("<h2>Figures</h2>")
    for f in figs:
        label = f"Fig. {f.number}" if f.number[0].isdigit() or f.number[0] == "C" else f.number
        if f.path is None:
            b.append(f"<p class='missing'><b>{_esc(label)}</b> ({_esc(f.caption)}): not made: {_esc(f.missing)}</p>")
            continue
        b.append(f"<figure><img alt='{_esc(label)}' src='{_data_uri(f.path)}'><figcaption><b>{_esc(label)}</b>: "
                 f"{_esc(f.caption)} ({_esc(f.study)})</figcaption></figure>")
    b.append("</body></html>")
    return "\n".join(b) + "\n"


def reproduce(root: Path = Path("results"), quick: bool = False, only: list[str] | None = None, jobs: int | None = None,
              progress=lambda m, f: None, log=print) -> tuple[Path, Path]:
    """Run the studies and write the report: ``<root>/report/`` (quick: ``<root>/quick/report/``,
    the quick studies' outputs beside it, so that they never overwrite the full ones)."""
    t0 = time.perf_counter()
    base = Path(root) / "quick" if quick else Path(root)
    runs = run_studies(base, quick, only, jobs, progress, log)
    return write_report(runs, base / "report", quick, time.perf_counter() - t0)
