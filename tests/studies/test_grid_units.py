"""The grid's parts one by one: labels, axes, dotted keys, parameter paths, nested replacement, and
the figures of a sweep.

No study runs here; each test calls one function of :mod:`toolbox.studies.grid` with a value
chosen so that its result (a label, a path, a whole message) has one right spelling.
"""

import dataclasses
import logging
import warnings

import matplotlib.colors
import numpy as np
import pandas as pd
import pytest

import toolbox
from toolbox.controllers import MFAC, MFACLaw
from toolbox.errors import ConfigurationError, DeprecatedNameWarning, ParameterError
from toolbox.network import BernoulliDoS, ConstantScaling, InverseTimeScaling
from toolbox.studies.grid import (
    GridAxis,
    _label,
    check_distinct_parameters,
    flatten_grid,
    parameter_path,
    replace_path,
)
from toolbox.studies.sweep_figures import plot_heatmap, plot_metric_sweep


@dataclasses.dataclass(frozen=True)
class _UserPart:
    """A dataclass from outside the toolbox: its plain data carries ``module`` and ``fingerprint``."""

    __fingerprint__ = "user-part-1"
    gain: float = 0.5
    name: str = "p"


@dataclasses.dataclass(frozen=True)
class _Empty:
    """A dataclass without fields."""


def test_labels_of_numbers_objects_and_other_values():
    """Numbers are written as ``%g`` (booleans are not numbers), a configuration object as
    ``Kind(field=value, ...)`` with its numbers as ``%g``, anything else as ``str``."""
    assert _label(0.25) == "0.25" and _label(3) == "3" and _label(1e-7) == "1e-07"
    assert _label(True) == "True" and _label("hold") == "hold"
    assert _label(ConstantScaling(0.25)) == "ConstantScaling(value=0.25)"
    assert _label(InverseTimeScaling()) == "InverseTimeScaling()"
    assert _label(toolbox.scenarios.paper().network.quantizer) == "UniformQuantizer(step=1, levels=inf)"
    # a class is not a configuration object: it is named as str() names it
    assert _label(ConstantScaling) == str(ConstantScaling)


def test_a_user_part_is_labelled_by_its_parameters_only():
    """A user's dataclass carries its module and declared fingerprint in its plain data; the
    label leaves both out and keeps the fields, a string field as written (not ``%g``)."""
    assert _label(_UserPart(0.125, "a")) == "_UserPart(gain=0.125, name=a)"


def test_an_axis_keeps_its_values_as_a_tuple_and_makes_string_labels():
    """A list of values becomes a tuple; labels given as numbers are stored as strings, and
    without labels each value gets its own."""
    axis = GridAxis("controller.lam", [1.0, 2.5])
    assert axis.values == (1.0, 2.5) and type(axis.values) is tuple
    assert axis.labels == ("1", "2.5")
    labelled = GridAxis("steps", (10, 20), (1, 2))
    assert labelled.labels == ("1", "2") and all(type(s) is str for s in labelled.labels)


@pytest.mark.parametrize(
    "key, values, labels, message",
    [
        ("", (1.0,), (), "grid: invalid key ''; expected a dotted parameter name"),
        (5, (1.0,), (), "grid: invalid key 5; expected a dotted parameter name"),
        ("a.", (1.0,), (), "grid: invalid key 'a.'; expected a dotted parameter name"),
        (".a", (1.0,), (), "grid: invalid key '.a'; expected a dotted parameter name"),
        ("lam", (), (), "grid key 'lam': needs a non-empty list of values, got ()"),
        ("lam", 1.0, (), "grid key 'lam': needs a non-empty list of values, got 1.0"),
        ("lam", "ab", (), "grid key 'lam': needs a non-empty list of values, got 'ab'"),
        ("lam", (1.0, 2.0), ("a",), "grid key 'lam': labels ('a',) must be distinct, one per value"),
        ("lam", (1.0,), ("a", "b"), "grid key 'lam': labels ('a', 'b') must be distinct, one per value"),
        ("lam", (1.0, 2.0), ("a", "a"), "grid key 'lam': labels ('a', 'a') must be distinct, one per value"),
        # two values with the same default label
        ("lam", (1.0, 1), (), "grid key 'lam': labels ('1', '1') must be distinct, one per value"),
    ],
)
def test_a_bad_axis_gets_its_whole_message(key, values, labels, message):
    """Each check of an axis names the key and what is wrong with it, in full."""
    with pytest.raises(ConfigurationError) as info:
        GridAxis(key, values, labels)
    assert str(info.value) == message


