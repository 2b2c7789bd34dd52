"""EstimatorConfig: every setting validated from its declaration, documented from the same place."""

import dataclasses
import importlib.util
from pathlib import Path

import pytest

from factorwind.errors import EstimationError
from factorwind.estimation.config import DRAG_MODELS, GROUPS, EstimatorConfig, SensorNoise
from factorwind.estimation.drag_models import DRAG_MODELS as REGISTRY
from factorwind.estimation.settings import declared

ROOT = Path(__file__).resolve().parents[3]


def _bad_values(f):
    """Values outside the declared range of field ``f``."""
    check = f.metadata["check"]
    if check.size:
        return [(-1.0,) * check.size, (1.0,) * (check.size - 1)]
    bad = {"positive": [0.0, -1.0, float("nan"), "1"], "nonnegative": [-1e-9, float("inf")],
           "fraction": [-0.1, 1.5], "integer>=1": [0, 2.5], "bool": ["yes", 1], "choice": ["nothing"],
           "subset": [("nothing",)]}[check.kind]
    if check.kind == "subset" and check.nonempty:
        bad.append(())
    if not check.optional:
        bad.append(None)
    return bad


def _cases():
    for f in declared(EstimatorConfig):
        yield "", f
    for group, cls in GROUPS.items():
        for f in declared(cls):
            yield group, f
    for f in declared(SensorNoise):
        yield "noise", f


@pytest.mark.parametrize(("group", "f"), list(_cases()), ids=lambda x: getattr(x, "name", x))
def test_every_setting_out_of_range_is_one_line_naming_it(group, f):
    name = f"{group}.{f.name}" if group else f.name
    for value in _bad_values(f):
        with pytest.raises(EstimationError) as info:
            if group == "noise":
                EstimatorConfig(noise=SensorNoise(**{f.name: value}))
            else:
                EstimatorConfig().with_settings({name: value})
        text = str(info.value)
        assert text.startswith(f"{name}: expected ") and "\n" not in text, (name, value, text)


def test_defaults_are_valid_and_every_field_is_declared():
    cfg = EstimatorConfig()
    for cls in (EstimatorConfig, SensorNoise, *GROUPS.values()):
        plain = {f.name for f in dataclasses.fields(cls)} - {f.name for f in declared(cls)}
        assert plain <= set(GROUPS) | {"noise"}, (cls.__name__, plain)
    assert cfg.get("power.esc_cutoff") == 2.0 and cfg.get("state_rate") == 5.0


def test_settings_change_by_dotted_name_and_unknown_names_are_refused():
    cfg = EstimatorConfig().with_settings({"power.esc_cutoff": 1.5, "sources": ("drag",)})
    assert cfg.power.esc_cutoff == 1.5 and cfg.sources == ("drag",)
    assert cfg.with_(calibration={"power_gain_sigma": 0.2}).calibration.power_gain_sigma == 0.2
    with pytest.raises(EstimationError, match="power.warp: unknown setting"):
        cfg.with_settings({"power.warp": 1})
    with pytest.raises(EstimationError, match="fuzz: unknown settings group"):
        cfg.with_settings({"fuzz.x": 1})
    with pytest.raises(EstimationError, match="does not apply to drag.model 'px4'"):
        cfg.with_settings({"drag.model": "px4", "calibration.states": ("drag",)})


def test_the_drag_model_registry_is_what_the_config_accepts():
    assert set(REGISTRY) == set(DRAG_MODELS)


def test_the_settings_table_in_the_docs_is_current():
    spec = importlib.util.spec_from_file_location("settings_table", ROOT / "scripts" / "settings_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    text = (ROOT / "docs" / "estimator.md").read_text()
    assert module.render(text) == text, "docs/estimator.md is out of date: run python scripts/settings_table.py"
