"""Junk-rejection benchmark: each reader on 200 MB files of junk, timed, with the peak memory of the reading
process (ru_maxrss of a fresh subprocess per file, so earlier reads do not count).

    PYTHONPATH=. python scripts/junk_bench.py [--mb 200] [--dir /tmp]

Prints one line per (reader, junk kind): seconds, peak RSS in MB, the first 100 characters of the error.
Not a unit test: it writes 200 MB files.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
from pathlib import Path
from tests.fuzz.harness import LAYOUT, data_cfg
from pairint.data.readers import get_reader
from pairint.data.schema import DataError
reader, root = sys.argv[1], Path(sys.argv[2])
cfg = data_cfg(reader, root)
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
try:
    get_reader(reader).read_scenes(root, [LAYOUT[reader][2]], cfg)
    outcome = "READ (no error)"
except DataError as exc:
    outcome = str(exc).replace(str(root), "ROOT")[:100]
dt = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"s": dt, "peak_mb": peak / 1024, "growth_mb": (peak - base) / 1024, "outcome": outcome}))
"""


def junk(kind: str, n: int, path: Path) -> None:
    """Write n bytes of one kind of junk, in 1 MB blocks."""
    block = {
        "random": lambda: os.urandom(1 << 20),
        "text": lambda: (b"lorem ipsum dolor sit amet\n" * 40000)[: 1 << 20],
        "one-line": lambda: b"1," * (1 << 19),
        "markup-free": lambda: (b"lorem ipsum dolor sit amet " * 40000)[: 1 << 20],
    }[kind]
    with open(path, "wb") as f:
        if kind == "one-line" and path.suffix == ".xml":
            f.write(b'<dataset name="')
        written = 0
        while written < n:
            f.write(block())
            written += 1 << 20


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mb", type=int, default=200)
    ap.add_argument("--dir", default=tempfile.gettempdir())
    args = ap.parse_args()
    from tests.fuzz.harness import LAYOUT

    repo = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(repo)}
    for reader in ("cvml", "jrdb", "mot", "social_cad"):
        for kind in ("random", "text", "one-line", "markup-free"):
            with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
                path = Path(tmp) / LAYOUT[reader][1]
                path.parent.mkdir(parents=True, exist_ok=True)
                junk(kind, args.mb << 20, path)
                out = subprocess.run([sys.executable, "-c", CHILD, reader, tmp], capture_output=True, text=True,
                                     env=env, timeout=600)
                if out.returncode:
                    print(f"{reader:10s} {kind:12s} FAILED: {out.stderr[-300:]}")
                    continue
                r = json.loads(out.stdout.strip().splitlines()[-1])
                print(f"{reader:10s} {kind:12s} {path.stat().st_size / 2**20:6.0f} MB  {r['s']:7.3f} s  "
                      f"peak {r['peak_mb']:6.0f} MB (+{r['growth_mb']:.0f})  {r['outcome']}")


if __name__ == "__main__":
    main()
