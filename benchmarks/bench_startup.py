"""Start-up cost: ``import granmix`` and ``granmix --help`` in fresh interpreters.

Run by hand:  python benchmarks/bench_startup.py

Prints the median and best wall time of 7 fresh processes each, beside a bare
``python -c pass`` measured in the same run (the interpreter's own start-up).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

from _common import header

CASES = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "import granmix": [sys.executable, "-c", "import granmix"],
    "granmix --help": [sys.executable, "-m", "granmix.cli", "--help"],
    "import granmix; gm.simulate": [
        sys.executable,
        "-c",
        "import granmix as gm; gm.simulate(gm.Parameters())",
    ],
}


def _times(cmd: list[str], n: int = 7) -> list[float]:
    out = []
    for _ in range(n):
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        out.append(time.perf_counter() - start)
    return out


def main() -> None:
    header("start-up: fresh interpreters, 7 each")
    base = None
    for label, cmd in CASES.items():
        t = _times(cmd)
        med = statistics.median(t)
        base = base if base is not None else med
        print(f"{label:32s} median {med:6.3f} s  best {min(t):6.3f} s  (x{med / base:5.1f} bare)")


if __name__ == "__main__":
    main()
