"""Sweep files and sweep cases, without simulation: a value of the wrong type is one
ParameterError (never a TypeError from deep inside), shear = "profile" is refused as not
available in sweeps, and the inputs that were accepted keep meaning what they meant (a
[sweep] without [sweep.grid] is one case of the [parameters] values; a [[cases]] entry does
not take [sweep]'s settings; a grid value overrides a [parameters] one)."""

from __future__ import annotations

from pathlib import Path

import pytest

from granmix import Mixture, Parameters
from granmix.params import ParameterError
from granmix.study.cases import Case, grid_cases
from granmix.study.jobs import load_sweep_config
from granmix.study.mixture_cases import MixtureCase, mixture_grid_cases

TERNARY = "diameters = [1e-4, 2e-4, 3e-4]\nfractions = [0.3, 0.3, 0.4]\n"
MIX = Mixture([1e-4, 2e-4, 3e-4], [0.3, 0.3, 0.4])

WRONG_TYPES = [
    ("t_end", [1.0], "t_end must be a number of seconds in (0, inf), got [1.0]"),
    ("t_end", {"a": 1}, "t_end must be a number of seconds in (0, inf), got {'a': 1}"),
    ("t_end", "abc", "t_end must be a number of seconds in (0, inf), got 'abc'"),
    ("t_end", True, "t_end must be a number of seconds in (0, inf), got True"),
    ("nz", True, "nz=True must be a whole number of cells"),
    ("nz", [60], "nz=[60] must be a whole number of cells"),
    ("ic", ["stable"], "ic=['stable'] is not known"),
    ("ic", {"a": 1}, "ic={'a': 1} is not known"),
]


@pytest.mark.parametrize("name, value, message", WRONG_TYPES)
@pytest.mark.parametrize("kind", ["bidisperse", "N-species"])
def test_a_case_field_of_the_wrong_type_is_one_parameter_error(kind, name, value, message):
    with pytest.raises(ParameterError) as exc:
        if kind == "bidisperse":
            Case(Parameters(), **{name: value})
        else:
            MixtureCase(Parameters(), MIX, **{name: value})
    assert message in str(exc.value)


@pytest.mark.parametrize(
    "name, value, message",
    [
        ("closure", ["schlick2016"], "closure=['schlick2016'] has no N-species form"),
        ("closure", {"a": 1}, "closure={'a': 1} has no N-species form"),
        ("exact", 1, "exact=1 must be true or false"),  # bool is an int: not a bool
        ("exact", "no", "exact='no' must be true or false"),
    ],
)
def test_an_n_species_field_of_the_wrong_type_is_one_parameter_error(name, value, message):
    with pytest.raises(ParameterError) as exc:
        MixtureCase(Parameters(), MIX, **{name: value})
    assert message in str(exc.value)


@pytest.mark.parametrize("method", [["BDF"], {"a": 1}, 1, True])
def test_a_method_that_is_not_a_name_is_one_parameter_error(method):
    with pytest.raises(ParameterError, match="is not known; choose one of: EXTRAP"):
        grid_cases(methods=[method])
    with pytest.raises(ParameterError, match="is not known; choose one of: EXTRAP"):
        mixture_grid_cases({"diameters": [1e-4, 2e-4], "fractions": [0.5, 0.5]}, methods=[method])


def test_a_sweep_case_with_a_measured_shear_profile_is_refused_as_not_in_sweeps():
    p = Parameters(shear="profile")
    for case in (Case(p, nz=60), MixtureCase(p, MIX, nz=60)):
        with pytest.raises(ParameterError) as exc:
            case.validate()
        message = str(exc.value)
        assert 'shear = "profile" is not available in sweeps' in message
        assert "CLI: --shear-profile" not in message  # granmix sweep has no such option


def _load(tmp_path: Path, text: str) -> list:
    cfg = tmp_path / "s.toml"
    cfg.write_text(text)
    return load_sweep_config(cfg)


def test_a_sweep_without_grid_is_one_case_of_the_parameters_and_cases_keep_their_own(tmp_path):
    cases = _load(
        tmp_path,
        "[parameters]\nsize_ratio = 3.0\n[sweep]\nnz = [60]\nic = ['stable', 'unstable']\n"
        "[[cases]]\nsize_ratio = 2.0\n",
    )
    got = [(c.params.size_ratio, c.ic, c.nz) for c in cases]
    assert got == [(3.0, "stable", 60), (3.0, "unstable", 60), (2.0, "stable", 250)]


@pytest.mark.parametrize("composition", ["", TERNARY])
def test_a_grid_value_overrides_a_parameters_value_that_a_sweep_refuses(composition, tmp_path):
    text = f'[parameters]\n{composition}shear = "profile"\n[sweep]\nnz = [60]\n'
    cases = _load(tmp_path, text + '[sweep.grid]\nshear = ["uniform", "band"]\n')
    assert [c.params.shear for c in cases] == ["uniform", "band"]
    with pytest.raises(ParameterError, match=r'\[parameters\] shear = "profile" is not avail'):
        _load(tmp_path, text + "[sweep.grid]\nA = [0.1]\n")


def test_an_n_species_parameter_out_of_range_that_the_grid_overrides_is_accepted(tmp_path):
    cases = _load(tmp_path, f"[parameters]\n{TERNARY}E = -1.0\n[sweep.grid]\nE = [1.0, 2.0]\n")
    assert [c.params.E for c in cases] == [1.0, 2.0]


def test_numbers_written_as_strings_are_still_numbers(tmp_path):
    (case,) = _load(tmp_path, '[parameters]\np0 = "500"\n[sweep]\nt_end = 100\nnz = 60.0\n')
    assert case.params.p0 == 500.0 and case.t_end == 100.0 and case.nz == 60
