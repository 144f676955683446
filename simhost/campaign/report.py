"""The campaign report: Markdown and HTML with matplotlib PNG plots, written from the results' rows.

Interface: :func:`write_report` ``(campaign, rows, out_dir, artifacts_dir) -> list[Path]`` writes
``out_dir/report.md``, ``out_dir/report.html`` and the plots ``outcome-matrix.png`` (fault class ×
actual outcome, each cell the number of runs, green where they met their expectation, red where not,
the expected outcome on each row's label), ``latency.png`` (detection latency, simulated s, per fault
class: every run as a dot over a box plot) and ``false-alarms.png`` (per scenario, the fraction of
nominal runs in which the flight software raised any fault). :func:`outcome_matrix_png` draws the first
alone (the README's picture). Failed, ERROR and TIMEOUT runs are listed with links to their artifacts.

A fault class is the scenario and the injected fault without its time and vehicle
(``mission_single gps:off:0``); a nominal run's class is ``SCENARIO nominal``.
"""
from __future__ import annotations

import html
import os
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any, Sequence



def _plt():
    """matplotlib's pyplot on the Agg backend (files only, never a window), imported when a plot is drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def fault_class(row: dict[str, Any]) -> str:
    case = row["case"]
    faults = case["faults"]
    if not faults:
        return f"{case['scenario']} nominal"
    f = faults[-1]
    return f"{case['scenario']} {f['unit']}:{f['type']}:{f['instance']}"


def expected_text(expect: dict[str, Any] | None) -> str:
    if expect is None:
        return "no expectation"
    if expect.get("nominal"):
        return "no fault" + (f", {expect['final_state']}" if expect.get("final_state") else "")
    parts = [expect.get("final_state") or "any phase"]
    if "detector" in expect:
        parts.append(expect["detector"] or "undetected")
    return " · ".join(parts)


def actual_text(row: dict[str, Any]) -> str:
    if row["outcome"] in ("ERROR", "TIMEOUT"):
        return row["outcome"]
    if not row["case"]["faults"]:
        return "no fault" if row["detector"] is None else f"false alarm · {row['detector']}"
    return f"{row['final_state']} · {row['detector'] or 'undetected'}"


def outcome_matrix_png(rows: Sequence[dict[str, Any]], path: str | Path, title: str = "") -> Path:
    """The outcome matrix plot (see the module docstring) at ``path``."""
    plt = _plt()
    classes = list(dict.fromkeys(fault_class(r) for r in rows))
    actuals = sorted({actual_text(r) for r in rows})
    cells: dict[tuple[int, int], list[bool]] = defaultdict(list)
    expected = {}
    for r in rows:
        i, j = classes.index(fault_class(r)), actuals.index(actual_text(r))
        cells[(i, j)].append(r["outcome"] == "PASS")
        expected.setdefault(fault_class(r), expected_text(r["expect"]))
    fig, ax = plt.subplots(figsize=(2.0 + 1.7 * len(actuals), 1.2 + 0.5 * len(classes)), dpi=110)
    for (i, j), passed in cells.items():
        frac = sum(passed) / len(passed)
        colour = (1.0 - frac * 0.75, 0.35 + 0.5 * frac, 0.35)        # red (none met) .. green (all met)
        ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, color=colour))
        ax.text(j, i, str(len(passed)), ha="center", va="center", fontsize=10, color="black")
    ax.set_xlim(-0.5, len(actuals) - 0.5)
    ax.set_ylim(len(classes) - 0.5, -0.5)
    ax.set_xticks(range(len(actuals)), actuals, rotation=25, ha="right", fontsize=8)
    ax.set_yticks(range(len(classes)), [f"{c}\nexpected: {expected[c]}" for c in classes], fontsize=8)
    ax.set_xlabel("actual outcome (final phase · first detector)")
    ax.set_title(title or "outcome matrix: runs per fault class, green = expectation met", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def _latency_png(rows: Sequence[dict[str, Any]], path: Path) -> Path | None:
    by_class: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        if r["case"]["faults"] and r["latency_s"] is not None:
            f = r["case"]["faults"][-1]
            by_class[f"{f['unit']}:{f['type']}"].append(r["latency_s"])
    if not by_class:
        return None
    names = sorted(by_class)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(2.0 + 1.2 * len(names), 3.2), dpi=110)
    ax.boxplot([by_class[n] for n in names], widths=0.5)
    for k, n in enumerate(names, start=1):
        ax.plot([k] * len(by_class[n]), by_class[n], "o", alpha=0.6, color="tab:blue", markersize=4)
    ax.set_xticks(range(1, len(names) + 1), names, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("detection latency (simulated s)")
    ax.set_title("detection latency per fault class", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def false_alarms(rows: Sequence[dict[str, Any]]) -> dict[str, tuple[int, int]]:
    """Per scenario: (nominal runs that raised a fault or did not finish, nominal runs)."""
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for r in rows:
        if not r["case"]["faults"]:
            cell = out[r["case"]["scenario"]]
            cell[0] += r["detector"] is not None or r["outcome"] in ("ERROR", "TIMEOUT")
            cell[1] += 1
    return {k: (v[0], v[1]) for k, v in out.items()}


def _false_alarm_png(rates: dict[str, tuple[int, int]], path: Path) -> Path | None:
    if not rates:
        return None
    names = sorted(rates)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(2.0 + 1.2 * len(names), 2.8), dpi=110)
    fracs = [rates[n][0] / rates[n][1] for n in names]
    ax.bar(names, fracs, color="tab:red")
    for k, n in enumerate(names):
        ax.text(k, fracs[k], f"{rates[n][0]}/{rates[n][1]}", ha="center", va="bottom", fontsize=9)
    ax.set_ylim(0, max(1.0, max(fracs) * 1.2))
    ax.set_ylabel("false-alarm rate (nominal runs)")
    ax.set_title("nominal runs that raised a fault", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def format_matrix(campaign, rows: Sequence[dict[str, Any]]) -> str:
    """The outcome matrix as text (what ``fsil campaign`` prints): one line per fault class, expected and
    actual outcome, then the false-alarm rate of the nominal runs."""
    matrix = Counter((fault_class(r), expected_text(r["expect"]), actual_text(r), r["outcome"]) for r in rows)
    w = max([len(c) for c, *_ in matrix] + [11])
    x = max([len(e) for _, e, *_ in matrix] + [8])
    a = max([len(t) for _, _, t, _ in matrix] + [6])
    lines = [f"{'fault class':<{w}}  {'expected':<{x}}  {'actual':<{a}}  {'outcome':<7}  runs"]
    lines += [f"{c:<{w}}  {e:<{x}}  {t:<{a}}  {o:<7}  {n}" for (c, e, t, o), n in sorted(matrix.items())]
    for s, (k, n) in sorted(false_alarms(rows).items()):
        lines.append(f"false alarms, {s}: {k}/{n} nominal runs ({k / n:.1%})")
    return "\n".join(lines)


def write_report(campaign, rows: Sequence[dict[str, Any]], out_dir: str | Path,
                 artifacts_dir: str | Path | None) -> list[Path]:
    """report.md, report.html and their plots in ``out_dir`` (see the module docstring)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plots = [outcome_matrix_png(rows, out / "outcome-matrix.png", f"{campaign.name}: outcome matrix "
                                                                    "(runs per cell; green = expectation met)")]
    plots.append(_latency_png(rows, out / "latency.png"))
    rates = false_alarms(rows)
    plots.append(_false_alarm_png(rates, out / "false-alarms.png"))
    plots = [p for p in plots if p is not None]
    counts = Counter(r["outcome"] for r in rows)
    matrix = Counter((fault_class(r), expected_text(r["expect"]), actual_text(r), r["outcome"]) for r in rows)
    bad = [r for r in rows if r["outcome"] != "PASS"]

    def link(r: dict[str, Any]) -> list[tuple[str, str]]:
        if artifacts_dir is None:
            return []
        return [(a, os.path.relpath(Path(artifacts_dir) / a, out)) for a in r["artifacts"]]

    md = [f"# Campaign {campaign.name}", "", campaign.description, "",
          f"{len(rows)} runs: " + ", ".join(f"{o} {counts.get(o, 0)}" for o in ("PASS", "FAIL", "ERROR", "TIMEOUT")), ""]
    md += [f"![{p.stem}]({p.name})" for p in plots] + [""]
    md += ["## Outcome matrix", "", "| fault class | expected | actual | outcome | runs |", "|---|---|---|---|---|"]
    md += [f"| {c} | {e} | {a} | {o} | {n} |" for (c, e, a, o), n in sorted(matrix.items())]
    md += ["", "## False alarms (nominal runs)", ""]
    md += [f"- {s}: {k}/{n} ({k / n:.1%})" for s, (k, n) in sorted(rates.items())] or ["- no nominal runs"]
    md += ["", "## Runs that did not meet their expectation", ""]
    for r in bad:
        links = ", ".join(f"[{a}]({href})" for a, href in link(r)) or "no artifacts"
        md.append(f"- **{r['outcome']}** `{r['name']}`: {'; '.join(r['failures'])} ({links})")
    if not bad:
        md.append("- none")
    (out / "report.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    (out / "report.html").write_text(_html(campaign, rows, counts, plots, matrix, rates, bad, link), encoding="utf-8")
    return [out / "report.md", out / "report.html", *plots]


def _html(campaign, rows, counts, plots, matrix, rates, bad, link) -> str:
    e = html.escape
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>fsil campaign {e(campaign.name)}</title>"
             "<style>body{font-family:sans-serif;max-width:70em;margin:1em auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:2px 6px}.FAIL,.ERROR,.TIMEOUT{color:#b00}.PASS{color:#070}"
             "</style></head><body>",
             f"<h1>Campaign {e(campaign.name)}</h1><p>{e(campaign.description)}</p>",
             "<p>" + f"{len(rows)} runs: " + ", ".join(f"<span class='{o}'>{o} {counts.get(o, 0)}</span>"
                                                     for o in ("PASS", "FAIL", "ERROR", "TIMEOUT")) + "</p>"]
    parts += [f"<p><img src='{e(p.name)}' alt='{e(p.stem)}'></p>" for p in plots]
    parts.append("<h2>Outcome matrix</h2><table><tr><th>fault class</th><th>expected</th><th>actual</th>"
                 "<th>outcome</th><th>runs</th></tr>")
    parts += [f"<tr><td>{e(c)}</td><td>{e(x)}</td><td>{e(a)}</td><td class='{o}'>{o}</td><td>{n}</td></tr>"
              for (c, x, a, o), n in sorted(matrix.items())]
    parts.append("</table><h2>False alarms (nominal runs)</h2><ul>")
    parts += [f"<li>{e(s)}: {k}/{n} ({k / n:.1%})</li>" for s, (k, n) in sorted(rates.items())] or ["<li>no nominal runs</li>"]
    parts.append("</ul><h2>Runs that did not meet their expectation</h2><ul>")
    for r in bad:
        links = ", ".join(f"<a href='{e(href)}'>{e(a)}</a>" for a, href in link(r)) or "no artifacts"
        parts.append(f"<li class='{r['outcome']}'><b>{r['outcome']}</b> <code>{e(r['name'])}</code>: "
                     f"{e('; '.join(r['failures']))} ({links})</li>")
    if not bad:
        parts.append("<li>none</li>")
    parts.append("</ul></body></html>\n")
    return "".join(parts)
