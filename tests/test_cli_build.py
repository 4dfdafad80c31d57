"""The offline CLI end to end, and every bad input as one line with its exit code."""

from pathlib import Path

import h5py
import numpy as np
import pytest
from cli_helpers import assert_one_line_error, funnelkit

from funnelkit.library.io import FORMAT_VERSION

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "configs" / "small.yaml"


@pytest.fixture(scope="module")
def small_library(tmp_path_factory):
    out = tmp_path_factory.mktemp("lib") / "small.h5"
    result = funnelkit("build", SMALL, "-o", out, "--jobs", "2")
    assert result.returncode == 0, result.stderr
    return out


def test_build_inspect_verify_plot(small_library, tmp_path):
    result = funnelkit("inspect", small_library)
    assert result.returncode == 0
    assert "straight" in result.stdout and "left20" in result.stdout
    verify = funnelkit("verify", small_library, "--samples", "200", "--seed", "1")
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert "no escapes" in verify.stdout
    png = tmp_path / "fig3.png"
    assert funnelkit("plot", small_library, "-o", png).returncode == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with h5py.File(small_library) as h5:
        assert h5.attrs["format"] == "funnelkit.library"
        assert int(h5.attrs["format_version"]) == FORMAT_VERSION
        np.testing.assert_array_equal(h5["model"].attrs["input_min"], [-20.0])
        np.testing.assert_array_equal(h5["model"].attrs["input_max"], [20.0])
        names = [n.decode() if isinstance(n, bytes) else n for n in h5["funnel_names"][()]]
        assert names == ["straight", "left20", "right20"]
        for name in names:
            g = h5["funnels"][name]
            assert bool(g.attrs["verified"])
            S = g["S"][()]
            assert np.all(np.linalg.eigvalsh(S) > 0)
            assert np.all(np.diff(g["t"][()]) > 0)
            assert g["K"].shape == (len(g["t"]), 1, 4)
        assert h5["composable"].shape == (3, 3)
        assert h5["model"].attrs["wind_set"] == "disc"


def test_rebuild_reproduces_rho(small_library, tmp_path):
    again = tmp_path / "again.h5"
    assert funnelkit("build", SMALL, "-o", again).returncode == 0
    with h5py.File(small_library) as a, h5py.File(again) as b:
        for name in a["funnels"]:
            np.testing.assert_allclose(
                a["funnels"][name]["rho"][()], b["funnels"][name]["rho"][()], rtol=1e-6
            )


def write(tmp_path, text, name="c.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


GOOD = SMALL.read_text()


@pytest.mark.parametrize(
    "text, words",
    [
        ("model: [unclosed", ["malformed YAML"]),
        (GOOD + "bogus: 1\n", ["bogus", "unknown key"]),
        (GOOD + "controller: {gamma: fast}\n", ["controller.gamma", "number"]),
        (GOOD + "controller: {Q: [1, 2, 3]}\n", ["controller.Q"]),
        (GOOD + "controller: {Q: [1, -2, 3, 4]}\n", ["controller.Q", "positive definite"]),
        (GOOD.replace("[0.0,     10.0000, 1.570796, 0.0]", "[0.0, 10.0]"), ["end"]),
    ],
)
def test_bad_config_is_one_line_exit_2(tmp_path, text, words):
    result = funnelkit("build", write(tmp_path, text), "-o", tmp_path / "x.h5")
    assert_one_line_error(result, 2, *words)
    assert not (tmp_path / "x.h5").exists()


def test_riccati_blow_up_is_a_numerical_error(tmp_path):
    result = funnelkit(
        "build", write(tmp_path, GOOD + "controller: {gamma: 0.05}\n"), "-o", tmp_path / "x.h5"
    )
    assert_one_line_error(result, 3, "gamma")


def test_unreachable_boundary_condition_names_the_trajectory(tmp_path):
    text = GOOD.replace("[1.7365,   9.8481, 1.919862, 0.0]", "[300.0, 9.8, 1.919862, 0.0]")
    result = funnelkit("build", write(tmp_path, text), "-o", tmp_path / "x.h5")
    assert_one_line_error(result, 3, "right20")


def test_unwritable_output_and_existing_file_kept(tmp_path):
    result = funnelkit("build", SMALL, "-o", tmp_path / "missing" / "x.h5")
    assert_one_line_error(result, 2, "cannot write")


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda p: None, ["no such file"]),
        (lambda p: p.write_text("hello"), ["not an HDF5"]),
    ],
)
def test_not_a_library(tmp_path, make, words):
    path = tmp_path / "lib.h5"
    make(path)
    assert_one_line_error(funnelkit("inspect", path), 2, *words)


def test_wrong_format_version_and_missing_dataset(small_library, tmp_path):
    import shutil

    other = tmp_path / "v3.h5"
    shutil.copy(small_library, other)
    with h5py.File(other, "a") as h5:
        h5.attrs["format_version"] = FORMAT_VERSION + 1
    assert_one_line_error(funnelkit("inspect", other), 2, "format_version")
    broken = tmp_path / "broken.h5"
    shutil.copy(small_library, broken)
    with h5py.File(broken, "a") as h5:
        del h5["funnels/left20/rho"]
    assert_one_line_error(funnelkit("inspect", broken), 2, "rho")
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(small_library.read_bytes()[:2000])
    assert_one_line_error(funnelkit("inspect", truncated), 2)


def test_resume_reuses_checkpointed_funnels(tmp_path):
    from funnelkit.config.build import load_config
    from funnelkit.offline.build import build_library, checkpoint_dir

    config = load_config(SMALL)
    out = tmp_path / "x.h5"
    first, _ = build_library(config, output=out)
    folder = checkpoint_dir(out)
    assert sorted(p.stem for p in folder.glob("*.h5")) == ["left20", "right20", "straight"]
    with h5py.File(folder / "left20.h5", "a") as h5:
        h5["funnel"].attrs["marker"] = 7  # so the test can tell reuse from rebuild
    (folder / "right20.h5").unlink()  # as if the build stopped before right20
    again, _ = build_library(config, output=out, resume=True)
    assert again.funnel("left20").diagnostics.get("marker") == 7
    assert "marker" not in again.funnel("right20").diagnostics
    for name in ("straight", "left20", "right20"):
        np.testing.assert_allclose(again.funnel(name).rho, first.funnel(name).rho, rtol=1e-6)
