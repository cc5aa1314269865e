"""What machine a benchmark ran on (printed at the top of every benchmark)."""

from __future__ import annotations

import os
import platform


def describe() -> str:
    """CPU model, core count and OS, e.g. for the benchmark header."""
    model = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"