def test_an_axis_is_numeric_only_if_every_value_is_a_number():
    """Booleans and objects put the axis on a categorical scale; integers and floats do not."""
    assert GridAxis("steps", (10, 20.5)).numeric
    assert not GridAxis("flag", (True, False)).numeric
    assert not GridAxis("x", (1.0, "b")).numeric
    assert not GridAxis("x", ("b", 1.0)).numeric


def test_an_axis_from_data_builds_tables_and_takes_their_labels():
    """A table with a ``kind`` is built (its ``label`` removed first); a label may be a number
    (stored as its string); plain values keep their default labels."""
    axis = GridAxis.from_data("controller.receiver.scaling",
                              [{"kind": "ConstantScaling", "value": 0.5, "label": 7}, {"kind": "InverseTimeScaling"}])
    assert axis.values == (ConstantScaling(0.5), InverseTimeScaling())
    assert axis.labels == ("7", "InverseTimeScaling()")
    with pytest.raises(ConfigurationError, match=r"grid\.controller\.lam\[1\]"):  # a bad table names its place
        GridAxis.from_data("controller.lam", [1.0, {"kind": "NoSuchKind"}])
    plain = GridAxis.from_data("controller.lam", [1.0, 2.0])
    assert plain.values == (1.0, 2.0) and plain.labels == ("1", "2")


@pytest.mark.parametrize(
    "values, message",
    [
        ((1.0, 2.0), "grid key 'lam': expected a list of values, got (1.0, 2.0)"),
        (1.0, "grid key 'lam': expected a list of values, got 1.0"),
        ([1.0, {"value": 2.0}], "grid.lam[1]: a table value needs a 'kind' key, got {'value': 2.0}"),
        ([{"value": 2.0, "label": "x"}], "grid.lam[0]: a table value needs a 'kind' key, got {'value': 2.0}"),
    ],
)
def test_bad_axis_data_gets_its_whole_message(values, message):
    """Data that is not a list, or a table without a ``kind``, is refused naming the key and
    the position of the value."""
    with pytest.raises(ConfigurationError) as info:
        GridAxis.from_data("lam", values)
    assert str(info.value) == message


def test_flatten_grid_joins_nested_tables_into_dotted_keys():
    """Nested tables become dotted keys at any depth; a table with a ``kind`` is a value."""
    table = {"network": {"attack": {"arrival_prob": [0.1]}, "quantizer.step": [1.0]},
             "controller.lam": [2.0], "scaling": {"kind": "InverseTimeScaling"}}
    assert flatten_grid(table) == {"network.attack.arrival_prob": [0.1], "network.quantizer.step": [1.0],
                                   "controller.lam": [2.0], "scaling": {"kind": "InverseTimeScaling"}}
    assert flatten_grid({"lam": [1.0]}, "controller.") == {"controller.lam": [1.0]}


def test_flatten_grid_refuses_an_empty_table_and_a_key_given_twice():
    """An empty nested table and a key spelled both quoted and as nested tables are errors
    naming the dotted key."""
    with pytest.raises(ConfigurationError) as info:
        flatten_grid({"network": {"attack": {}}})
    assert str(info.value) == "grid key 'network.attack': empty table"
    with pytest.raises(ConfigurationError) as info:
        flatten_grid({"network.step": [1.0], "network": {"step": [2.0]}})
    assert str(info.value) == "grid key 'network.step' is given twice (once quoted, once as dotted keys?)"


