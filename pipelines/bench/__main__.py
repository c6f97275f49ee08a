"""Run the speed benchmarks and write their figures as JSON (``make bench``)."""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

from threadpoolctl import threadpool_limits

from pipelines.allocator import retain_freed_memory
from pipelines.bench import SECTIONS
from pipelines.versions import blas_architecture, simd_extensions


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipelines.bench", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("reports/bench.json"))
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (for tests)")
    parser.add_argument("--only", nargs="*", choices=SECTIONS, help="run only these sections")
    args = parser.parse_args(argv)

    # as every pipeline job runs (pipelines.run); the section "allocator" measures both settings
    retained = retain_freed_memory()
    figures: dict[str, Any] = {
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "retain_freed_memory": retained,
            # which kernels the figures measured: numpy's BLAS, and its SIMD loops (float64
            # tanh, most of a network's forward pass, is vectorised only with AVX-512)
            "blas": blas_architecture(),
            "simd": simd_extensions(),
        },
        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    for name in args.only or SECTIONS:
        module_name = f"pipelines.bench.{name}"
        if importlib.util.find_spec(module_name) is None:
            continue
        module = importlib.import_module(module_name)
        print(f"bench: {name} ...", file=sys.stderr, flush=True)
        with threadpool_limits(limits=1):
            figures[name] = module.run(quick=args.quick)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(figures, indent=2) + "\n")
    print(json.dumps(figures, indent=2))
    print(f"bench: figures written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
