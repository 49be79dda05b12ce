"""Only to ship docs/*.md inside the package (``fossph docs case-format`` in a built wheel); the
project's metadata is in pyproject.toml."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


class BuildWithDocs(build_py):
    """``build_py`` that also copies ``docs/*.md`` to ``fossph/docs/`` in the build tree."""

    def run(self):
        super().run()
        target = Path(self.build_lib) / "fossph" / "docs"
        target.mkdir(parents=True, exist_ok=True)
        for doc in sorted((HERE / "docs").glob("*.md")):
            shutil.copy2(doc, target / doc.name)


setup(cmdclass={"build_py": BuildWithDocs})
