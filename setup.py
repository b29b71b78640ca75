"""Build step of the wheel: a copy of the top-level ``configs/`` and ``cycles/`` goes into the
package as data (``hevdp/_bundled/``), so an installed hevdp finds the reference vehicle, the
scenarios and the bundled cycles from any folder (``hevdp/resources.py``). The checkout keeps
its files where users edit them; an editable install reads them there. All metadata is in
pyproject.toml."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
BUNDLED = {"configs": ("*.yaml", "vehicles/*.yaml"), "cycles": ("*.csv", "*.md")}
NOT_REDISTRIBUTED = ("orange_county",)   # cycles/PROVENANCE.md: supplied by the user, never shipped


class BuildPyWithBundledData(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        dest = Path(self.build_lib) / "hevdp" / "_bundled"
        for folder, patterns in BUNDLED.items():
            for pattern in patterns:
                for src in sorted((ROOT / folder).glob(pattern)):
                    if src.name.startswith(NOT_REDISTRIBUTED):
                        continue
                    target = dest / folder / src.relative_to(ROOT / folder)
                    target.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(src, target)


setup(cmdclass={"build_py": BuildPyWithBundledData})
