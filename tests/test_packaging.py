"""The wheel: built from the package folders, it carries every module and data file (the FMU's C sources and the
vendored FMI headers among them), PEP 639 licence metadata, pyproject's version, and builds without warnings.

(.ci/run goes further: it installs the wheel into a fresh virtual environment outside the checkout and runs
`stiffmill plan` and `stiffmill fmu` from there.)
"""
from __future__ import annotations

import email
import os
import re
import shutil
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# pyproject's package-dir: folder -> package
PACKAGES = {"core": "stiffmill.core", "aml": "stiffmill.aml", "plugin": "stiffmill.plugin",
            "adapters": "stiffmill.adapters", "fmu": "stiffmill.fmu"}
FMU_FILES = {"compliance_model.c", "compliance_model.h", "fmi2_glue.c", "fmi3_glue.c",
             "include/fmi2Functions.h", "include/fmi2FunctionTypes.h", "include/fmi2TypesPlatform.h",
             "include/fmi3Functions.h", "include/fmi3FunctionTypes.h", "include/fmi3PlatformTypes.h",
             "include/README.md", "include/LICENSE.txt"}


def _project_files() -> list[str]:
    """The files of the package folders: git's list in a checkout (what CI builds), else the folders' files."""
    git = shutil.which("git")
    if git and (REPO / ".git").exists():
        r = subprocess.run([git, "ls-files", "--cached", "--others", "--exclude-standard", "--", *PACKAGES],
                           cwd=REPO, capture_output=True, text=True, check=True)
        files = r.stdout.splitlines()
    else:
        files = [p.relative_to(REPO).as_posix() for d in PACKAGES for p in (REPO / d).rglob("*") if p.is_file()]
    return sorted(f for f in files if "__pycache__" not in f and (REPO / f).is_file())


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """Build the wheel with pip (build isolation: the setuptools that pyproject requires) from a copy of the
    package folders, so that the checkout gets no build/ folder and no stale file of one gets in."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for f in ["pyproject.toml", "README.md", "LICENSE", *_project_files()]:
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / f, src / f)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet",
                        "-w", str(tmp / "dist"), str(src)], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    (whl,) = (tmp / "dist").glob("stiffmill-*.whl")
    return whl, r.stdout + r.stderr


def test_the_wheel_has_every_module_and_data_file(wheel):
    whl, _ = wheel
    names = set(zipfile.ZipFile(whl).namelist())
    expected = set()
    for f in _project_files():
        folder, rest = f.split("/", 1)
        expected.add(PACKAGES[folder].replace(".", "/") + "/" + rest)
    missing = sorted(expected - names)
    assert not missing, f"not in the wheel (add them to [tool.setuptools] package-data or packages): {missing}"
    assert {f"stiffmill/fmu/{f}" for f in FMU_FILES} <= names
    assert "stiffmill/adapters/robots/kuka_kr270_r2700_ultra/resource.json" in names
    # nothing from outside the package folders (tests, benchmarks, examples) and no bare top-level package
    assert all(n.startswith(("stiffmill/", "stiffmill-")) for n in names), sorted(names)


def test_the_wheel_metadata_is_pyprojects(wheel):
    whl, _ = wheel
    with zipfile.ZipFile(whl) as zf:
        (meta_name,) = [n for n in zf.namelist() if n.endswith(".dist-info/METADATA")]
        meta = email.message_from_bytes(zf.read(meta_name))
        dist_info = meta_name.rsplit("/", 1)[0]
        licences = [n for n in zf.namelist() if n.startswith(f"{dist_info}/licenses/")]
        assert zf.read(f"{dist_info}/licenses/fmu/include/LICENSE.txt") == (REPO / "fmu/include/LICENSE.txt").read_bytes()
        assert zf.read(f"{dist_info}/licenses/LICENSE") == (REPO / "LICENSE").read_bytes()
    version = re.search(r'(?m)^version\s*=\s*"([^"]+)"', (REPO / "pyproject.toml").read_text()).group(1)
    assert meta["Version"] == version == metadata.version("stiffmill")  # and what the installed package reports
    assert tuple(map(int, meta["Metadata-Version"].split("."))) >= (2, 4)  # PEP 639
    assert meta["License-Expression"] == "Apache-2.0 AND BSD-2-Clause"
    assert meta.get_all("License-File") == ["LICENSE", "fmu/include/LICENSE.txt"] and licences
    assert meta["License"] is None  # the deprecated free-text field is gone


def test_the_wheel_builds_without_setuptools_warnings(wheel):
    _, output = wheel
    assert not re.search(r"Warning|Package would be ignored|deprecated", output), output