def test_parameter_paths_spell_each_parameter_one_way():
    """The scenario prefix is optional, a controller's law parameter may skip ``law``, and an
    old parameter name is its new one."""
    assert parameter_path("network.attack.arrival_prob") == ("scenario", "network", "attack", "arrival_prob")
    assert parameter_path("scenario.network.attack.arrival_prob") == parameter_path("network.attack.arrival_prob")
    assert parameter_path("network.attack.success_prob") == parameter_path("network.attack.arrival_prob")
    assert parameter_path("steps") == ("scenario", "steps")
    assert parameter_path("controller.lam") == ("controller", "law", "lam")
    assert parameter_path("controller.law.lam") == ("controller", "law", "lam")
    assert parameter_path("controller.receiver.scaling") == ("controller", "receiver", "scaling")
    assert parameter_path("controller") == ("controller",)
    assert parameter_path("controller.x", frozenset({"x"})) == ("controller", "x")


def test_distinct_parameters_are_told_by_the_controller_fields_given():
    """With ``x`` a controller field, ``controller.x`` is not ``controller.law.x``; with the
    default fields (``x`` a law parameter) they are the same parameter."""
    check_distinct_parameters(["controller.x", "controller.law.x"], frozenset({"x", "law"}))
    with pytest.raises(ConfigurationError, match="name the same parameter"):
        check_distinct_parameters(["controller.x", "controller.law.x"])


@pytest.mark.parametrize(
    "keys, message",
    [
        (["controller.lam", "controller.law.lam"],
         "grid keys 'controller.lam' and 'controller.law.lam' name the same parameter; keep one"),
        (["network.attack", "steps", "network.attack.arrival_prob"],
         "grid keys 'network.attack' and 'network.attack.arrival_prob' overlap (one sets a part of the other); "
         "keep one"),
        (["network.attack.arrival_prob", "network.attack"],
         "grid keys 'network.attack.arrival_prob' and 'network.attack' overlap (one sets a part of the other); "
         "keep one"),
        (["steps", "network.attack.success_prob", "scenario.network.attack.arrival_prob"],
         "grid keys 'network.attack.success_prob' and 'scenario.network.attack.arrival_prob' name the same "
         "parameter; keep one"),
    ],
)
def test_keys_naming_one_parameter_or_a_part_of_another_are_refused(keys, message):
    """Two keys of one parameter, or one of a part of the other's, in either order and not
    next to each other, are refused naming both."""
    with pytest.raises(ConfigurationError) as info:
        check_distinct_parameters(keys)
    assert str(info.value) == message


def test_distinct_keys_pass():
    """Parameters that only share a prefix of their names are distinct."""
    check_distinct_parameters(["network.attack.arrival_prob", "network.quantizer.step", "controller.lam",
                               "controller.receiver.scaling", "steps"])
    check_distinct_parameters([])


def test_replace_path_sets_nested_fields_and_law_parameters():
    """A dotted path is set by nested replacement; on a controller, a law parameter needs no
    ``law`` and the rest of the controller is kept."""
    scenario = toolbox.scenarios.paper()
    out = replace_path(scenario, ("network", "attack", "arrival_prob"), 0.25, "k", "w")
    assert out.network.attack == BernoulliDoS(0.25) and out.network.quantizer == scenario.network.quantizer
    ctrl = MFAC.paper(label="m")
    for parts in (("lam",), ("law", "lam")):
        new = replace_path(ctrl, parts, 7.0, "controller.lam", "w")
        assert isinstance(new.law, MFACLaw) and new.law.lam == 7.0 and new.label == "m"
        assert new.law.eta == ctrl.law.eta
    assert replace_path(ctrl, ("label",), "z", "controller.label", "w").label == "z"


