"""Property-based tests: whatever YAML the profile loader is given (random text, random
structures over the profile vocabulary, mutations of valid profiles, random ``--set``
overrides), it returns a Profile or raises ProfileError whose problems are single lines that
say where; never another exception. ``NAVAID_FUZZ_EXAMPLES`` multiplies the example counts."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navaid.profile import Profile, ProfileError, load_profile
from navaid.registry import get_registry

from .budget import examples

REGISTRY = get_registry()
FUZZ = settings(max_examples=examples(60), deadline=None, suppress_health_check=[HealthCheck.too_slow])

VALID = [
    "name: replay\nsensor: {plugin: recording, path: recordings/tum_fr1_rpy.mcap}\n",
    "name: helmet\n"
    "sensor:\n  plugin: recording\n  path: ../shared/data/tum_fr1_rpy\n  start: 2\n"
    "estimators:\n  - plugin: dense-odometry\n"
    "scene:\n  - {plugin: manhattan-floor}\n  - plugin: free-space\n"
    "outputs: []\n"
    "run: {mode: realtime, max_frames: 10, rate: 2.0}\n",
]


def _vocabulary() -> list[str]:
    words = ["name", "description", "extends", "sensor", "estimators", "scene", "outputs", "run", "plugin",
             "mode", "offline", "realtime", "max_frames", "rate", "write_state", "base.yaml"]
    for name, cls in REGISTRY.available().items():
        words.append(name)
        words += list(cls.Config.model_fields)
    return sorted(set(words))


WORDS = _vocabulary()
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**6), 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(WORDS), st.text(max_size=12),
)
keys = st.one_of(st.sampled_from(WORDS), st.text(max_size=8), st.integers(-3, 3))
structures = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=5)),
    max_leaves=25,
)
profiles = st.fixed_dictionaries(
    {},
    optional={
        "name": scalars,
        "sensor": st.one_of(structures, st.fixed_dictionaries({"plugin": st.sampled_from(WORDS)}, optional={k: structures for k in WORDS[:8]})),
        "estimators": st.one_of(structures, st.lists(st.fixed_dictionaries({"plugin": st.sampled_from(WORDS)}), max_size=3)),
        "scene": structures,
        "outputs": structures,
        "run": st.one_of(structures, st.dictionaries(st.sampled_from(["mode", "max_frames", "rate", "write_state", "x"]), scalars)),
        "extends": scalars,
    },
)


def check(text: str | bytes, overrides: list[str] = ()) -> None:
    """Load ``text`` as a profile; only a Profile or a ProfileError of located one-line problems."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "p.yaml"
        (path.write_bytes if isinstance(text, bytes) else lambda t: path.write_text(t, encoding="utf-8"))(text)
        (Path(tmp) / "base.yaml").write_text(VALID[0])
        try:
            profile = load_profile(path, REGISTRY, overrides=list(overrides))
        except ProfileError as exc:
            assert exc.problems, "a ProfileError names at least one problem"
            for line in exc.problems:
                assert "\n" not in line
                assert line.startswith((str(path), str(Path(tmp) / "base.yaml"), "--set")), line
        else:
            assert isinstance(profile, Profile)


@FUZZ
@given(st.text(max_size=300))
def test_random_text(text):
    check(text)


@FUZZ
@given(st.binary(max_size=200))
def test_random_bytes(data):
    check(data)


@FUZZ
@given(profiles)
def test_random_structures_over_the_profile_vocabulary(data):
    check(yaml.safe_dump(data, allow_unicode=True))


def _mutate(text: str, edits: list[tuple[int, int, int, str]]) -> str:
    for kind, a, b, insert in edits:
        n = len(text) + 1
        i, j = sorted((a % n, b % n))
        if kind == 0:  # delete a span
            text = text[:i] + text[j:]
        elif kind == 1:  # insert text
            text = text[:i] + insert + text[i:]
        elif kind == 2:  # replace a span
            text = text[:i] + insert + text[j:]
        else:  # duplicate a span
            text = text[:j] + text[i:j] + text[j:]
    return text


edits = st.lists(
    st.tuples(st.integers(0, 3), st.integers(0, 400), st.integers(0, 400),
              st.one_of(st.sampled_from([":", "-", " ", "\n", "  ", "{", "}", "[", "]", ",", "'", '"', "&a", "*a", "!!binary", "#", "\t", "%"] + WORDS), st.text(max_size=5))),
    min_size=1,
    max_size=5,
)


@FUZZ
@given(st.sampled_from(VALID), edits)
def test_mutated_valid_profiles(text, changes):
    check(_mutate(text, changes))


override_keys = st.lists(st.one_of(st.sampled_from(WORDS), st.integers(0, 4).map(str), st.text(max_size=4)), min_size=0, max_size=4).map(".".join)
override_values = st.one_of(st.sampled_from(["", "1", "-1", "0.05", "[1, 2]", "{plugin: free-space}", "{", "null", "true", "'x"]), st.text(max_size=10))


@FUZZ
@given(st.sampled_from(VALID), st.lists(st.tuples(override_keys, st.sampled_from(["=", "", "=="]), override_values).map("".join), max_size=3))
def test_random_overrides(text, overrides):
    check(text, overrides)


@pytest.mark.parametrize(
    "text",
    [
        "[" * 5000 + "]" * 5000,  # deeper than the YAML parser's recursion
        "a: &x [*x]\n",
        "sensor: !!python/object:os.system {}\n",
        "name: x\nsensor: {plugin: recording, path: x}\nextends: p.yaml\n",  # extends itself
        "sensor:\n  plugin: recording\n  path: x\n\tstart: 1\n",
        "\ufeffsensor: {plugin: recording, path: x}\n",
        "? [a, b]\n: c\n",
        "sensor: {plugin: recording, path: x, intrinsics: {width: 0}}\n",
    ],
)
def test_known_nasty_inputs(text):
    check(text)
