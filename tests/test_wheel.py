"""funnelkit from a built wheel, in a fresh virtual environment outside the
repository: ``funnelkit fly --forest seed42``, ``funnelkit inspect plane2d`` and
the README's API example run from a temporary directory, read nothing from the
checkout, and find the shipped files inside the installed package, equal to the
repository's.

The wheel is built from a copy of the checkout (the build writes ``build/``
and ``*.egg-info`` where it runs), which is deleted before anything is run.
The dependencies come from PyPI, or from pip's cache once ``make`` has
installed them: about a minute then (``make test`` runs this test; ``pytest
-m 'not slow'`` skips it).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from funnelkit.library.shipped import shipped_files

ROOT = Path(__file__).resolve().parents[1]
#: What the copy of the checkout that the wheel is built from leaves out.
NOT_COPIED = (".git", ".venv", "runs", "build", "dist", "*.egg-info", "__pycache__",
              ".pytest_cache", ".hypothesis", ".ruff_cache", "_shipped", "*.ckpt")
#: Seconds a pip step or a command may take.
PIP_TIMEOUT_S = 900
RUN_TIMEOUT_S = 300

#: Run the console script ``sys.argv[1]`` (or ``-c CODE``) with every open, listing
#: and glob of a path in the checkout stopping the process with exit code 97.
GUARD = """
import os, runpy, sys
CHECKOUT = os.path.realpath(os.environ["FUNNELKIT_CHECKOUT"])
EVENTS = {"open", "os.listdir", "os.scandir", "glob.glob", "os.chdir"}
def _hook(event, args):
    if event in EVENTS and args and isinstance(args[0], (str, bytes, os.PathLike)):
        path = os.path.realpath(os.path.join(os.getcwd(), os.fsdecode(args[0])))
        if path == CHECKOUT or path.startswith(CHECKOUT + os.sep):
            os.write(2, f"read from the checkout: {event} {path}\\n".encode())
            os._exit(97)
sys.addaudithook(_hook)
if sys.argv[1] == "-c":
    code, sys.argv = sys.argv[2], ["-c", *sys.argv[3:]]
    exec(compile(code, "<example>", "exec"), {"__name__": "__main__"})
else:
    script, sys.argv = sys.argv[1], sys.argv[1:]
    runpy.run_path(script, run_name="__main__")
"""


def _clean_env(**extra) -> dict:
    """The environment without anything that would put the checkout on the path."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV")}
    env.update(PYTHONNOUSERSITE="1", PIP_DISABLE_PIP_VERSION_CHECK="1", **extra)
    return env


def _run(args, cwd, timeout=RUN_TIMEOUT_S, **env):
    result = subprocess.run([str(a) for a in args], cwd=cwd, env=_clean_env(**env),
                            capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, (
        f"{' '.join(map(str, args))} exited {result.returncode}\n{result.stdout[-3000:]}\n"
        f"{result.stderr[-3000:]}")
    return result


def _readme_example() -> str:
    """The README's API example, changed only to load the library by name."""
    sys.path.insert(0, str(ROOT / "tests"))
    try:
        from test_api import readme_example
    finally:
        sys.path.remove(str(ROOT / "tests"))
    example = readme_example()
    assert 'funnelkit.load("plane2d")' in example, "the README's example should load by name"
    return example


def _copy_checkout(folder: Path) -> Path:
    shutil.copytree(ROOT, folder, ignore=shutil.ignore_patterns(*NOT_COPIED))
    return folder


def _new_venv(folder: Path) -> Path:
    _run([sys.executable, "-m", "venv", folder], cwd=folder.parent)
    return folder / "bin" / "python"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """``(venv python, its bin folder, a working folder)``, with the wheel installed."""
    base = tmp_path_factory.mktemp("wheel")
    source = _copy_checkout(base / "source")
    wheels = base / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", wheels, source],
         cwd=base, timeout=PIP_TIMEOUT_S)
    shutil.rmtree(source)  # nothing can be read from the copy any more
    (wheel,) = wheels.glob("funnelkit-*.whl")
    venv = base / "venv"
    python = _new_venv(venv)
    _run([python, "-m", "pip", "install", "-q", "--no-compile", wheel], cwd=base,
         timeout=PIP_TIMEOUT_S)
    work = base / "work"
    work.mkdir()
    (work / "guard.py").write_text(GUARD)
    return python, venv / "bin", work


