"""A fresh virtual environment that sees this one's packages, for installing plug-in packages in tests.

``python -m venv --system-site-packages`` would expose the base interpreter's
packages, not this environment's (eaauvs among them, installed editable), so
the new environment instead gets a ``.pth`` file that adds this environment's
site-packages after its own, with their ``.pth`` files (the editable finder
of eaauvs). Nothing is downloaded: pip, setuptools and wheel come from here,
and a package is installed with ``--no-deps --no-build-isolation --no-index``
into the new environment's own site-packages, where its entry points are
found.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Venv:
    root: Path

    @property
    def python(self) -> Path:
        return self.root / ("Scripts/python.exe" if os.name == "nt" else "bin/python")

    def env(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
        env.update(PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_NO_INPUT="1", PYTHONDONTWRITEBYTECODE="1")
        return env

    def run(self, *args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        """``python ARGS`` in this environment, its output captured."""
        return subprocess.run([str(self.python), *args], capture_output=True, text=True, timeout=timeout,
                              cwd=cwd, env=self.env(), stdin=subprocess.DEVNULL)

    def install(self, package: Path) -> None:
        """``pip install -e PACKAGE`` offline; an assertion error with pip's output if it fails."""
        proc = self.run("-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index", "-e",
                        str(package))
        assert proc.returncode == 0, f"pip install -e {package} failed:\n{proc.stdout}\n{proc.stderr}"


def make_venv(root: Path) -> Venv:
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root)], check=True, capture_output=True,
                   timeout=120)
    venv = Venv(root)
    site = venv.run("-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").stdout.strip()
    parents = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    lines = "".join(f"import site; site.addsitedir({p!r})\n" for p in parents)
    (Path(site) / "zz_parent_environment.pth").write_text(lines)
    return venv
