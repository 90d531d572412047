"""Results metafile (as mmaction2's): one entry per configuration with its config, params, FLOPs, measured
FPS, metrics and MLflow run. The README's results table is rendered from it, so numbers never drift from runs.

    python -m pairint.results          # re-render the README table from results/metafile.yaml
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import yaml

from pairint.io import atomic_write_text

START, END = "<!-- results:start -->", "<!-- results:end -->"


@dataclass
class Entry:
    name: str
    config: str
    params: int
    flops: int
    metrics: dict
    split: str
    mlflow_run: str
    command: str
    fps: float | None = None
    notes: str = ""
    extra: dict = field(default_factory=dict)


def read_metafile(path: Path) -> list[dict]:
    path = Path(path)
    if not path.exists():
        return []
    data = yaml.safe_load(path.read_text()) or {}
    return list(data.get("models", []))


def update_metafile(path: Path, entries: list[Entry]) -> None:
    """Insert or replace entries by name, keep the others, write atomically."""
    current = {e["name"]: e for e in read_metafile(path)}
    for e in entries:
        current[e.name] = asdict(e)
    atomic_write_text(Path(path), yaml.safe_dump({"models": list(current.values())}, sort_keys=False))


def results_table(entries: list[dict]) -> str:
    head = "| model | split | params | FLOPs/pair | FPS | metrics | MLflow run | command |\n|---|---|---|---|---|---|---|---|\n"
    rows = []
    for e in entries:
        metrics = ", ".join(f"{k} {v}" for k, v in e["metrics"].items())
        fps = f"{e['fps']:.0f}" if e.get("fps") else "–"
        rows.append(f"| {e['name']} | {e['split']} | {e['params']:,} | {e['flops']:,} | {fps} | {metrics} | "
                    f"`{e['mlflow_run']}` | `{e['command']}` |")
    return head + "\n".join(rows) + "\n"


def render_readme(readme: Path, metafile: Path) -> None:
    text = Path(readme).read_text()
    if START not in text or END not in text:
        raise ValueError(f"{readme}: no {START} ... {END} markers to render the results table into")
    before, rest = text.split(START, 1)
    _, after = rest.split(END, 1)
    table = results_table(read_metafile(metafile))
    atomic_write_text(Path(readme), f"{before}{START}\n{table}{END}{after}")


if __name__ == "__main__":
    root = Path(__file__).resolve().parents[1]
    render_readme(root / "README.md", root / "results" / "metafile.yaml")
