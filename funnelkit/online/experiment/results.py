"""The files of an evaluation folder: ``results.csv`` (one row per flight),
``summary.csv`` (one row per combination) and ``run.json`` (what was asked).

``results.csv`` is a journal while the evaluation runs: each finished flight
is appended and flushed at once, in completion order, so a crash loses only
the flights in the air.  When the evaluation ends (and when ``--resume``
reopens it) the file is rewritten, atomically, sorted by the flight key
``(library, density, wind, planner, forest)``: its final row order does not
depend on ``--jobs``, the scheduler or interruptions.  Floats are written
with ``repr`` (exact round trip); ``replan_ms`` holds every replanning time of
the flight, ``;``-separated.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
from pathlib import Path

from funnelkit.config.numtext import parse_float, parse_int
from funnelkit.core.errors import ConfigError, LibraryFormatError, OutputError, shown
from funnelkit.library.io import atomic_writer
from funnelkit.online.experiment.runner import KEY_COLUMNS, RESULT_COLUMNS

RESULTS_NAME = "results.csv"
LOCK_NAME = ".evaluate.lock"
SUMMARY_NAME = "summary.csv"
MANIFEST_NAME = "run.json"
MANIFEST_FORMAT = "funnelkit.evaluation"
MANIFEST_VERSION = 1

_INT_COLUMNS = frozenset({"forest", "forest_seed", "wind_seed", "seed", "trees", "funnel_exits",
                          "funnel_exits_fine", "replans", "fallbacks"})
_FLOAT_COLUMNS = frozenset({"density", "sim_time_s", "distance_m", "min_clearance_m",
                            "min_wall_clearance_m", "max_V_over_rho", "plan_ms_median",
                            "plan_ms_p99", "plan_ms_max", "wall_s"})
_LIST_COLUMNS = frozenset({"replan_ms"})


def row_order(row: dict) -> tuple:
    """The sort key of a flight row."""
    return (row["library"], float(row["density"]), row["wind"], row["planner"], int(row["forest"]))


def row_key(row: dict) -> tuple:
    """The identity of a flight (compare with :attr:`FlightJob.key`)."""
    from funnelkit.online.experiment.runner import density_text

    return (row["library"], density_text(row["density"]), row["wind"], row["planner"],
            int(row["forest"]))


def _text(column: str, value) -> str:
    if column in _LIST_COLUMNS:
        return ";".join(f"{v:.4g}" for v in value)
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def _parse(column: str, text: str):
    if column in _INT_COLUMNS:
        return parse_int(text)
    if column in _FLOAT_COLUMNS:
        return math.nan if text == "" else parse_float(text)
    if column in _LIST_COLUMNS:
        return [parse_float(v) for v in text.split(";")] if text else []
    return text


def format_row(row: dict) -> list[str]:
    return [_text(c, row[c]) for c in RESULT_COLUMNS]


def read_results(path) -> list[dict]:
    """The rows of a results file; a last line cut short by a crash is dropped."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        return []
    except (OSError, UnicodeDecodeError) as exc:
        raise LibraryFormatError(path, f"cannot read the results ({exc})") from None
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # the flight being written when it stopped
    try:
        return _rows(path, csv.reader(io.StringIO(text)))
    except csv.Error as exc:  # a field beyond csv's limit, a NUL byte, ...
        raise LibraryFormatError(path, f"not a results file this funnelkit wrote ({exc})") \
            from None


def _rows(path, reader) -> list[dict]:
    header = next(reader, None)
    if header is None:
        return []
    if tuple(header) != RESULT_COLUMNS:
        raise LibraryFormatError(path, "its columns are not the ones this funnelkit writes; "
                                 "start a new evaluation in another -o folder")
    rows = []
    for line, fields in enumerate(reader, start=2):
        if len(fields) != len(RESULT_COLUMNS):
            raise LibraryFormatError(path, f"line {line}: expected {len(RESULT_COLUMNS)} "
                                     f"fields, found {len(fields)}")
        row = {}
        for column, field in zip(RESULT_COLUMNS, fields):
            try:
                row[column] = _parse(column, field)
            except ValueError as exc:
                raise LibraryFormatError(path, f"line {line}, column {column}: {exc}") \
                    from None
        rows.append(row)
    return rows


