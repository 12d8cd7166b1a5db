"""What the benchmark scripts record about the machine they ran on."""

from __future__ import annotations

import os
import platform


def machine_info() -> dict:
    """CPU model, logical and usable CPUs, cores per socket and the platform string."""
    model = "unknown"
    cores_per_socket = None
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                key = key.strip()
                if key == "model name" and model == "unknown":
                    model = value.strip()
                elif key == "cpu cores" and cores_per_socket is None:
                    cores_per_socket = value.strip()
    except OSError:
        model = platform.processor() or "unknown"
    logical = os.cpu_count()
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = logical
    return {"cpu_model": model, "logical_cpus": logical, "usable_cpus": usable,
            "cores_per_socket": cores_per_socket, "platform": platform.platform()}
