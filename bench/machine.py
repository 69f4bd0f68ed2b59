"""The machine a benchmark ran on, shared by every script under bench/."""

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo, else what platform knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict:
    """Platform, CPU, core count, load average and the versions that matter to the timings."""
    import casadi
    import jsbsim
    import numpy
    import scipy

    return {"platform": platform.platform(), "machine": platform.machine(), "cpu_model": cpu_model(),
            "cpu_count": os.cpu_count(), "load_average_1_5_15": list(os.getloadavg()),
            "python": platform.python_version(), "casadi": casadi.__version__,
            "jsbsim": getattr(jsbsim, "__version__", "?"), "numpy": numpy.__version__, "scipy": scipy.__version__}


def machine_line() -> str:
    """One line describing the machine and versions."""
    m = machine_info()
    return (f"{m['cpu_model']}, {m['cpu_count']} cpus, {m['platform']}, Python {m['python']}, "
            f"casadi {m['casadi']}, jsbsim {m['jsbsim']}")
