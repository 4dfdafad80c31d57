"""The offline pipeline: config -> trajectories -> controllers -> funnels ->
composability -> FunnelLibrary.

Each funnel (trajectory, controller, SOS sweep) is independent of the others,
so that chain runs per trajectory, in parallel with ``jobs > 1``.  Finished
funnels are kept in a checkpoint folder beside the output so that an
interrupted build can ``resume``.
"""

from __future__ import annotations

import contextlib
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from funnelkit import __version__
from funnelkit.config.build import BuildConfig, make_model, parse_config
from funnelkit.core.errors import FunnelkitError
from funnelkit.core.executor import run_jobs
from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.offline.composability import (
    composability_matrix,
    composability_rule,
    composable_fixed,
)
from funnelkit.offline.funnel import fit_funnel
from funnelkit.offline.riccati import solve_riccati
from funnelkit.offline.sweep import fit_funnel_intervals
from funnelkit.offline.tail import append_trim_tail
from funnelkit.offline.trajectory import optimize_trajectory


class NullReporter:
    """Progress reporting interface; the CLI supplies one with progress bars."""

    def stage(self, name: str, total: int):
        return lambda advance=1: None

    def log(self, message: str) -> None:
        pass


@dataclass(frozen=True)
class FunnelJob:
    config_text: str
    index: int
    mirror_index: int | None = None  # the entry to make as this one's mirror image


@dataclass(frozen=True)
class FunnelResult:
    funnel: Funnel
    seconds: dict  # per stage
    mirrored: Funnel | None = None

    @property
    def funnels(self) -> list[Funnel]:
        return [self.funnel] + ([self.mirrored] if self.mirrored is not None else [])


#: Two trajectory ends are mirror images when they agree to this (m, rad).
MIRROR_END_TOL = 1e-6


def mirror_pairs(config: BuildConfig) -> dict[int, int]:
    """``{i: j}``: library entry ``j`` is the mirror image of entry ``i < j``.

    Only with the interval certificate (whose certificates can be mirrored)
    and a model that declares a mirror that maps the common start to itself.
    """
    model = make_model(config)
    mirror = model.mirror()
    if mirror is None or config.funnel.certificate != "interval" or not config.funnel.mirror:
        return {}
    start = np.asarray(config.trajectories.start)
    if np.max(np.abs(mirror.state(start) - start)) > MIRROR_END_TOL:
        return {}
    specs = config.trajectories.library
    pairs, taken = {}, set()
    for i, spec in enumerate(specs):
        if i in taken:
            continue
        image = mirror.state(spec.end)
        for j in range(i + 1, len(specs)):
            if j not in taken and np.max(np.abs(np.asarray(specs[j].end) - image)) <= 1e-3:
                pairs[i] = j
                taken.update((i, j))
                break
    return pairs


def build_one(job: FunnelJob) -> FunnelResult:
    """Trajectory, controller and funnel for one library entry (a worker's job)."""
    config = parse_config(job.config_text)
    model = make_model(config)
    spec = config.trajectories.library[job.index]
    seconds = {}
    start = time.perf_counter()
    trajectory = optimize_trajectory(model, spec, config.trajectories)
    trajectory = funnel_time_grid(
        model, append_trim_tail(model, trajectory, config.funnel.trim_tail), config.funnel
    )
    seconds["trajectory"] = time.perf_counter() - start
    start = time.perf_counter()
    controller = solve_riccati(model, trajectory, config.controller)
    seconds["controller"] = time.perf_counter() - start
    start = time.perf_counter()
    if config.funnel.certificate == "interval":
        funnel = fit_funnel_intervals(model, trajectory, controller, config.funnel, name=spec.name)
    elif config.funnel.certificate == "quadratic":
        from funnelkit.offline.quadratic_sweep import fit_funnel_quadratic

        funnel = fit_funnel_quadratic(model, trajectory, controller, config.funnel, name=spec.name,
                                      placement=config.placement)
    else:
        funnel = fit_funnel(model, trajectory, controller, config.funnel, name=spec.name)
    seconds["funnel"] = time.perf_counter() - start
    mirrored = None
    if job.mirror_index is not None:
        from funnelkit.offline.mirror import mirror_funnel

        start = time.perf_counter()
        name = config.trajectories.library[job.mirror_index].name
        mirrored = mirror_funnel(model, funnel, name, config.funnel)
        seconds["mirror"] = time.perf_counter() - start
    funnel.diagnostics.update(
        trajectory_cost=trajectory.cost,
        trajectory_max_defect=trajectory.max_defect,
        seconds_trajectory=seconds["trajectory"],
        seconds_controller=seconds["controller"],
        seconds_funnel=seconds["funnel"],
    )
    for made in (funnel, mirrored):
        if made is not None:
            made.diagnostics.pop("certificates", None)  # in memory only, for the mirror
    return FunnelResult(funnel=funnel, seconds=seconds, mirrored=mirrored)


#: The geometric tail ends this fraction of the tail before T.
TAIL_END_RATIO = 1e-3