def _guarded(installed, *args):
    """Run ``args`` (a console script of the venv and its arguments, or ``-c CODE``)
    under the checkout guard, from the working folder."""
    python, _, work = installed
    return _run([python, work / "guard.py", *args], cwd=work, FUNNELKIT_CHECKOUT=str(ROOT))


@pytest.mark.slow
def test_the_package_and_its_shipped_files_are_the_venvs(installed):
    python, _, work = installed
    venv = python.parent.parent.resolve()
    probe = textwrap.dedent("""
        import json, funnelkit
        from funnelkit.library.shipped import resolve_library, shipped_files, shipped_root
        print(json.dumps({"package": funnelkit.__file__, "root": str(shipped_root()),
                          "plane2d": str(resolve_library("plane2d")),
                          "files": {kind: {n: str(p) for n, p in shipped_files(kind).items()}
                                    for kind in ("library", "config", "scenario")}}))
    """)
    facts = json.loads(_guarded(installed, "-c", probe).stdout)
    for key in ("package", "root", "plane2d"):
        assert Path(facts[key]).resolve().is_relative_to(venv), facts[key]
    assert Path(facts["plane2d"]).name == "plane2d.h5"
    for kind, files in facts["files"].items():  # the wheel's copy is the repository's
        ours = shipped_files(kind)
        assert sorted(files) == sorted(ours) and ours, kind
        for name, path in files.items():
            assert _sha256(Path(path)) == _sha256(ours[name]), (kind, name)


@pytest.mark.slow
def test_fly_inspect_and_version_from_a_temporary_directory(installed):
    python, bin_dir, work = installed
    version = _run([bin_dir / "funnelkit", "--version"], cwd=work).stdout
    pyproject = re.search(r'^version = "(.+)"$', (ROOT / "pyproject.toml").read_text(), re.M)
    assert version.strip() == f"funnelkit {pyproject.group(1)}"
    inspect = _guarded(installed, bin_dir / "funnelkit", "inspect", "plane2d").stdout
    assert "of 121 ordered pairs composable" in inspect, inspect
    fly = _guarded(installed, bin_dir / "funnelkit", "fly", "--forest", "seed42", "--out", "run")
    assert fly.stdout.startswith("goal"), fly.stdout
    metrics = json.loads((work / "run" / "metrics.json").read_text())
    assert Path(metrics["library"]).resolve().is_relative_to(python.parent.parent.resolve())
    assert metrics["library_sha256"] == _sha256(ROOT / "libraries" / "plane2d.h5")
    assert (work / "run" / "flight.png").stat().st_size > 0
    listing = _guarded(installed, bin_dir / "funnelkit", "libraries").stdout
    assert all(name in listing for name in shipped_files("library"))


@pytest.mark.slow
def test_the_readme_api_example_from_a_temporary_directory(installed):
    result = _guarded(installed, "-c", _readme_example())
    assert "guaranteed" in result.stdout and result.stdout.count("flew ") == 3, result.stdout


@pytest.mark.slow
def test_an_editable_install_reads_the_checkouts_own_files(tmp_path):
    """``pip install -e .`` (what ``make`` does): the files are read in place, from
    the checkout the package is imported from."""
    source = _copy_checkout(tmp_path / "source")
    python = _new_venv(tmp_path / "venv")
    _run([python, "-m", "pip", "install", "-q", "--no-deps", "-e", source], cwd=tmp_path,
         timeout=PIP_TIMEOUT_S)
    probe = ("import funnelkit, funnelkit.library.shipped as s; "
             "print(funnelkit.__file__); print(s.resolve_library('plane2d')); "
             "print(s.resolve_config('quad2d')); print(s.scenarios_dir())")
    lines = _run([python, "-c", probe], cwd=tmp_path).stdout.split()
    assert lines == [str(source / "funnelkit" / "__init__.py"),
                     str(source / "libraries" / "plane2d.h5"),
                     str(source / "configs" / "quad2d.yaml"),
                     str(source / "configs" / "scenarios")]
