"""Build hook: the repository's top-level ``tables/`` and ``problems/`` become package data
``spin_ocp/tables/`` and ``spin_ocp/problems/``.

``tables/`` stays the single source of truth in the repository (no second committed copy): the
wheel's ``build_py`` step copies it into the built package, where
:func:`spin_ocp.aircraft.shipped_tables_dir` finds it through ``importlib.resources``. The sdist
carries ``tables/`` itself (MANIFEST.in), so a wheel built from the sdist gets the same data.
Editable installs (``pip install -e .``) read the repository's ``tables/`` directly.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


class build_py_with_tables(build_py):
    """``build_py`` that also copies ``tables/`` and ``problems/`` into ``<build>/spin_ocp/``."""

    def run(self):
        super().run()
        if self.editable_mode:  # editable installs read the repository's tables/ in place
            return
        if not (HERE / "tables" / "wamira_like" / "aircraft.toml").is_file():
            raise FileNotFoundError(f"{HERE / 'tables'}: the shipped aircraft tables are missing; "
                                    "build from a clone or an sdist")
        for name in ("tables", "problems"):
            dst = Path(self.build_lib) / "spin_ocp" / name
            if dst.exists():
                shutil.rmtree(dst)
            shutil.copytree(HERE / name, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


setup(cmdclass={"build_py": build_py_with_tables})
