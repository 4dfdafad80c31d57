"""The build's one addition to pyproject.toml: the shipped libraries, configs and
scenarios travel in the wheel.

The repository keeps them at its top level (``libraries/``, ``configs/``).  The
build copies them into the built package as ``funnelkit/_shipped/``, where
:mod:`funnelkit.library.shipped` finds them, so the repository holds one copy and the
wheel's is made from it.  An editable install reads them in place.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
#: Kept equal to funnelkit.library.shipped.SHIPPED_FILES (tests/test_shipped.py checks it).
SHIPPED_FILES = (("libraries", "*.h5"), ("configs", "*.yaml"), ("configs/scenarios", "*.json"))


class BuildPyWithShippedFiles(build_py):
    """build_py, then copy the shipped files into ``funnelkit/_shipped`` of the build."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        target = Path(self.build_lib) / "funnelkit" / "_shipped"
        shutil.rmtree(target, ignore_errors=True)  # no stale file from an earlier build
        for folder, pattern in SHIPPED_FILES:
            for source in sorted((ROOT / folder).glob(pattern)):
                if source.is_file():
                    destination = target / folder / source.name
                    destination.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(source, destination)


setup(cmdclass={"build_py": BuildPyWithShippedFiles})