def funnel_time_grid(model, trajectory, config):
    """The trajectory resampled on the funnel's time samples.

    Near T the Riccati solution rises like R / (T - t) towards a stiff S_T;
    a linear interpolant on uniform samples cannot follow that, so extra
    samples are spaced geometrically in the last ``tail_fraction`` of T.
    The state between collocation knots is the collocation's own cubic.
    """
    if config.tail_samples == 0:
        return trajectory
    from funnelkit.library.types import Trajectory
    from funnelkit.offline.trajectory import trajectory_input, trajectory_state

    t, T = trajectory.t, trajectory.t[-1]
    start = T * (1.0 - config.tail_fraction)
    tail = T - (T - start) * np.geomspace(1.0, TAIL_END_RATIO, config.tail_samples)
    # Knots closer to the tail's start than half its first spacing would make
    # a near-zero step.
    keep = t[t < start - 0.5 * (tail[1] - tail[0])]
    grid = np.unique(np.concatenate([keep, tail, [T]]))
    return Trajectory(
        trajectory.name,
        grid,
        trajectory_state(trajectory, model, grid),
        trajectory_input(trajectory, grid),
        cost=trajectory.cost,
        max_defect=trajectory.max_defect,
    )


def checkpoint_dir(output) -> Path:
    output = Path(output)
    return output.with_name(output.name + ".ckpt")


def check_checkpoint_dir(output) -> None:
    """Refuse, before the build starts, a checkpoint path that cannot be a folder of
    finished funnels (``OUT.h5.ckpt``: a file, or an unwritable folder)."""
    import os

    from funnelkit.core.errors import OutputError

    folder = checkpoint_dir(output)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: exists and is not a folder; the build keeps finished "
                          "funnels there (move it away)")
    if folder.is_dir() and not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{folder}: the checkpoint folder is not writable")


def _load_checkpoint(folder: Path, config: BuildConfig) -> dict[str, Funnel]:
    import h5py

    from funnelkit.library.io import read_funnel

    done = {}
    if not folder.is_dir():
        return done
    for path in folder.glob("*.h5"):
        try:
            with h5py.File(path, "r") as h5:
                if h5.attrs.get("config_sha256") != config.sha256:
                    continue
                name = path.stem
                done[name] = read_funnel(h5["funnel"], name)
        except (OSError, KeyError, ValueError, FunnelkitError):
            continue  # a partial (or tampered) checkpoint file is simply rebuilt
    return done


def _save_checkpoint(folder: Path, config: BuildConfig, funnel: Funnel) -> None:
    import h5py

    from funnelkit.library.io import atomic_writer, write_funnel

    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        from funnelkit.core.errors import OutputError

        raise OutputError(f"{folder}: cannot create the checkpoint folder ({exc.strerror})") \
            from None

    def write(tmp):
        with h5py.File(tmp, "w") as h5:
            h5.attrs["config_sha256"] = config.sha256
            write_funnel(h5.create_group("funnel"), funnel)

    atomic_writer(folder / f"{funnel.name}.h5", write)


def build_library(
    config: BuildConfig,
    *,
    jobs: int = 1,
    output=None,
    resume: bool = False,
    reporter=None,
    scheduler: str | None = None,
) -> tuple[FunnelLibrary, dict]:
    """Run the whole offline pipeline.  Returns the library and stage timings (s).

    Funnels are built ``jobs`` at a time in local processes, or on the Dask
    cluster at ``scheduler``; the result does not depend on either.
    """
    reporter = reporter or NullReporter()
    specs = config.trajectories.library
    folder = checkpoint_dir(output) if output is not None else None
    done = _load_checkpoint(folder, config) if (resume and folder) else {}
    if done:
        reporter.log(f"resuming: {len(done)} funnel(s) taken from {folder}")
    pairs = mirror_pairs(config)
    images = set(pairs.values())
    todo = [
        k
        for k, spec in enumerate(specs)
        if k not in images
        and (spec.name not in done or (k in pairs and specs[pairs[k]].name not in done))
    ]
    timings = {"trajectory": 0.0, "controller": 0.0, "funnel": 0.0}
    wall = time.perf_counter()
    advance = reporter.stage("funnels (trajectory, controller, SOS)", len(specs))
    if done:
        advance(len(done))
    funnels = dict(done)
    jobs_list = [FunnelJob(config.text, k, pairs.get(k)) for k in todo]
    # closing(): an interrupt (or a failed checkpoint write) here stops the workers
    # now, rather than whenever the traceback holding the generator is dropped.
    with contextlib.closing(run_jobs(build_one, jobs_list, jobs, scheduler=scheduler)) as results:
        for _, result in results:
            for funnel in result.funnels:
                funnels[funnel.name] = funnel
                if folder is not None:
                    _save_checkpoint(folder, config, funnel)
                advance()
            for key, value in result.seconds.items():
                timings[key] = timings.get(key, 0.0) + value
    timings["funnels_wall"] = time.perf_counter() - wall
    ordered = [funnels[spec.name] for spec in specs]

    start = time.perf_counter()
    advance = reporter.stage("composability", len(ordered))
    model = make_model(config)
    composable, margins = composability_matrix(
        ordered, config.placement, model,
        rule=composability_rule(config.inlet_set, config.placement),
        progress=lambda i: advance(),
    )
    fixed, _ = composability_matrix(ordered, config.placement, model, rule=composable_fixed)
    timings["composability"] = time.perf_counter() - start
    library = FunnelLibrary(
        model=config.model,
        state_names=model.state_names,
        parameters=model.parameters(),
        funnels=tuple(ordered),
        composable=composable,
        placement=config.placement,
        inlet_set=config.inlet_set,
        input_min=tuple(model.input_min),
        input_max=tuple(model.input_max),
        config_yaml=config.text,
        config_sha256=config.sha256,
        funnelkit_version=__version__,
        extras={
            "composable_margin": margins,
            "composable_without_shift": fixed.astype(np.uint8),
        },
    )
    return library, timings


def remove_checkpoint(output) -> None:
    folder = checkpoint_dir(output)
    if folder.is_dir():
        shutil.rmtree(folder, ignore_errors=True)
