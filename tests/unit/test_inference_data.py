"""The data of a fit: the CSV contract and the checks at the boundary."""

import numpy as np
import pytest

from granmix import FitData, ParameterError, Parameters, fit, read_data
from granmix.inference.data import read_fit_config
from granmix.inference.space import Space

H = Parameters().layer_height


def _csv(tmp_path, text):
    path = tmp_path / "data.csv"
    path.write_text(text)
    return path


def test_csv_with_every_column(tmp_path):
    path = _csv(
        tmp_path,
        "# a comment line\nexperiment,t,z,phi_s,sigma,dz\n"
        f"a,inf,{H / 2},0.5,0.02,0.001\nb,100,0.01,0.9,0.03,0\n",
    )
    d = read_data(path)
    assert len(d) == 2 and d.experiments == ["a", "b"]
    assert np.isinf(d.t[0]) and d.t[1] == 100.0
    np.testing.assert_allclose(d.sigma, [0.02, 0.03])
    np.testing.assert_allclose(d.dz, [0.001, 0.0])
    assert d.steady.tolist() == [True, False]


def test_no_sigma_and_no_experiment_column(tmp_path):
    d = read_data(_csv(tmp_path, "t,z,phi_s\ninf,0.01,0.9\ninf,0.02,0.8\n"))
    assert d.sigma is None and d.experiments == [""] and np.all(d.dz == 0)


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        ("t,z,phi_s\n", "no rows"),
        ("", "empty"),
        ("t,z,phi_s\ninf,0.01,nan\n", "phi_s is NaN"),
        ("t,z,phi_s\nnan,0.01,0.5\n", "t is NaN"),
        ("t,z,phi_s\ninf,0.01,1.6\n", "phi_s=1.6 is outside"),
        ("t,z,phi_s\ninf,0.01,-0.4\n", "phi_s=-0.4 is outside"),
        ("t,z,phi_s,sigma\ninf,0.01,0.5,-0.1\n", "sigma=-0.1 is outside"),
        ("t,z,phi_s,sigma\ninf,0.01,0.5,0\n", "sigma=0 is outside"),
        ("t,z,phi_s\n-5,0.01,0.5\n", "t=-5 is outside"),
        ("t,z,phi_s\ninf,0.01,abc\n", "'abc' is not a number"),
        ("t,z\ninf,0.01\n", "no column 'phi_s'"),
        ("t,z,phi_s,colour\ninf,0.01,0.5,red\n", "unknown column 'colour'.*phi_s[^(]*$"),
        ("t;z;phi_s\ninf;0.01;0.5\n", "separated by ';': separate them by commas"),
        ("t,z,phi_s\ninf,0.01\n", "2 values for 3 columns"),
        ("t,z,phi_s,dz\ninf,0.01,0.5,-1\n", "dz=-1 is outside"),
    ],
)
def test_bad_data_is_one_clear_error(tmp_path, text, expect):
    with pytest.raises(ParameterError, match=expect) as info:
        read_data(_csv(tmp_path, text))
    assert "\n" not in str(info.value)


def test_heights_outside_the_layer_are_refused():
    layers = {"": Parameters()}
    FitData.from_arrays([np.inf], [H], [0.1]).check_heights(layers)  # the top itself is fine
    with pytest.raises(ParameterError, match="outside the layer"):
        FitData.from_arrays([np.inf], [1.01 * H], [0.1]).check_heights(layers)
    with pytest.raises(ParameterError, match="outside the layer"):
        FitData.from_arrays([np.inf], [-1e-3], [0.1]).check_heights(layers)
    with pytest.raises(ParameterError, match="slab"):  # the slab pokes through the base
        FitData.from_arrays([np.inf], [1e-3], [0.9], dz=[4e-3]).check_heights(layers)


@pytest.mark.parametrize(
    ("names", "expect"),
    [
        ("A,Q", "unknown parameter 'Q'"),
        ("A,closure", "model choice"),
        ("A,A", "twice"),
        ("", "at least one"),
        (",", "at least one"),
        ("B,", r"--fit has an empty name at position 2 in 'B,'"),
        ("A,,E", r"empty name at position 2 in 'A,,E'"),
        (" ,B", r"empty name at position 1 in ' ,B'"),
    ],
)
def test_fitted_names_are_checked(names, expect):
    with pytest.raises(ParameterError, match=expect):
        Space.of(names.split(","))
    with pytest.raises(ParameterError, match=expect):  # the same from the string itself
        Space.of(names)


def test_fitted_names_from_python():
    assert Space.of("A, B").names == ("A", "B") == Space.of(["A", " B"]).names
    with pytest.raises(ParameterError, match="must be text, got 3"):
        Space.of(["A", 3])
    with pytest.raises(ParameterError, match="expected parameter names"):
        Space.of(None)
    d = FitData.from_arrays([np.inf] * 3, [0.01, 0.02, 0.03], [0.9, 0.5, 0.1])
    with pytest.raises(ParameterError, match="empty name at position 2 in 'B,'"):
        fit(d, "B,")


def test_a_duplicated_column_is_named(tmp_path):
    with pytest.raises(ParameterError) as info:
        read_data(_csv(tmp_path, "t,z,phi_s,z\ninf,0.01,0.5,0.01\n"))
    msg = str(info.value)
    assert "column 'z' is named twice (columns 2 and 4)" in msg and "line 1" in msg


