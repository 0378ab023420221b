"""Parameters: defaults, validation with named fields, overrides and YAML files."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import pytest
import yaml

from aerobat_gym import params as params_module
from aerobat_gym.params import (
    FDC_NAMES,
    VERIFIED_FDC_BOX_SCALE,
    AerobatParams,
    AeroParams,
    BodyDragParams,
    CouplingParams,
    CrankParams,
    FDCParams,
    LinkageParams,
    MassParams,
    ParameterError,
    PitchControlParams,
    SimParams,
    WorldParams,
)

SECTIONS = (
    LinkageParams,
    FDCParams,
    CrankParams,
    MassParams,
    CouplingParams,
    AeroParams,
    WorldParams,
    SimParams,
    PitchControlParams,
)


def test_defaults_validate() -> None:
    p = AerobatParams()
    for cls in SECTIONS:
        section = cls()
        # re-running validation on the defaults must not raise
        section.__post_init__()
        assert dataclasses.replace(section) == section
    assert p.fdc.scale_min == tuple(lo for lo, _ in VERIFIED_FDC_BOX_SCALE)
    assert p.fdc.scale_max == tuple(hi for _, hi in VERIFIED_FDC_BOX_SCALE)
    for lo, nom, hi in zip(p.fdc_min, p.linkage.fdc_nominal, p.fdc_max, strict=True):
        assert 0 < lo < nom < hi
    assert p.num_fdc_refs == 4
    assert p.replace({"fdc.per_wing": True}).num_fdc_refs == 8


def test_total_mass_is_20_grams() -> None:
    assert AerobatParams().mass.total_mass == pytest.approx(0.020, abs=1e-15)


def test_nominal_fdc_lengths_match_model() -> None:
    lp = LinkageParams()
    assert lp.fdc_nominal == pytest.approx((6.71e-3, 6.0e-3, 11.18e-3, 10.0e-3), abs=1e-15)


@pytest.mark.parametrize(
    ("cls", "name"),
    [
        (LinkageParams, "L1"),
        (LinkageParams, "L3b"),
        (LinkageParams, "L5b"),
        (LinkageParams, "L7a"),
        (MassParams, "body_mass"),
        (MassParams, "radius_mass"),
        (MassParams, "humerus_span"),
    ],
)
@pytest.mark.parametrize("bad", [-1e-3, 0.0, math.nan, math.inf])
def test_bad_length_or_mass_names_the_field(cls: type, name: str, bad: float) -> None:
    with pytest.raises(ParameterError, match=rf"{cls.__name__}\.{name}\b"):
        cls(**{name: bad})


def test_bad_value_through_replace_names_the_field() -> None:
    with pytest.raises(ParameterError, match=r"MassParams\.humerus_mass"):
        AerobatParams().replace({"mass.humerus_mass": -1e-3})
    with pytest.raises(ParameterError, match=r"LinkageParams\.L4"):
        AerobatParams().replace({"linkage.L4": math.nan})


@pytest.mark.parametrize("i", range(4))
def test_fdc_range_outside_verified_box_raises(i: int) -> None:
    lo, hi = VERIFIED_FDC_BOX_SCALE[i]
    below = list(FDCParams().scale_min)
    below[i] = lo - 0.01
    with pytest.raises(ParameterError, match=rf"{FDC_NAMES[i]}.*verified box"):
        FDCParams(scale_min=tuple(below))
    above = list(FDCParams().scale_max)
    above[i] = hi + 0.01
    with pytest.raises(ParameterError, match=rf"{FDC_NAMES[i]}.*verified box"):
        FDCParams(scale_max=tuple(above))


def test_fdc_range_inside_box_is_accepted() -> None:
    f = FDCParams(scale_min=(0.99, 0.99, 0.99, 0.99), scale_max=(1.01, 1.01, 1.01, 1.01))
    assert f.scale_min == (0.99,) * 4


def test_fdc_range_must_contain_nominal_and_have_four_values() -> None:
    with pytest.raises(ParameterError, match="nominal length must lie inside"):
        FDCParams(scale_min=(1.05, 0.975, 0.876, 0.876))
    with pytest.raises(ParameterError, match="4 values"):
        FDCParams(scale_min=(0.95, 0.975, 0.876))


def test_replace_with_dotted_keys() -> None:
    p = AerobatParams()
    p2 = p.replace({"crank.freq_hz": 8.0, "aero.rho": 1.0})
    assert p2.crank.freq_hz == 8.0
    assert p2.crank.omega_ref == pytest.approx(2 * math.pi * 8.0)
    assert p2.aero.rho == 1.0
    # the original is untouched and the other sections are shared unchanged
    assert p.crank.freq_hz == 10.0
    assert p.aero.rho == 1.225
    assert p2.linkage == p.linkage


def test_replace_with_nested_mapping_and_kwargs() -> None:
    p = AerobatParams().replace(
        {"mass": {"body_mass": 0.012, "radius_mass": 3e-3}}, world__wind_world=[1, 0, 0]
    )
    assert p.mass.body_mass == 0.012
    assert p.mass.radius_mass == 3e-3
    assert p.mass.total_mass == pytest.approx(0.012 + 2 * (1e-3 + 3e-3))
    # a YAML-style list becomes the field's tuple type
    assert p.world.wind_world == (1, 0, 0)
    assert isinstance(p.world.wind_world, tuple)


def test_replace_converts_int_to_float() -> None:
    p = AerobatParams().replace({"crank.freq_hz": 8})
    assert isinstance(p.crank.freq_hz, float)
    # integer fields stay integers
    assert AerobatParams().replace({"aero.n_strips_distal": 12}).aero.n_strips_distal == 12


def test_replace_unknown_section_or_field_raises() -> None:
    p = AerobatParams()
    with pytest.raises(ParameterError, match="unknown parameter section 'wings'"):
        p.replace({"wings.span": 1.0})
    with pytest.raises(ParameterError, match=r"unknown parameter 'aero\.density'"):
        p.replace({"aero.density": 1.0})
    with pytest.raises(ParameterError, match=r"section\.field"):
        p.replace({"rho": 1.0})
    with pytest.raises(ParameterError, match=r"section\.field"):
        p.replace({"aero.rho.value": 1.0})


def _plain(obj):
    """to_dict() output with tuples as lists (as a user would write YAML)."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def test_from_yaml_round_trip(tmp_path) -> None:
    p = AerobatParams().replace(
        {
            "crank.freq_hz": 8.5,
            "aero.n_strips_distal": 10,
            "world.wind_world": (0.5, -0.25, 0.0),
            "fdc.scale_max": (2.0, 1.2, 1.5, 1.1),
            "coupling.dampers": False,
        }
    )
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(_plain(p.to_dict())))
    assert AerobatParams.from_yaml(path) == p
    assert AerobatParams.from_yaml(str(path)) == p
    # the defaults survive a round trip too
    path.write_text(yaml.safe_dump(_plain(AerobatParams().to_dict())))
    assert AerobatParams.from_yaml(path) == AerobatParams()


