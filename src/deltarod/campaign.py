"""Validation campaigns: a YAML list of runs (trajectory x parameter set), each reported, with an index page."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import yaml
from tqdm import tqdm

from . import files, params as params_mod, report
from .errors import DeltarodError
from .trajectories import STANDARD_NAMES


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: a trajectory (standard name, static:X,Y,Z or CSV path) and parameters (preset or YAML)."""

    trajectory: str
    params: str

    @property
    def slug(self) -> str:
        return f"{Path(self.trajectory).stem if self.trajectory not in STANDARD_NAMES else self.trajectory}_{Path(self.params).stem}".replace(":", "-").replace(",", "_")


def load(path: str | Path) -> tuple[list[RunSpec], str]:
    """Runs of a campaign file and its text (part of the reports' input hash)."""
    path = Path(path)
    try:
        text = path.read_text()
        doc = yaml.safe_load(text)
    except OSError as exc:
        raise DeltarodError(f"cannot read campaign {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise DeltarodError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("runs"), list) or not doc["runs"]:
        raise DeltarodError(f"{path}: expected a mapping with a non-empty list 'runs' of {{trajectory, params}}")
    runs = []
    for k, entry in enumerate(doc["runs"]):
        if not isinstance(entry, dict) or "trajectory" not in entry:
            raise DeltarodError(f"{path}: run {k} needs a 'trajectory' (and optionally 'params')")
        trajs = entry["trajectory"] if isinstance(entry["trajectory"], list) else [entry["trajectory"]]
        psets = entry.get("params", "paper")
        psets = psets if isinstance(psets, list) else [psets]
        runs += [RunSpec(str(t), str(p)) for t in trajs for p in psets]
    return runs, text


def run_many(specs: list[RunSpec], out_dir: str | Path, command: str = "", extra_hash: str = "",
             progress: bool = True, load_trajectory=None) -> list[dict]:
    """Run and write each spec into ``out_dir/<trajectory>_<params>/``, then the index; return the metrics."""
    from .trajectories import resolve

    load_trajectory = load_trajectory or resolve
    out_dir = Path(out_dir)
    results = []
    bar = tqdm(specs, desc="validation runs", unit="run", disable=not progress, leave=False)
    for spec in bar:
        bar.set_postfix_str(spec.slug)
        prm = params_mod.resolve(spec.params)
        traj = load_trajectory(spec.trajectory)
        r = report.run(prm, spec.params, traj, command=command, extra_hash=extra_hash)
        report.write(r, out_dir / spec.slug, links={"index of this campaign": "../index.html"})
        results.append(r.metrics)
    write_index(out_dir, [s.slug for s in specs], results, command)
    return results


def write_index(out_dir: Path, slugs: list[str], results: list[dict], command: str) -> None:
    """``index.md`` and ``index.html`` linking each run, with its headline and check status."""
    rows = []
    for slug, m in zip(slugs, results):
        h = m["headline"]
        rows.append((slug, m["run"]["trajectory"], m["run"]["params"], "PASS" if m["checks_passed"] else "FAIL",
                     f"{h['paper_max_error']:.3f} N·m (leg {h['worst_leg']}, {100 * h['paper_max_error_relative']:.1f} %)",
                     h["main_cause"], f"{h['all_switches_max_error']:.1e} N·m"))
    head = ["trajectory", "params", "reference checks", "paper model's largest error", "main cause (ladder)", "all four switches"]
    md = ["# deltarod validation campaign", "", f"Command: `{command}`", "",
          "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    md += [f"| [{r[1]}]({r[0]}/report.md) | {r[2]} | {r[3]} | {r[4]} | `{r[5]}` | {r[6]} |" for r in rows]
    files.write_text_atomic(out_dir / "index.md", "\n".join(md) + "\n")
    trs = "".join(f"<tr><td><a href='{r[0]}/report.html'>{r[1]}</a></td>" + "".join(f"<td>{c}</td>" for c in r[2:]) + "</tr>" for r in rows)
    page = ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>deltarod validation campaign</title>"
            "<style>body{font-family:system-ui,sans-serif;margin:2em}td,th{border:1px solid #ccc;padding:4px 8px}"
            "table{border-collapse:collapse}</style></head><body><h1>deltarod validation campaign</h1>"
            f"<p>Command: <code>{command}</code></p><table><tr>" + "".join(f"<th>{h}</th>" for h in head) + f"</tr>{trs}</table></body></html>\n")
    files.write_text_atomic(out_dir / "index.html", page)
    files.write_text_atomic(out_dir / "index.json", json.dumps([{"run": s, **{"headline": m["headline"], "checks_passed": m["checks_passed"],
                                                                               "inputs_hash": m["run"]["inputs_hash"]}} for s, m in zip(slugs, results)], indent=1) + "\n")
