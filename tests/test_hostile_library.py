"""Hostile library files: every attribute and dataset of the schema typed wrongly,
out of range, missing or inconsistent is refused at load (exit 2, one line that
names the field), by every command, and nothing is written.

Classes covered: wrongly typed attributes (a string "False" for a boolean, a
string or a boolean for a number, a float for an integer, an array for a
scalar), missing required attributes, non-finite or out-of-range datasets,
certificate figures that contradict ``verified``, a non-0/1 ``/composable``,
structural damage (no funnels, unlisted or missing groups, links to other
files, oversized datasets) and a changed stored config.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from hostile_helpers import (
    assert_refused,
    run_cli,
    snapshot,
    write_tiny_library,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from funnelkit.core.errors import LibraryFormatError
from funnelkit.library.io import read_library

ROOT = Path(__file__).resolve().parents[1]
FUNNEL = "funnels/left20"
HOSTILE = settings(max_examples=25, deadline=None,
                   suppress_health_check=[HealthCheck.function_scoped_fixture])

# -- values of the wrong kind ----------------------------------------------------------
TEXT = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
               max_size=12)
INTEGERS = st.integers(-(2**62), 2**62)
FLOATS = st.floats(allow_nan=True, allow_infinity=True)
ARRAYS = st.sampled_from([np.array([1.0, 2.0]), np.array([True]), np.array(["a", "b"],
                                                                             dtype=object)])
NOT_BOOLEAN = st.one_of(TEXT, INTEGERS, FLOATS, ARRAYS, st.sampled_from(["False", "True", "0"]))
NOT_NUMBER = st.one_of(TEXT, st.booleans(), ARRAYS, st.sampled_from(["9.5", "nan", "1e3"]))
NOT_FINITE = st.sampled_from([np.nan, np.inf, -np.inf])
NOT_INTEGER = st.one_of(TEXT, st.booleans(), st.floats(allow_nan=False), ARRAYS)
NOT_TEXT = st.one_of(INTEGERS, FLOATS, st.booleans(), st.just(np.array([1, 2])))

# (group, attribute, strategy of values the schema must refuse)
WRONG_ATTRIBUTES = [
    ("/", "format_version", NOT_INTEGER),
    ("/", "model", st.one_of(NOT_TEXT, TEXT.filter(lambda s: s != "plane2d"))),
    ("/", "config_yaml", NOT_TEXT),
    ("/", "config_sha256", NOT_TEXT),
    ("/", "funnelkit_version", NOT_TEXT),
    ("model", "v_nominal", st.one_of(NOT_NUMBER, NOT_FINITE)),
    ("model", "v_min", st.one_of(NOT_NUMBER, NOT_FINITE, st.floats(-1e6, 0.0))),
    ("model", "v_max", st.one_of(NOT_NUMBER, NOT_FINITE, st.floats(0.0, 9.99))),
    ("model", "wind_min", st.one_of(NOT_NUMBER, NOT_FINITE, st.floats(1e-3, 1e6))),
    ("model", "wind_max", st.one_of(NOT_NUMBER, NOT_FINITE, st.floats(-1e6, -1e-3))),
    ("model", "wind_set", st.one_of(NOT_TEXT, TEXT.filter(lambda s: s not in ("disc",
                                                                            "x-interval")))),
    ("model", "state_names", st.one_of(NOT_TEXT, st.just(np.array([1, 2, 3, 4])),
                                       st.just(np.array(["x", "y", "psi"], dtype=object)))),
    ("model", "input_min", st.one_of(TEXT, st.just(np.array([np.nan])),
                                     st.just(np.array([[-20.0]])), st.just(np.array([30.0])))),
    ("model", "input_max", st.one_of(TEXT, st.just(np.array([np.inf])),
                                     st.just(np.array(["20"], dtype=object)))),
    ("composable", "placement", st.one_of(NOT_TEXT, TEXT.filter(
        lambda s: s not in ("shift-xy-heading", "shift-xy")))),
    (FUNNEL, "verified", NOT_BOOLEAN),
    (FUNNEL, "min_gram_eig", NOT_NUMBER),
    (FUNNEL, "max_residual", NOT_NUMBER),
    (FUNNEL, "angular", st.one_of(TEXT, st.just(np.array([0, 0, 0, 0], np.uint8)),
                                  st.just(np.array([0, 0, 2, 0], np.uint8)),
                                  st.just(np.array([0.0, 0.0, 1.0, 0.0])))),
    (FUNNEL, "seconds", st.one_of(NOT_NUMBER, NOT_FINITE, st.floats(-1e6, -1e-9))),
    (FUNNEL, "taylor_order", NOT_INTEGER),
    (FUNNEL, "certificate", st.one_of(NOT_TEXT, st.just("maybe"))),
]
REQUIRED = [("/", a) for a in ("format_version", "model", "config_yaml", "config_sha256",
                               "funnelkit_version")] + \
    [("model", a) for a in ("v_nominal", "v_min", "v_max", "wind_min", "wind_max",
                            "state_names", "wind_set", "input_min", "input_max")] + \
    [("composable", "placement")] + \
    [(FUNNEL, a) for a in ("verified", "min_gram_eig", "max_residual", "angular")]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("tiny") / "tiny.h5"
    write_tiny_library(path)
    return path


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("hostile")


def tampered(tiny, work, edit, name="tampered.h5") -> Path:
    path = Path(work) / name
    shutil.copyfile(tiny, path)
    with h5py.File(path, "a") as h5:
        edit(h5)
    return path


def refused(path, *words) -> str:
    """read_library refuses ``path`` with one line holding ``words``, reading only."""
    before = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    with pytest.raises(LibraryFormatError) as info:
        read_library(path)
    message = str(info.value)
    assert "\n" not in message and len(message) < 400, message
    for word in words:
        assert word in message, message
    assert hashlib.sha256(Path(path).read_bytes()).hexdigest() == before
    return message


def test_the_tiny_and_the_shipped_libraries_load(tiny):
    assert read_library(tiny).names == ["straight", "left20"]
    for path in sorted((ROOT / "libraries").glob("*.h5")):
        assert read_library(path).funnels  # a check that refused these would be wrong


@pytest.mark.parametrize("group, attribute, values", WRONG_ATTRIBUTES,
                         ids=[f"{g}:{a}" for g, a, _ in WRONG_ATTRIBUTES])
@HOSTILE
@given(data=st.data())
def test_a_wrongly_typed_or_out_of_range_attribute_is_refused(tiny, work, group, attribute,
                                                             values, data):
    value = data.draw(values)

    def edit(h5):
        h5[group].attrs[attribute] = value

    refused(tampered(tiny, work, edit), attribute)


@pytest.mark.parametrize("group, attribute", REQUIRED, ids=[f"{g}:{a}" for g, a in REQUIRED])
def test_a_missing_attribute_is_refused_not_defaulted(tiny, work, group, attribute):
    def edit(h5):
        del h5[group].attrs[attribute]

    refused(tampered(tiny, work, edit), "missing", attribute)


@HOSTILE
@given(eig=st.floats(allow_nan=True, allow_infinity=True),
       res=st.floats(allow_nan=True, allow_infinity=True))
def test_verified_must_agree_with_the_certificate_figures(tiny, work, eig, res):
    """A funnel stored as verified needs figures a passing certificate has
    (0 < min_gram_eig, 0 <= max_residual <= min_gram_eig); an unverified one may
    carry anything."""

    def edit(verified):
        def change(h5):
            h5[FUNNEL].attrs["verified"] = verified
            h5[FUNNEL].attrs["min_gram_eig"] = eig
            h5[FUNNEL].attrs["max_residual"] = res
        return change

    consistent = np.isfinite(eig) and np.isfinite(res) and eig > 0 and 0 <= res <= eig
    path = tampered(tiny, work, edit(True))
    if consistent:
        assert read_library(path).funnel("left20").verified
    else:
        refused(path, "min_gram_eig", "verified")
    assert not read_library(tampered(tiny, work, edit(False))).funnel("left20").verified


@HOSTILE
@given(values=st.one_of(
    st.lists(st.floats(allow_nan=True), min_size=4, max_size=4).filter(
        lambda v: any(x not in (0.0, 1.0) for x in v)),
    st.lists(st.integers(-300, 300), min_size=4, max_size=4).filter(
        lambda v: any(x not in (0, 1) for x in v))))
def test_composable_is_strictly_zero_or_one(tiny, work, values):
    def edit(h5):
        del h5["composable"]
        dataset = h5.create_dataset("composable", data=np.array(values).reshape(2, 2))
        dataset.attrs["placement"] = "shift-xy-heading"

    refused(tampered(tiny, work, edit), "/composable")


DATASETS = ("t", "x0", "u0", "K", "S", "Sdot", "rho")


@HOSTILE
@given(key=st.sampled_from(DATASETS), position=st.integers(0, 10**6),
       bad=st.sampled_from([np.nan, np.inf, -np.inf]))
def test_a_non_finite_value_in_any_funnel_dataset_is_refused(tiny, work, key, position, bad):
    def edit(h5):
        dataset = h5[f"{FUNNEL}/{key}"]
        value = dataset[()].astype(float)
        value.flat[position % value.size] = bad
        dataset[...] = value

    refused(tampered(tiny, work, edit), f"{FUNNEL}/{key}")


@pytest.mark.parametrize("key, change, words", [
    ("rho", lambda v: np.where(np.arange(len(v)) == 2, -v, v), ["positive"]),
    ("rho", lambda v: 0.0 * v, ["positive"]),
    ("t", lambda v: v[::-1].copy(), ["increasing"]),
    ("t", lambda v: v + 0.5, ["start at 0"]),
    ("S", lambda v: v * np.array([1.0, 1.0, 1.0, -1.0]), ["symmetric"]),
    ("S", lambda v: -v, ["positive definite"]),
    ("Sdot", lambda v: v + np.triu(np.ones((4, 4)), 1), ["symmetric"]),
    ("x0", lambda v: v[:-1], ["shape"]),
    ("K", lambda v: v[..., :3], ["shape"]),
    ("u0", lambda v: np.array([str(x) for x in v.ravel()], dtype=object), ["real numbers"]),
])
def test_funnel_datasets_out_of_range_or_misshapen(tiny, work, key, change, words):
    def edit(h5):
        value = change(h5[f"{FUNNEL}/{key}"][()])
        del h5[f"{FUNNEL}/{key}"]
        h5[FUNNEL].create_dataset(key, data=value)

    refused(tampered(tiny, work, edit), f"{FUNNEL}/{key}", *words)


def _no_funnels(h5):
    for name in list(h5["funnels"]):
        del h5["funnels"][name]
    del h5["funnel_names"], h5["composable"]
    h5.create_dataset("funnel_names", data=np.array([], dtype=h5py.string_dtype()))
    h5.create_dataset("composable", data=np.zeros((0, 0), np.uint8)).attrs["placement"] = \
        "shift-xy-heading"


def _names(names):
    def edit(h5):
        del h5["funnel_names"]
        h5.create_dataset("funnel_names", data=np.array(names, dtype=h5py.string_dtype()))
    return edit


STRUCTURE = [
    ("no funnels", _no_funnels, ["/funnel_names", "at least one funnel"]),
    ("duplicate name", _names(["left20", "left20"]), ["appears twice"]),
    ("missing group", _names(["straight", "right20"]), ["/funnels/right20"]),
    ("unlisted group", _names(["straight"]), ["/funnels/left20", "not listed"]),
    ("extra root member", lambda h5: h5.create_group("spare"), ["'spare'", "schema"]),
    ("extra root attribute", lambda h5: h5.attrs.__setitem__("colour", "red"), ["colour"]),
    ("external link", lambda h5: h5.__setitem__(f"{FUNNEL}/x", h5py.ExternalLink("/etc/x", "/")),
     ["external link"]),
    ("oversized dataset",
     lambda h5: h5[FUNNEL].create_dataset("huge", shape=(4_000_001,), dtype="f8"),
     ["huge", "limit"]),
    ("group as a diagnostic", lambda h5: h5[FUNNEL].create_group("notes"), ["notes"]),
    ("model of another library",
     lambda h5: h5.attrs.__setitem__("model", "quadrotor"), ["model", "quadrotor"]),
    ("stored config changed",
     lambda h5: h5.attrs.__setitem__("config_yaml", "flight: {horizon: 3}\n"),
     ["config_sha256"]),
    ("x-interval wind with a rotating placement",
     lambda h5: h5["model"].attrs.__setitem__("wind_set", "x-interval"), ["placement", "disc"]),
]


@pytest.mark.parametrize("edit, words", [s[1:] for s in STRUCTURE], ids=[s[0] for s in STRUCTURE])
def test_structural_damage_is_refused(tiny, work, edit, words):
    refused(tampered(tiny, work, edit), *words)


def test_a_stored_config_that_fly_would_reject_is_refused_even_with_its_hash(tiny, work):
    for text, key in (("flight: {horizon: 9}\n", "flight.horizon"),
                      ("a: &a [x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
                       + "".join(f"c{i}: &c{i} [" + ", ".join([f"*{'b' if i == 0 else f'c{i-1}'}"]
                                                              * 10) + "]\n" for i in range(6)),
                       "expands")):
        def edit(h5, text=text):
            h5.attrs["config_yaml"] = text
            h5.attrs["config_sha256"] = hashlib.sha256(text.encode()).hexdigest()

        message = refused(tampered(tiny, work, edit), "config_yaml", key)
        assert "x, x" not in message and "'x'" not in message  # never the expanded value


@pytest.mark.parametrize("command", [
    ["inspect", "{lib}"], ["plot", "{lib}", "-o", "{out}/p.png"],
    ["verify", "{lib}", "--samples", "4"],
    ["fly", "--library", "{lib}", "--out", "{out}/run"],
    ["evaluate", "--library", "{lib}", "--forests", "1", "-o", "{out}/eval"],
    ["forest", "seed1", "-o", "{out}/f.json", "--library", "{lib}"],
    ["figures", "--library", "{lib}", "-o", "{out}/figs"],
])
def test_every_command_refuses_a_bad_library_and_writes_nothing(tiny, work, tmp_path, capsys,
                                                                command):
    """The same check for all: a funnel whose ``verified`` is the string "False", and a
    library with no funnels (both used to fly; the second left partial output)."""
    for edit, word in ((lambda h5: h5[FUNNEL].attrs.__setitem__("verified", "False"),
                        "verified"), (_no_funnels, "at least one funnel")):
        lib = tampered(tiny, work, edit)
        before = snapshot(tmp_path)
        args = [a.format(lib=lib, out=tmp_path) for a in command]
        code, _, err = run_cli(capsys, *args)
        assert_refused(code, err, 2, word)
        assert snapshot(tmp_path) == before


def test_in_a_real_process_a_string_false_is_one_line_and_exit_2(tiny, work, tmp_path):
    lib = tampered(tiny, work, lambda h5: h5[FUNNEL].attrs.__setitem__("verified", "False"),
                   "string-false.h5")
    result = subprocess.run([sys.executable, "-m", "funnelkit", "fly", "--library", lib,
                             "--out", tmp_path / "run"], capture_output=True, text=True,
                            cwd=ROOT, timeout=120)
    assert_refused(result.returncode, result.stderr, 2, "verified", "boolean")
    assert not (tmp_path / "run").exists()