def test_from_yaml_partial_and_empty(tmp_path) -> None:
    path = tmp_path / "partial.yaml"
    path.write_text("crank:\n  freq_hz: 12\nsim:\n  dt: 2.5e-4\n")
    p = AerobatParams.from_yaml(path)
    assert p.crank.freq_hz == 12.0
    assert p.sim.dt == 2.5e-4
    assert p.mass == AerobatParams().mass
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert AerobatParams.from_yaml(empty) == AerobatParams()


def test_from_yaml_corrupt_raises_with_path(tmp_path) -> None:
    path = tmp_path / "corrupt.yaml"
    path.write_text("crank: {freq_hz: [8.0\n  : : :\n")
    with pytest.raises(ParameterError, match="not valid YAML") as exc:
        AerobatParams.from_yaml(path)
    assert str(path) in str(exc.value)


def test_from_yaml_non_mapping_raises_with_path(tmp_path) -> None:
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ParameterError, match="must hold a mapping") as exc:
        AerobatParams.from_yaml(path)
    assert str(path) in str(exc.value)


def test_from_yaml_invalid_value_raises(tmp_path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("mass:\n  body_mass: -0.01\n")
    with pytest.raises(ParameterError, match=r"MassParams\.body_mass"):
        AerobatParams.from_yaml(path)


def test_from_yaml_missing_file_raises(tmp_path) -> None:
    path = tmp_path / "does_not_exist.yaml"
    with pytest.raises(ParameterError, match="cannot read parameter file") as exc:
        AerobatParams.from_yaml(path)
    assert str(path) in str(exc.value)


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("fdc.per_wing", "false", "true or false"),  # a non-empty string is truthy
        ("fdc.per_wing", 1, "true or false"),
        ("coupling.dampers", "no", "true or false"),
        ("aero.enabled", None, "true or false"),
        ("aero.rho", True, "a number"),  # bool is an int in Python: it would read as 1.0
        ("aero.rho", "1.2", "a number"),
        ("crank.freq_hz", None, "a number"),
        ("aero.n_strips_distal", 12.0, "an integer"),
        ("aero.n_strips_distal", True, "an integer"),
        ("linkage.newton_max_iter", "30", "an integer"),
        ("world.wind_world", 5.0, "a list"),
        ("world.wind_world", [1.0, "0", 0.0], "a number"),
        ("world.wind_world", [1.0, False, 0.0], "a number"),
        ("fdc.scale_max", "2.0, 1.2, 1.5, 1.1", "a list"),
    ],
)
def test_replace_refuses_the_wrong_type(key: str, value, expected: str) -> None:
    with pytest.raises(ParameterError, match=rf"{re.escape(key)}.*valid: {expected}"):
        AerobatParams().replace({key: value})