def test_messages_name_the_files_line_as_an_editor_shows_it(tmp_path):
    # line 1 a comment, line 2 the header, line 3 a row, line 4 blank, line 5 the bad row:
    # the reader's own check (a cell that is no number) and the checks of FitData (range,
    # heights) all count the same lines
    head = "# measured 2024\nt,z,phi_s\ninf,0.01,0.5\n\n"
    cases = [
        ("inf,0.02,abc\n", "line 5: phi_s='abc' is not a number"),
        ("inf,0.02,1.6\n", "line 5: phi_s=1.6 is outside"),
        ("-3,0.02,0.5\n", "line 5: t=-3 is outside"),
        ("inf,0.02\n", "line 5: 2 values for 3 columns"),
    ]
    for row, expect in cases:
        with pytest.raises(ParameterError) as info:
            read_data(_csv(tmp_path, head + row))
        assert expect in str(info.value) and "row" not in str(info.value), row
    d = read_data(_csv(tmp_path, head + "inf,0.5,0.5\n"))
    assert d.lines.tolist() == [3, 5]
    with pytest.raises(ParameterError, match="line 5: z=0.5 m is outside the layer"):
        d.check_heights({"": Parameters()})
    # data given as arrays have no lines: their messages count rows from 1
    with pytest.raises(ParameterError, match="row 2: phi_s=1.6 is outside"):
        FitData.from_arrays([np.inf, np.inf], [0.01, 0.02], [0.5, 1.6])


def test_spaces_round_trip_and_keep_ranges():
    s = Space.of(["A", "size_ratio", "small_fraction"])
    x = np.array([0.108, 2.0, 0.3])
    np.testing.assert_allclose(s.to_x(s.to_theta(x)), x, rtol=1e-14)
    far = s.to_x(np.array([-20.0, -20.0, 20.0]))
    assert far[0] > 0 and far[1] > 1 and far[2] < 1


def test_config_with_experiments(tmp_path):
    cfg = tmp_path / "fit.toml"
    cfg.write_text('ic = "mixed"\np0 = 800.0\n[experiments.fast]\nu0 = 2.0\nic = "stable"\n')
    values, run, exps = read_fit_config(cfg)
    assert values == {"p0": 800.0} and run == {"ic": "mixed"}
    assert exps["fast"].values == {"u0": 2.0} and exps["fast"].ic == "stable"
    cfg.write_text("[experiments.fast]\nspeed = 2.0\n")
    with pytest.raises(ParameterError, match="unknown key 'speed'"):
        read_fit_config(cfg)


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        (
            '[experiments.slow]\nu0 = "fast"\n',
            "[experiments.slow]: u0 must be a real number, got 'fast'",
        ),
        (
            "[experiments.slow]\nu0 = true\n",
            "[experiments.slow]: u0 must be a real number, got True",
        ),
        ("[experiments.slow]\nu0 = [1.0]\n", "[experiments.slow]: u0 must be a real number"),
        ('[experiments.slow]\nu0 = "inf"\n', "[experiments.slow]: u0 must be finite"),
        ("[experiments.slow]\nclosure = 3\n", "[experiments.slow]: closure must be text"),
        ('[experiments."a b"]\nic = "no"\n', "[experiments.\"a b\"]: ic='no' is not known"),
        ("[experiments]\nslow = 3\n", "experiments.slow = 3 is not a table"),
        ('u0 = "fast"\n', ": u0 must be a real number, got 'fast'"),
        ("diameters = [1e-4, 2e-4]\n", ": diameters describes an N-species mixture"),
    ],
)
def test_config_errors_name_the_file_and_the_table(tmp_path, text, expect):
    cfg = tmp_path / "fit1.toml"
    cfg.write_text(text)
    with pytest.raises(ParameterError) as info:
        read_fit_config(cfg)
    msg = str(info.value)
    assert msg.startswith(f"config {str(cfg)!r}") and expect in msg, msg
    assert "\n" not in msg


def test_conditions_out_of_range_name_the_file_and_the_table(tmp_path):
    d = FitData.from_arrays(
        [np.inf] * 3, [0.01, 0.04, 0.08], [0.9, 0.5, 0.1], sigma=[0.02] * 3,
        experiment=["slow"] * 3,
    )  # fmt: skip
    cfg = tmp_path / "fit1.toml"
    cfg.write_text("[experiments.slow]\nu0 = -1.0\n")
    _, _, exps = read_fit_config(cfg)  # a number: fine here; its range is checked with the rest
    with pytest.raises(ParameterError) as info:
        fit(d, "B", experiments=exps)
    assert str(info.value).startswith(f"config {str(cfg)!r} [experiments.slow]: u0=-1 is outside")
    with pytest.raises(ParameterError, match=r"^experiments\['slow'\]: u0=-1 is outside"):
        fit(d, "B", experiments={"slow": {"u0": -1.0}})
    with pytest.raises(ParameterError, match=r"^experiments\['slow'\]: ic='up' is not known"):
        fit(d, "B", experiments={"slow": {"ic": "up"}})
    cfg.write_text("[experiments.fast]\nu0 = 2.0\n")
    with pytest.raises(
        ParameterError, match=r"\[experiments.fast\]: experiment 'fast' has no rows"
    ):
        fit(d, "B", experiments=read_fit_config(cfg)[2])