def test_replace_path_takes_an_old_name_with_one_warning_naming_the_key():
    """An old parameter name sets the new one and warns once, naming the key, the class and
    both names."""
    attack = BernoulliDoS(0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = replace_path(attack, ("success_prob",), 0.75, "network.attack.success_prob", "scenario 'a'")
    assert out == BernoulliDoS(0.75)
    mine = [w for w in caught if issubclass(w.category, DeprecatedNameWarning)]
    assert len(mine) == 1
    assert str(mine[0].message) == ("grid key 'network.attack.success_prob': 'success_prob' is the old name of "
                                    "BernoulliDoS's 'arrival_prob'; use arrival_prob")


def test_the_old_name_warning_is_said_once_wherever_it_comes_from():
    """The warning goes to the toolbox's one shared registry (``once``), so under the
    "default" action the same key warns once per configuration, not once per module."""
    from toolbox.errors import _ONCE_REGISTRY

    key = "network.attack.success_prob"
    text = (f"grid key {key!r}: 'success_prob' is the old name of BernoulliDoS's 'arrival_prob'; use arrival_prob")
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("default")
        replace_path(BernoulliDoS(0.5), ("success_prob",), 0.75, key, "w")
        assert any(isinstance(k, tuple) and k[0] == text and k[1] is DeprecatedNameWarning for k in _ONCE_REGISTRY)


def test_replace_path_names_the_parameters_a_part_has():
    """An unknown name is refused naming the key, the class, where it is and every parameter
    the class has; a class without parameters says so; a value that is not a dataclass has
    none."""
    with pytest.raises(ConfigurationError) as info:
        replace_path(BernoulliDoS(0.5), ("nope",), 1.0, "network.attack.nope", "scenario 'a'")
    assert str(info.value) == ("grid key 'network.attack.nope': BernoulliDoS of scenario 'a' has no parameter "
                               "'nope'; allowed: arrival_prob")
    with pytest.raises(ConfigurationError) as info:
        replace_path(_UserPart(), ("zeta",), 1.0, "k.zeta", "w")
    assert str(info.value) == "grid key 'k.zeta': _UserPart of w has no parameter 'zeta'; allowed: gain, name"
    with pytest.raises(ConfigurationError) as info:
        replace_path(_Empty(), ("a",), 1.0, "k.a", "w")
    assert str(info.value) == "grid key 'k.a': _Empty of w has no parameter 'a'; allowed: (none: it has no parameters)"
    with pytest.raises(ConfigurationError) as info:
        replace_path(toolbox.scenarios.paper(), ("steps", "x"), 1, "steps.x", "scenario 'a'")
    assert str(info.value) == ("grid key 'steps.x': int of scenario 'a' has no parameter 'x'; allowed: "
                               "(none: it has no parameters)")


def test_replace_path_renames_a_parameter_error_after_the_key():
    """A value the class refuses is reported under the grid key: the key alone when the
    class names the parameter set, the key and the class's own name otherwise."""
    with pytest.raises(ParameterError) as info:
        replace_path(BernoulliDoS(0.5), ("arrival_prob",), 1.5, "network.attack.arrival_prob", "w")
    assert info.value.name == "network.attack.arrival_prob" and info.value.value == 1.5
    assert info.value.allowed == "in [0, 1]"
    scenario = toolbox.scenarios.paper()
    with pytest.raises(ParameterError) as info:
        replace_path(scenario, ("network", "attack", "arrival_prob"), -1.0, "network.attack.arrival_prob", "w")
    assert info.value.name == "network.attack.arrival_prob"
    # an old name is checked as the new one it sets: the key alone
    with pytest.raises(ParameterError) as info, pytest.warns(DeprecatedNameWarning):
        replace_path(BernoulliDoS(0.5), ("success_prob",), 2.0, "network.attack.success_prob", "w")
    assert info.value.name == "network.attack.success_prob"

    @dataclasses.dataclass(frozen=True)
    class Coupled:
        lo: float = 0.0
        hi: float = 1.0

        def __post_init__(self):
            if not self.lo < self.hi:
                raise ParameterError("hi", self.hi, f"> lo = {self.lo}")

    # the class names a parameter other than the one set: both are in the name
    with pytest.raises(ParameterError) as info:
        replace_path(Coupled(), ("lo",), 2.0, "k.lo", "w")
    assert (info.value.name, info.value.value, info.value.allowed) == ("k.lo (hi)", 1.0, "> lo = 2.0")


def test_replace_path_reports_a_type_error_as_a_configuration_error():
    """A value the dataclass cannot take at all (a type error in its constructor) is a
    configuration error naming the key and the value."""

    @dataclasses.dataclass(frozen=True)
    class Strict:
        n: int = 1

        def __post_init__(self):
            if not isinstance(self.n, int):
                raise TypeError("n must be an int")

    with pytest.raises(ConfigurationError) as info:
        replace_path(Strict(), ("n",), "x", "k.n", "w")
    assert str(info.value) == "grid key 'k.n' = 'x': n must be an int"


# -- the figures of a sweep ---------------------------------------------------------------------------------------

def _summary(means, cis=None, key="h", values=(0.3, 0.6), by=("A",)):
    rows = []
    k = 0
    for name in by:
        for v in values:
            rows.append({"scenario": "x", key: v, "controller": name, "mae_mean": means[k],
                         "mae_ci": 0.5 if cis is None else cis[k]})
            k += 1
    return pd.DataFrame(rows)


def test_a_sweep_line_is_labelled_styled_and_banded_in_its_own_colour():
    """Axis labels and the default title name the key and metric; each line has round
    markers, its band the line's colour at 20 % opacity; a missing interval draws no band
    width; the legend and a light grid are drawn."""
    fig = plot_metric_sweep(_summary([1.0, 2.0], cis=[np.nan, 0.25]), "h", "mae")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "h" and ax.get_ylabel() == "mae (mean, 95 % band)"
    assert ax.get_title() == "mae against h"
    (line,) = ax.get_lines()
    assert line.get_marker() == "o" and line.get_markersize() == 3.5 and line.get_linewidth() == 1.2
    band = ax.collections[0]
    assert band.get_alpha() == 0.2
    np.testing.assert_array_equal(band.get_facecolor()[0][:3], matplotlib.colors.to_rgb(line.get_color()))
    ys = band.get_paths()[0].vertices[:, 1]
    assert ys.min() == pytest.approx(1.0) and ys.max() == pytest.approx(2.25)
    assert ax.get_legend() is not None and [t.get_text() for t in ax.get_legend().get_texts()] == ["A"]
    assert ax.xaxis.get_gridlines()[0].get_visible() and ax.xaxis.get_gridlines()[0].get_alpha() == 0.3
    assert fig.get_size_inches().tolist() == [7.0, 3.8]
    assert plot_metric_sweep(_summary([1.0, 2.0]), "h", "mae", title="T").axes[0].get_title() == "T"


def test_the_log_scale_is_chosen_for_positive_means_spanning_more_than_two_decades():
    """Log scale by default only if every finite mean is positive and the largest is more
    than 100 times the smallest; a band is then cut at a tenth of the smallest mean."""
    log = plot_metric_sweep(_summary([1.0, 100.5], cis=[5.0, 0.5]), "h", "mae").axes[0]
    assert log.get_yscale() == "log"
    assert log.collections[0].get_paths()[0].vertices[:, 1].min() == pytest.approx(0.1)
    for means in ([1.0, 100.0], [0.0, 500.0], [-1.0, 500.0]):
        assert plot_metric_sweep(_summary(means), "h", "mae").axes[0].get_yscale() == "linear"
    # non-finite means are left out of the choice
    assert plot_metric_sweep(_summary([1.0, 500.0, np.inf], values=(0.3, 0.6, 0.9)), "h",
                             "mae").axes[0].get_yscale() == "log"
    assert plot_metric_sweep(_summary([np.nan, np.nan]), "h", "mae").axes[0].get_yscale() == "linear"
    forced = plot_metric_sweep(_summary([1.0, 2.0], cis=[5.0, 0.5]), "h", "mae", logy=True).axes[0]
    assert forced.get_yscale() == "log"
    assert forced.collections[0].get_paths()[0].vertices[:, 1].min() == pytest.approx(0.1)
    lin = plot_metric_sweep(_summary([1.0, 2.0], cis=[5.0, 0.5]), "h", "mae", logy=False).axes[0]
    assert lin.collections[0].get_paths()[0].vertices[:, 1].min() == pytest.approx(-4.0)


def test_a_categorical_sweep_places_values_at_their_grid_positions():
    """Labels are placed at 0, 1, ... in grid order, written as strings, turned by 20°."""
    fig = plot_metric_sweep(_summary([1.0, 2.0, 3.0], key="s", values=("b", "a", "c")), "s", "mae", numeric=False)
    ax = fig.axes[0]
    np.testing.assert_array_equal(ax.get_lines()[0].get_xdata(), [0.0, 1.0, 2.0])
    labels = ax.get_xticklabels()
    assert [t.get_text() for t in labels] == ["b", "a", "c"] and labels[0].get_rotation() == 20
    assert labels[0].get_horizontalalignment() == "right"


def _grid_summary(values):
    rows = []
    for c, name in enumerate(("A", "B")):
        for i, a in enumerate((1, 2)):
            for j, b in enumerate(("p", "q")):
                rows.append({"scenario": "x", "a": a, "b": b, "controller": name, "mae_mean": values[c][i][j]})
    return pd.DataFrame(rows)


def test_a_heat_map_labels_its_cells_panels_and_axes():
    """Each cell shows its mean to three digits, dark on the bright end (above 60 % of the
    shared range), light elsewhere; a missing cell shows nothing; panels are titled by
    controller, rows and columns named by the keys, the colour bar by the metric."""
    values = [[[0.0, 1.234567], [np.nan, 10.0]], [[7.0, 6.0], [2.0, 3.0]]]
    fig = plot_heatmap(_grid_summary(values), ("a", "b"), "mae")
    panels = [ax for ax in fig.axes if ax.images]
    assert [ax.get_title() for ax in panels] == ["A", "B"]
    texts = {(t.get_position(), t.get_text()): t.get_color() for t in panels[0].texts}
    assert texts == {((0, 0), "0"): "w", ((1, 0), "1.23"): "w", ((1, 1), "10"): "k"}
    colors = {t.get_text(): t.get_color() for t in panels[1].texts}
    assert colors == {"7": "k", "6": "w", "2": "w", "3": "w"}  # 6 is exactly 60 % of 0 .. 10
    assert all(t.get_fontsize() == 6 and t.get_ha() == "center" and t.get_va() == "center" for t in panels[0].texts)
    assert panels[0].get_ylabel() == "a" and panels[0].get_xlabel() == "b" and panels[1].get_xlabel() == "b"
    assert [t.get_text() for t in panels[0].get_xticklabels()] == ["p", "q"]
    assert [t.get_text() for t in panels[0].get_yticklabels()] == ["1", "2"]
    assert panels[0].get_xticklabels()[0].get_rotation() == 30
    assert panels[0].images[0].origin == "lower" and panels[0].images[0].get_cmap().name == "viridis"
    bar = [ax for ax in fig.axes if not ax.images and ax.get_ylabel()]
    assert [ax.get_ylabel() for ax in bar] == ["mae (mean)"]
    assert fig._suptitle.get_text() == "mae over a × b"
    assert fig.get_size_inches().tolist() == pytest.approx([3.6 * 2 + 1.0, 0.45 * 2 + 1.8])
    assert plot_heatmap(_grid_summary(values), ("a", "b"), "mae", title="T")._suptitle.get_text() == "T"


def test_a_flat_heat_map_is_light_and_an_empty_one_has_a_unit_scale():
    """Equal means are all drawn light (no range); a map with no finite mean gets the
    colour scale 0 .. 1."""
    fig = plot_heatmap(_grid_summary([[[2.0, 2.0], [2.0, 2.0]]] * 2), ("a", "b"), "mae")
    assert {t.get_color() for ax in fig.axes for t in ax.texts} == {"w"}
    empty = plot_heatmap(_grid_summary([[[np.nan] * 2] * 2] * 2), ("a", "b"), "mae")
    assert [ax for ax in empty.axes if ax.images][0].images[0].get_clim() == (0.0, 1.0)


def test_sweep_figures_write_one_figure_per_scenario_and_metric(monkeypatch, tmp_path, caplog):
    """A one-key grid gives a line plot per scenario and metric, named after the key (dots
    as underscores) and titled by scenario and metric; a two-key grid a heat map; three
    keys none (logged); without ``metrics``, every metric the summary holds."""
    import toolbox.studies.sweep_figures as sweep

    saved = []
    monkeypatch.setattr(sweep, "save_figure", lambda fig, path: saved.append((fig, path)) or path)
    one = pd.concat([_summary([1.0, 2.0], key="n.h"), _summary([3.0, 4.0], key="n.h").assign(scenario="y")])
    one["rmse_mean"], one["rmse_ci"] = 1.0, 0.1
    paths = sweep.sweep_figures(one, (GridAxis("n.h", (0.3, 0.6)),), ["mae", "ise"], tmp_path)
    assert paths == [tmp_path / "x_mae_vs_n_h.png", tmp_path / "y_mae_vs_n_h.png"]
    assert [f.axes[0].get_title() for f, _ in saved] == ["x: mae", "y: mae"]
    np.testing.assert_array_equal(saved[0][0].axes[0].get_lines()[0].get_xdata(), [0.3, 0.6])  # a numeric axis
    saved.clear()
    paths = sweep.sweep_figures(one, (GridAxis("n.h", (0.3, 0.6)),), None, tmp_path)
    assert [p.name for p in paths] == ["x_mae_vs_n_h.png", "x_rmse_vs_n_h.png", "y_mae_vs_n_h.png",
                                       "y_rmse_vs_n_h.png"]
    cat = _summary([1.0, 2.0], key="s", values=("u", "v"))
    sweep.sweep_figures(cat, (GridAxis("s", ("u", "v")),), ["mae"], tmp_path)
    assert [t.get_text() for t in saved[-1][0].axes[0].get_xticklabels()] == ["u", "v"]
    two = _grid_summary([[[1.0, 2.0], [3.0, 4.0]]] * 2)
    paths = sweep.sweep_figures(two, (GridAxis("a", (1, 2)), GridAxis("b", ("p", "q"))), ["mae"], tmp_path)
    assert paths == [tmp_path / "x_mae_heatmap.png"] and saved[-1][0]._suptitle.get_text() == "x: mae"
    axes3 = (GridAxis("a", (1,)), GridAxis("b", (2,)), GridAxis("c", (3,)))
    with caplog.at_level(logging.INFO, logger="toolbox.studies.sweep_figures"):
        assert sweep.sweep_figures(two, axes3, ["mae"], tmp_path) == []
    assert [r.getMessage() for r in caplog.records] == [
        "sweep figures: 3 grid keys; only one- and two-key grids are plotted"]


def test_a_summary_without_the_columns_a_figure_needs_is_refused_naming_them():
    """The missing columns and the ones needed are in the message."""
    with pytest.raises(ParameterError) as info:
        plot_heatmap(_grid_summary([[[1.0] * 2] * 2] * 2).drop(columns="b"), ("a", "b"), "mae")
    assert info.value.name == "summary" and info.value.value == "missing columns ['b']"
    assert info.value.allowed == "a summary with ['a', 'b', 'controller', 'mae_mean']"


def test_sweep_lines_panels_and_scenarios_keep_their_study_order():
    """Lines, heat-map panels and the scenarios' figures follow the order of the rows (the
    study's order), not the alphabet."""
    import toolbox.studies.sweep_figures as sweep

    line = plot_metric_sweep(_summary([1.0, 2.0, 3.0, 4.0], by=("Z", "A")), "h", "mae").axes[0]
    assert [ln.get_label() for ln in line.get_lines()] == ["Z", "A"]
    rows = _grid_summary([[[1.0, 2.0], [3.0, 4.0]]] * 2)
    rows["controller"] = rows["controller"].map({"A": "Z", "B": "A"})
    panels = [ax for ax in plot_heatmap(rows, ("a", "b"), "mae").axes if ax.images]
    assert [ax.get_title() for ax in panels] == ["Z", "A"]
    saved = []
    two = pd.concat([_summary([1.0, 2.0]).assign(scenario="z"), _summary([1.0, 2.0]).assign(scenario="a")])
    import unittest.mock

    with unittest.mock.patch.object(sweep, "save_figure", lambda fig, path: saved.append(path) or path):
        sweep.sweep_figures(two, (GridAxis("h", (0.3, 0.6)),), ["mae"], "out")
    assert [p.name for p in saved] == ["z_mae_vs_h.png", "a_mae_vs_h.png"]


def test_the_log_scale_rule_and_its_band_floor_at_their_edges():
    """More than 100 times the smallest mean: 1 and 150 are log, 0.5 and 60 (120 times) are
    log too, 0.5 and 40 are not; a band is cut only on a log axis of positive means."""
    assert plot_metric_sweep(_summary([0.5, 60.0]), "h", "mae").axes[0].get_yscale() == "log"
    assert plot_metric_sweep(_summary([0.5, 40.0]), "h", "mae").axes[0].get_yscale() == "linear"
    forced = plot_metric_sweep(_summary([0.0, 2.0], cis=[5.0, 0.5]), "h", "mae", logy=True).axes[0]
    assert forced.collections[0].get_paths()[0].vertices[:, 1].min() == pytest.approx(-5.0)


def test_a_numeric_sweep_plots_values_and_equal_values_keep_their_order():
    """A numeric axis plots the values themselves (sorted, a tie kept in row order)."""
    ax = plot_metric_sweep(_summary([1.0, 2.0, 3.0], values=(0.6, 0.3, 0.3)), "h", "mae").axes[0]
    np.testing.assert_array_equal(ax.get_lines()[0].get_xdata(), [0.3, 0.3, 0.6])
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), [2.0, 3.0, 1.0])


def test_a_two_key_sweep_draws_its_heat_map_over_both_keys(monkeypatch, tmp_path):
    """The heat map's rows are the first key and its columns the second."""
    import toolbox.studies.sweep_figures as sweep

    saved = []
    monkeypatch.setattr(sweep, "save_figure", lambda fig, path: saved.append(fig) or path)
    sweep.sweep_figures(_grid_summary([[[1.0, 2.0], [3.0, 4.0]]] * 2),
                        (GridAxis("a", (1, 2)), GridAxis("b", ("p", "q"))), ["mae"], tmp_path)
    panel = [ax for ax in saved[0].axes if ax.images][0]
    assert panel.get_ylabel() == "a" and panel.get_xlabel() == "b"


def test_bright_cells_are_measured_from_the_smallest_mean():
    """The 60 % threshold is of the range above the smallest mean (here 10 .. 20)."""
    values = [[[10.0, 15.0], [17.0, 20.0]], [[10.0, 10.0], [10.0, 10.0]]]
    panel = [ax for ax in plot_heatmap(_grid_summary(values), ("a", "b"), "mae").axes if ax.images][0]
    assert {t.get_text(): t.get_color() for t in panel.texts} == {"10": "w", "15": "w", "17": "k", "20": "k"}