def test_types_are_checked_for_sections_built_directly() -> None:
    with pytest.raises(ParameterError, match=r"FDCParams\.per_wing = 'false'"):
        AerobatParams(fdc=FDCParams(per_wing="false"))  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"MassParams\.body_mass = True"):
        MassParams(body_mass=True)
    with pytest.raises(ParameterError, match=r"AerobatParams\.aero = .*AeroParams"):
        AerobatParams(aero={"rho": 1.0})  # type: ignore[arg-type]
    # numbers of the right kind still pass, ints for floats included
    assert AerobatParams(crank=CrankParams(freq_hz=8)).crank.freq_hz == 8


def test_from_yaml_refuses_the_wrong_type(tmp_path) -> None:
    path = tmp_path / "typed.yaml"
    for text, key in (
        ('fdc:\n  per_wing: "false"\n', "fdc.per_wing"),
        ("aero:\n  rho: true\n", "aero.rho"),
        ("aero:\n  n_strips_distal: 6.5\n", "aero.n_strips_distal"),
    ):
        path.write_text(text)
        with pytest.raises(ParameterError, match=re.escape(key)):
            AerobatParams.from_yaml(path)
    path.write_text("fdc:\n  per_wing: true\n")
    assert AerobatParams.from_yaml(path).fdc.per_wing is True


def test_from_yaml_binary_file_raises(tmp_path) -> None:
    path = tmp_path / "params.yaml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe\x00\x80")
    with pytest.raises(ParameterError, match="not a text file") as exc:
        AerobatParams.from_yaml(path)
    assert str(path) in str(exc.value)


def test_from_yaml_deep_nesting_raises(tmp_path) -> None:
    path = tmp_path / "deep.yaml"
    path.write_text("aero:\n  rho: " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ParameterError, match="nested too deeply"):
        AerobatParams.from_yaml(path)
    path.write_text("aero:\n  rho: " + "{a: " * 5000 + "1" + "}" * 5000 + "\n")
    with pytest.raises(ParameterError, match="nested too deeply"):
        AerobatParams.from_yaml(path)


# the shipped pitch controller's values
def test_pitch_control_defaults_are_the_shipped_controller() -> None:
    c = AerobatParams().pitch_control
    assert c == PitchControlParams()
    assert c.pitch_ref == pytest.approx(math.radians(33.0), abs=1e-15)  # the paper's
    assert c.pitch_ref_range == pytest.approx((math.radians(30.0), math.radians(60.0)))
    assert c.pitch_ref_range[0] <= c.pitch_ref <= c.pitch_ref_range[1]
    p = AerobatParams()
    # the zero path lies inside the verified box it was searched over
    assert all(lo <= z <= hi for lo, z, hi in zip(p.fdc_min, c.l_ref_zp, p.fdc_max, strict=True))
    assert len(c.K_c) == 4 and len(c.eq9_scales) == 3
    n = c.control_dt / p.dt  # a whole number of physics steps per control sample
    assert abs(n - round(n)) < 1e-9


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("pitch_control.l_ref_zp", [6e-3, 6e-3, 12e-3], r"a tuple of 4 numbers in order"),
        ("pitch_control.l_ref_zp", [6e-3, -6e-3, 12e-3, 1e-2], r"finite numbers > 0"),
        ("pitch_control.K_c", [0.1, "0.2", 0.3, 0.4], r"a number"),
        ("pitch_control.K_c", [0.1, math.nan, 0.3, 0.4], r"finite number"),
        ("pitch_control.pitch_ref", True, r"a number"),
        ("pitch_control.pitch_ref", 4.0, r"\[-pi, pi\] rad"),
        ("pitch_control.pitch_ref_range", [1.0, 0.5], r"lo <= hi"),
        ("pitch_control.pitch_ref_range", [0.5], r"a tuple of 2 numbers"),
        ("pitch_control.eq9_scales", [2e-3, 0.0, 0.01], r"finite numbers > 0"),
        ("pitch_control.control_dt", -0.02, r"> 0"),
        ("pitch_control.control_dt", 2.0, r"\(0, 1\] s"),
    ],
)
def test_pitch_control_refuses_bad_values(key: str, value, expected: str) -> None:
    field_name = key.split(".")[1]
    with pytest.raises(ParameterError, match=rf"{re.escape(field_name)}.*valid: .*{expected}"):
        AerobatParams().replace({key: value})


