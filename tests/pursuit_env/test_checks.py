"""The shared value checks (``pursuit_env.checks``): seeds, options, counts, action arrays.

Includes the generated families of seeds, options and vector-env action dtypes: each case
is either accepted (returned in its plain form) or refused with a ValueError naming the
argument.
"""

import argparse

import numpy as np
import pytest

from pursuit_env.checks import (
    CliParser,
    check_action_array,
    check_fits_memory,
    check_int,
    check_names,
    check_options,
    check_seed,
    flag,
)

# --- seeds -----------------------------------------------------------------------------

GOOD_SEEDS = [0, 1, 7, 2**31, 2**64 + 3, np.int64(5), np.uint8(3), None]
BAD_SEEDS = [-1, -5, "7", 1.5, 1.0, True, False, np.float64(2.0), [1], np.int32(-2), b"1"]


@pytest.mark.parametrize("seed", GOOD_SEEDS, ids=repr)
def test_good_seeds_are_plain_ints(seed):
    out = check_seed(seed)
    assert out == (None if seed is None else int(seed))
    assert out is None or type(out) is int


@pytest.mark.parametrize("seed", BAD_SEEDS, ids=repr)
def test_bad_seeds_are_refused_naming_the_seed(seed):
    with pytest.raises(ValueError, match=r"^seed must be an int >= 0, got "):
        check_seed(seed)


def test_generated_seed_family():
    """Seeded random values of many types: refused iff not a non-negative integer."""
    rng = np.random.default_rng(29)
    makers = [
        lambda: int(rng.integers(-(2**40), 2**40)),
        lambda: float(rng.normal() * 1e3),
        lambda: str(int(rng.integers(0, 100))),
        lambda: np.int64(rng.integers(-100, 100)),
        lambda: bool(rng.integers(2)),
        lambda: complex(rng.normal(), 0),
    ]
    cases = [makers[int(rng.integers(len(makers)))]() for _ in range(200)]
    for s in cases:
        ok = isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0
        if ok:
            assert check_seed(s) == int(s)
        else:
            with pytest.raises(ValueError, match="seed must be an int >= 0"):
                check_seed(s)


# --- options ---------------------------------------------------------------------------

VALID = ("positions",)


def test_options_none_is_empty_and_a_copy_is_returned():
    assert check_options(None, VALID) == {}
    given = {"positions": [[0, 0]]}
    out = check_options(given, VALID)
    assert out == given and out is not given


@pytest.mark.parametrize(
    "options",
    [{"bogus_option": 1}, {"positions": 1, "extra": 2}, {1: 2}, {None: 0}],
    ids=repr,
)
def test_unknown_options_are_refused_listing_the_valid_ones(options):
    with pytest.raises(ValueError, match=r"unknown key\(s\) .*; valid keys: \['positions'\]"):
        check_options(options, VALID)


@pytest.mark.parametrize("options", [[("positions", 1)], "positions", 3], ids=repr)
def test_options_must_be_a_dict(options):
    with pytest.raises(ValueError, match=r"options must be a dict \(valid keys"):
        check_options(options, VALID)


# --- action arrays ---------------------------------------------------------------------

SHAPE = (3, 2, 2)


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int8, np.int64, np.uint16])
def test_real_action_arrays_pass_unchanged(dtype):
    a = np.zeros(SHAPE, dtype)
    out = check_action_array(a, SHAPE)
    assert out is a


@pytest.mark.parametrize(
    "actions",
    [
        np.zeros(SHAPE, complex),
        np.zeros(SHAPE, bool),
        np.zeros(SHAPE, object),
        np.full(SHAPE, "a"),
        np.zeros(SHAPE, np.complex64) + 1j,
    ],
    ids=lambda a: str(a.dtype),
)
def test_complex_boolean_string_object_arrays_are_refused(actions):
    with pytest.raises(ValueError, match=r"actions must hold real numbers .*got dtype"):
        check_action_array(actions, SHAPE)


def test_wrong_shape_and_non_finite_are_refused_naming_the_entry():
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 2, 2\), got \(3, 2\)"):
        check_action_array(np.zeros((3, 2)), SHAPE)
    a = np.zeros(SHAPE)
    a[1, 0, 1] = np.nan
    with pytest.raises(ValueError, match=r"actions\[1, 0, 1\] must be finite"):
        check_action_array(a, SHAPE)


def test_generated_action_dtype_family():
    """Every numpy dtype kind: accepted iff an integer or float dtype."""
    kinds = ["?", "b", "B", "h", "i", "l", "q", "e", "f", "d", "g", "F", "D", "O", "U1", "S1"]
    kinds += ["M8[s]", "m8[s]"]
    for k in kinds:
        a = np.zeros(SHAPE, dtype=k)
        if np.dtype(k).kind in "iuf":
            assert check_action_array(a, SHAPE) is a
        else:
            with pytest.raises(ValueError, match="must hold real numbers"):
                check_action_array(a, SHAPE)


# --- counts, names and flags -----------------------------------------------------------


@pytest.mark.parametrize("value", [0, -2, 1.0, "3", True, None])
def test_counts(value):
    with pytest.raises(ValueError, match=r"^workers must be an integer >= 1, got "):
        check_int(value, "workers", 1)
    assert check_int(np.int16(4), "workers", 1) == 4
    with pytest.raises(ValueError, match=r"workers must be an integer <= 8, got 9"):
        check_int(9, "workers", 1, 8)


def test_names_refuse_empty_and_repeated_lists():
    assert check_names(["a", "b"], "methods") == ["a", "b"]
    with pytest.raises(ValueError, match=r"methods is empty"):
        check_names([], "methods")
    with pytest.raises(ValueError, match=r"methods lists 'a' more than once"):
        check_names(["a", "b", "a"], "methods")
    with pytest.raises(ValueError, match=r"methods: unknown \['c'\]"):
        check_names(["a", "c"], "methods", valid=["a", "b"])


def test_flag_and_parser_give_one_line_and_exit_code_2(capsys):
    ap = CliParser(prog="tool")
    ap.add_argument("--seed", type=flag(check_seed, "seed"), default=0)
    assert ap.parse_args(["--seed", "3"]).seed == 3
    for bad, needle in (("-1", "seed must be an int >= 0, got -1"), ("x", "got 'x'")):
        with pytest.raises(SystemExit) as exc:
            ap.parse_args(["--seed", bad])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("tool: error: argument --seed: ")
        assert needle in err
    with pytest.raises(argparse.ArgumentTypeError):
        flag(check_int, "workers", lo=1)("0")


def test_a_count_beyond_its_memory_is_refused_naming_the_estimate():
    assert check_fits_memory(8, "num_envs", 1e6, budget=10**9) == 8
    with pytest.raises(
        ValueError,
        match=r"num_envs=1000000000000 needs ~9.31e\+08 GiB .* largest num_envs that fits is 1000",
    ):
        check_fits_memory(10**12, "num_envs", 1e6, budget=10**9)
    with pytest.raises(ValueError, match=r"num_envs must be an integer >= 1, got 0"):
        check_fits_memory(0, "num_envs", 1e6)
    with pytest.raises(ValueError, match=r"of physical memory"):
        check_fits_memory(10**15, "num_envs", 1e6)  # a petabyte: more than any machine here