def _write_csv(path, header, lines) -> None:
    def write(tmp):
        with open(tmp, "w", newline="") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(header)
            writer.writerows(lines)

    atomic_writer(Path(path), write)


def write_results(path, rows) -> None:
    """Rewrite ``path`` atomically with ``rows`` in key order."""
    _write_csv(path, RESULT_COLUMNS, [format_row(r) for r in sorted(rows, key=row_order)])


class ResultsJournal:
    """Append flight rows to ``results.csv`` as they finish, flushed one by one."""

    def __init__(self, path, rows=()):
        self.path = Path(path)
        self.rows = list(rows)
        write_results(self.path, self.rows)  # a clean, sorted start (drops a cut line)
        try:
            self._handle = open(self.path, "a", newline="")
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot append ({exc.strerror})") from None
        self._writer = csv.writer(self._handle, lineterminator="\n")

    def append(self, row: dict) -> None:
        self._writer.writerow(format_row(row))
        self._handle.flush()
        self.rows.append(row)

    def close(self, sort: bool = True) -> None:
        """Close; with ``sort`` rewrite the file in key order (the evaluation ended)."""
        if not self._handle.closed:
            self._handle.close()
        if sort:
            write_results(self.path, self.rows)

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        self.close(sort=kind is None)


def write_summary(path, records: list[dict]) -> None:
    """``summary.csv`` from :meth:`SummaryRow.as_record` dicts (same keys each)."""
    if not records:
        _write_csv(path, KEY_COLUMNS[:-1] + ("flights",), [])
        return
    header = list(records[0])
    _write_csv(path, header, [[_text(c, r[c]) for c in header] for r in records])


def read_manifest(path) -> dict | None:
    path = Path(path)
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError) as exc:
        raise LibraryFormatError(path, f"cannot read the evaluation record ({shown(str(exc))})") \
            from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise LibraryFormatError(path, f"not a funnelkit evaluation record (\"format\" is not "
                                 f"\"{MANIFEST_FORMAT}\")")
    for key, kind in (("libraries", dict), ("runs", list), ("forest_settings", dict)):
        if key in data and not isinstance(data[key], kind):
            raise LibraryFormatError(path, f"\"{key}\": expected a JSON "
                                     f"{'object' if kind is dict else 'list'}, found "
                                     f"{shown(data[key])}")
    return data


def write_manifest(path, data: dict) -> None:
    text = json.dumps({"format": MANIFEST_FORMAT, "format_version": MANIFEST_VERSION, **data},
                      indent=2, allow_nan=False)
    atomic_writer(Path(path), lambda tmp: Path(tmp).write_text(text + "\n"))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def folder_lock(folder):
    """Hold ``folder/.evaluate.lock`` (this process's pid) while an evaluation writes
    there: a second evaluation of the same folder is refused, a stale lock is taken over."""
    path = Path(folder) / LOCK_NAME
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            break
        except FileExistsError:
            try:
                pid = parse_int(path.read_text().strip() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid and pid != os.getpid() and _alive(pid):
                raise ConfigError("-o", f"{folder} is being written by another evaluation (pid "
                                  f"{pid}); wait for it, or choose another -o folder") from None
            path.unlink(missing_ok=True)  # left by an evaluation that died
        except OSError as exc:
            raise OutputError(f"{path}: cannot create the lock ({exc.strerror})") from None
    else:
        raise OutputError(f"{path}: cannot take the lock")
    try:
        os.write(fd, f"{os.getpid()}\n".encode())
        os.close(fd)
        yield
    finally:
        path.unlink(missing_ok=True)