def test_pitch_control_from_yaml(tmp_path) -> None:
    path = tmp_path / "controller.yaml"
    path.write_text("pitch_control:\n  pitch_ref: 0.7\n  K_c: [0.1, 0.0, 0.0, -0.1]\n")
    c = AerobatParams.from_yaml(path).pitch_control
    assert c.pitch_ref == 0.7 and c.K_c == (0.1, 0.0, 0.0, -0.1)
    assert c.l_ref_zp == PitchControlParams().l_ref_zp  # the rest keep the shipped values
    path.write_text("pitch_control:\n  control_dt: '0.02'\n")
    with pytest.raises(ParameterError, match=r"pitch_control\.control_dt = '0.02'"):
        AerobatParams.from_yaml(path)


# the two robots: the default (as built, v2) and the paper's (v1)
PAPER_2021_JSON = Path(__file__).resolve().parent / "data" / "paper_2021_params.json"


def _flat(p: AerobatParams) -> dict[str, object]:
    return {f"{sec}.{k}": v for sec, kv in p.to_dict().items() for k, v in kv.items()}


def _decode(v: object) -> object:
    """The JSON file's values as the parameters hold them (lists for tuples, 'inf' for inf)."""
    if isinstance(v, str) and v in ("inf", "-inf"):
        return float(v)
    if isinstance(v, list):
        return tuple(_decode(x) for x in v)
    return v


def test_paper_2021_is_frozen() -> None:
    """The v1 robot is bit for bit the preset recorded before the defaults changed: every
    field, with its type (an int for an int, a float for a float)."""
    want = {k: _decode(v) for k, v in json.loads(PAPER_2021_JSON.read_text())["values"].items()}
    got = _flat(AerobatParams.paper_2021())
    assert set(got) == set(want), (
        f"fields added {sorted(set(got) - set(want))}, removed {sorted(set(want) - set(got))}"
    )
    diff = [
        f"{k}: {got[k]!r} (recorded {want[k]!r})"
        for k in sorted(want)
        if got[k] != want[k] or type(got[k]) is not type(want[k])
    ]
    assert not diff, "AerobatParams.paper_2021() changed:\n" + "\n".join(diff)


def test_the_defaults_are_the_robot_as_built() -> None:
    p = AerobatParams()
    assert p == AerobatParams.as_built()
    # each mechanism's values come from its documented source
    assert p == p.replace(AeroParams.as_built_overrides())
    assert p == p.replace(BodyDragParams.preset("streamlined", p.mass))
    assert p == p.replace(FDCParams.micro_servo())
    assert p.feathering.enabled and p.inflow.enabled and p.body_drag.enabled
    # the calibrated values are the one block of constants
    assert p.mass.balance == params_module.AS_BUILT_BALANCE
    assert p.feathering.stiffness_radius == params_module.AS_BUILT_STIFFNESS_RADIUS
    assert p.feathering.stiffness_humerus == pytest.approx(
        params_module.AS_BUILT_STIFFNESS_RADIUS / 20.0, rel=1e-12
    )  # the calibration grid's tie
    assert p.pitch_control.l_ref_zp == params_module.AS_BUILT_L_REF_ZP
    assert p.pitch_control.K_c == params_module.AS_BUILT_K_C
    # overrides apply on top of it
    q = AerobatParams.as_built(**{"mass.balance": -0.01, "inflow.enabled": False})
    assert q == p.replace({"mass.balance": -0.01, "inflow.enabled": False})
    # the v1 robot differs from it in each mechanism and in the calibration
    v1 = AerobatParams.paper_2021()
    differ = {k for k, v in _flat(v1).items() if _flat(p)[k] != v}
    assert {
        "aero.plate_chord_ahead", "aero.reverse_flow", "aero.profile_drag_coefficient",
        "feathering.enabled", "inflow.enabled", "body_drag.cda_axial", "fdc.kp", "fdc.v_max",
        "pitch_control.l_ref_zp", "pitch_control.K_c",
    } <= differ  # fmt: skip
    assert differ <= set(_flat(p)) - {"crank.freq_hz", "world.gravity", "mass.body_mass"}


def test_models_name_both_robots() -> None:
    assert params_module.model_params("paper_2021") == AerobatParams.paper_2021()
    assert params_module.model_params("as_built") == AerobatParams()
    assert set(params_module.MODELS) == {"paper_2021", "as_built"}
    with pytest.raises(
        ParameterError, match=r"model = 'v2' is invalid; valid: one of \['as_built', 'paper_2021'\]"
    ):
        params_module.model_params("v2")
    with pytest.raises(ParameterError, match=r"model = None"):
        params_module.model_params(None)  # type: ignore[arg-type]
