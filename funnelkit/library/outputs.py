"""Output paths are checked before any work starts: a command overwrites only
its own kind of file (a library, a forest, a PNG) or folder (a flight's run
folder, an evaluation folder), unless ``--force`` is given; it never
overwrites a folder with a file, and it refuses a folder it cannot write.

A file's kind is recognised by its content, not its name (``notes.txt`` with a
library's HDF5 header is a library; ``lib.h5`` holding text is not).
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from funnelkit.core.errors import OutputError

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: What a flight's run folder may hold (``funnelkit fly --out``).
RUN_FILES = frozenset({"metrics.json", "flight.csv", "flight.png", "flight.gif"})
#: What an evaluation folder may hold (``funnelkit evaluate -o``).
EVALUATION_FILES = frozenset({"results.csv", "summary.csv", "run.json",
                              "success_vs_density.png", "latency.png", ".evaluate.lock"})
#: What ``funnelkit capacity --out`` writes (``evaluation``: the flights it flew, a folder).
CAPACITY_FILES = frozenset({"capacity.json", "capacity.csv", "capacity_vs_density.png",
                            "evaluation"})
#: Bytes of a JSON file read to recognise it.
_JSON_PEEK = 64_000_000


def _is_png(path: Path) -> bool:
    with open(path, "rb") as handle:
        return handle.read(len(PNG_MAGIC)) == PNG_MAGIC


def _is_gif(path: Path) -> bool:
    with open(path, "rb") as handle:
        return handle.read(6) in (b"GIF87a", b"GIF89a")


def _json_format(path: Path):
    """The ``"format"`` of a JSON object file, or None."""
    if path.stat().st_size > _JSON_PEEK:
        return None
    try:
        data = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError, RecursionError):
        return None
    return data.get("format") if isinstance(data, dict) else None


def _is_library(path: Path) -> bool:
    from funnelkit.library.io import is_library_file

    return is_library_file(path)


def _is_forest(path: Path) -> bool:
    return _json_format(path) == "funnelkit.forest"


def _is_metrics(path: Path) -> bool:
    try:
        data = json.loads(path.read_text()) if path.stat().st_size < _JSON_PEEK else None
    except (ValueError, UnicodeDecodeError, RecursionError):
        return False
    return isinstance(data, dict) and "outcome" in data and "library_sha256" in data


FILE_KINDS = {
    "library": ("a funnelkit library", _is_library),
    "forest": ("a funnelkit forest", _is_forest),
    "png": ("a PNG image", _is_png),
    "gif": ("a GIF image", _is_gif),
}


def probe_writable(folder: Path, path) -> None:
    """Create and remove a file in ``folder``: the only sure test that it is writable
    (permissions, read-only file systems, /proc)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".funnelkit-probe-", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write in {folder} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def _writable_folder(folder: Path, path: Path) -> None:
    if not folder.is_dir():
        raise OutputError(f"{path}: cannot write, folder {folder} does not exist")
    probe_writable(folder, path)


def check_output_file(path, kind: str, force: bool = False) -> Path:
    """Refuse ``path`` unless a new ``kind`` file may be written there (see the module
    docstring); returns it as a Path."""
    path = Path(path)
    label, recognise = FILE_KINDS[kind]
    _writable_folder(path.parent if str(path.parent) else Path("."), path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give a file name")
    if path.exists() and not force:
        try:
            ours = path.is_file() and recognise(path)
        except OSError:
            ours = False
        if not ours:
            raise OutputError(f"{path}: exists and is not {label}; refusing to overwrite it "
                              "(choose another path, or pass --force)")
    return path


def check_output_folder(path, kind: str, force: bool = False) -> Path:
    """Refuse folder ``path`` unless it is absent, empty, or already a ``kind``
    folder ("run", "evaluation" or "capacity"), or ``force``; returns it as a Path."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path}: exists and is not a folder")
    parent = path.parent if str(path.parent) else Path(".")
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{path}: cannot create the folder ({parent} is not a folder)")
    probe_writable(path if path.is_dir() else parent, path)
    if not path.is_dir() or force:
        return path
    names = {p.name for p in path.iterdir() if not (p.name.startswith(".") and
                                                   p.name.endswith(".tmp"))}
    allowed, label = {"run": (RUN_FILES, "a flight's run folder"),
                      "evaluation": (EVALUATION_FILES, "an evaluation folder"),
                      "capacity": (CAPACITY_FILES, "a capacity folder")}[kind]
    foreign = sorted(names - allowed)
    ours = not foreign and (kind != "run" or "metrics.json" not in names
                            or _is_metrics(path / "metrics.json"))
    if not ours:
        what = f"holds {foreign[0]!r}" if foreign else "holds a metrics.json not from funnelkit"
        raise OutputError(f"{path}: {what}, so it is not {label}; refusing to write into it "
                          "(choose another folder, or pass --force)")
    return path


class OutputFolder:
    """A command's output folder, made now if absent, remembering what it held so
    that a failed command can take back the files it wrote (and the folder, if it
    made it)."""

    def __init__(self, folder):
        self.path = Path(folder)
        self.created = not self.path.exists()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot create the output folder "
                              f"({exc.strerror})") from None
        self.before = set() if self.created else {p.name for p in self.path.iterdir()}

    def remove_new_files(self, keep=frozenset()) -> None:
        """Remove the files that were not in the folder before (except ``keep``)."""
        if not self.path.is_dir():
            return
        for entry in self.path.iterdir():
            if entry.name not in self.before and entry.name not in keep and entry.is_file():
                entry.unlink(missing_ok=True)

    def remove_if_created(self) -> None:
        """Remove the folder if it was made here and is empty."""
        if self.created:
            try:
                self.path.rmdir()
            except OSError:
                pass


@contextmanager
def output_folder(folder):
    """``with output_folder(path) as folder:`` write into ``folder`` (made if
    absent); if the block raises, the files it wrote there are removed, and the
    folder too if it was made here."""
    output = OutputFolder(folder)
    try:
        yield output.path
    except BaseException:
        output.remove_new_files()
        output.remove_if_created()
        raise
