"""Every range a config field declares (``validate.Bounds`` in its metadata) is enforced, and
only it: for each config class of the package, found by reading the source, a value just
outside each declared bound is refused with a ``ValueError`` naming the field and the value,
and (Hypothesis) values inside the declared ranges are accepted. A new constraint is tested
here without a new test."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import math
import typing
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usvauv_mj.validate import Bounds, field_bounds, validate_fields

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("usvauv_mj", "training")


def _calls(fn: ast.FunctionDef, name: str) -> bool:
    return any(isinstance(n, ast.Call) and getattr(n.func, "id", getattr(n.func, "attr", None))
               == name for n in ast.walk(fn))


def _post_inits() -> dict[str, list[tuple[str, ast.FunctionDef]]]:
    """``{module: [(class name, its __post_init__)]}`` of every class in the packages."""
    out: dict[str, list[tuple[str, ast.FunctionDef]]] = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"))
            mod = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            mod = mod.removesuffix(".__init__")
            for node in ast.walk(tree):
                if isinstance(node, ast.ClassDef):
                    for fn in node.body:
                        if isinstance(fn, ast.FunctionDef) and fn.name == "__post_init__":
                            out.setdefault(mod, []).append((node.name, fn))
    return out


_SOURCE = _post_inits()
#: The config classes: every class whose ``__post_init__`` calls ``validate_fields``.
CONFIG_CLASSES = sorted(f"{mod}:{cls}" for mod, found in _SOURCE.items() for cls, fn in found
                        if _calls(fn, "validate_fields"))


def _class(ref: str) -> type:
    mod, name = ref.split(":")
    return getattr(importlib.import_module(mod), name)


def _base(cls: type):
    """A valid instance: the defaults, or for a class with required fields a shipped one."""
    from usvauv_mj.hydro.fdm import PAPER_TIDE
    from usvauv_mj.hydro.params import BLUEROV2_HEAVY, OTTER_USV

    shipped = {"RigidBodyHydro": BLUEROV2_HEAVY, "HullHydro": OTTER_USV,
               "BoundaryWave": PAPER_TIDE}
    if cls.__name__ in shipped:
        return shipped[cls.__name__]
    if cls.__name__ == "StillConfig":
        return cls(out="still.png")  # checked, not written: it must not exist (cwd: the repo)
    try:
        return cls()
    except TypeError as exc:
        pytest.fail(f"{cls.__name__} has required fields: give it a base instance here ({exc})")


def _constraints() -> list[tuple[str, str, int]]:
    """(class, field, index of the Bounds) of every declared constraint."""
    out = []
    for ref in CONFIG_CLASSES:
        for f in dataclasses.fields(_class(ref)):
            out += [(ref, f.name, i) for i in range(len(field_bounds(f)))]
    return out


CONSTRAINTS = _constraints()


def _field(cls: type, name: str) -> dataclasses.Field:
    return next(f for f in dataclasses.fields(cls) if f.name == name)


def _is_int(cls: type, name: str) -> bool:
    hint = typing.get_type_hints(cls)[name]
    args = typing.get_args(hint) or (hint,)
    return int in args or any(typing.get_args(a)[:1] == (int,) for a in args)


def _outside(b: Bounds, integer: bool, default) -> list:
    """Values of the field's type just outside ``b`` (for ``kinds``: the default as a NumPy
    scalar, which the type check lets through)."""
    out = []
    if b.kinds is not None:
        out.append(np.int64(default) if integer else np.float32(default))
    if b.choices is not None:
        out.append("not-one-of-the-choices")
    step_down = (lambda v: v - 1) if integer else (lambda v: math.nextafter(v, -math.inf))
    step_up = (lambda v: v + 1) if integer else (lambda v: math.nextafter(v, math.inf))
    lo, hi = b.lower, b.upper
    if lo is not None and math.isfinite(lo):
        out.append((lo if integer else float(lo)) if b.gt is not None else step_down(lo))
    if hi is not None and math.isfinite(hi):
        out.append((hi if integer else float(hi)) if b.lt is not None else step_up(hi))
    return out


def test_the_config_classes_are_found():
    """The walk finds the configs, and none checks its types outside ``validate_fields``."""
    names = {r.split(":")[1] for r in CONFIG_CLASSES}
    assert {"UsblConfig", "TaskConfig", "ShallowWaterConfig", "RunConfig"} <= names
    assert len(CONSTRAINTS) >= 80
    bypass = [f"{mod}:{cls}" for mod, found in _SOURCE.items() for cls, fn in found
              if _calls(fn, "check_field_types")]
    assert bypass == []


@pytest.mark.parametrize("ref", CONFIG_CLASSES)
def test_the_defaults_pass(ref):
    cls = _class(ref)
    base = _base(cls)
    validate_fields(base)
    assert dataclasses.replace(base) == base


@pytest.mark.parametrize(("ref", "name", "index"), CONSTRAINTS,
                         ids=[f"{r.split(':')[1]}.{n}[{i}]" for r, n, i in CONSTRAINTS])
def test_a_value_outside_a_declared_bound_is_refused(ref, name, index):
    cls = _class(ref)
    base = _base(cls)
    checks = field_bounds(_field(cls, name))
    b = checks[index]
    values = _outside(b, _is_int(cls, name), getattr(base, name))
    assert values, f"{cls.__name__}.{name}: {b} bounds nothing"
    for bad_element in values:
        assert not b.admits(bad_element)
        shown = f"{name}[0]" if b.each else name
        bad = (bad_element,) + tuple(getattr(base, name))[1:] if b.each else bad_element
        with pytest.raises(ValueError) as info:
            dataclasses.replace(base, **{name: bad})
        # the first declared bound of the field that refuses the value is the one that speaks
        first = next(c for c in checks if not c.admits(bad_element))
        with pytest.raises(ValueError) as want:
            dataclasses.replace(first, each=False).check(shown, bad_element)
        msg = str(info.value)
        assert msg == str(want.value)
        assert shown in msg
        shows = {repr(bad_element), str(bad_element)}
        if not isinstance(bad_element, str):
            shows.add(repr(float(bad_element)))
        assert any(s in msg for s in shows), (msg, bad_element)


# -- inside the declared ranges --------------------------------------------------------------
def _inside(cls: type, name: str, checks: tuple[Bounds, ...]) -> st.SearchStrategy:
    """Values of the field's type that every declared bound admits (magnitudes <= 1e9)."""
    integer = _is_int(cls, name)
    choices = [b.choices for b in checks if b.choices is not None]
    if choices:
        return st.sampled_from([c for c in choices[0] if all(b.admits(c) for b in checks)])
    lo = max((b.lower for b in checks if b.lower is not None), default=-1e9)
    hi = min((b.upper for b in checks if b.upper is not None), default=1e9)
    lo, hi = max(lo, -1e9), min(hi, 1e9)
    if integer:
        strategy = st.integers(math.ceil(lo), math.floor(hi))
    else:
        strategy = st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    strategy = strategy.filter(lambda v: all(b.admits(v) for b in checks))
    if any(b.each for b in checks):
        strategy = st.lists(strategy, min_size=1, max_size=6).map(tuple)
    return strategy


def _narrowed() -> dict[tuple[str, str], st.SearchStrategy]:
    """The fields whose allowed values a check across fields narrows, given the other
    fields' defaults: the values drawn for them keep that check true too."""
    from usvauv_mj.hydro.fdm import ShallowWaterConfig
    from usvauv_mj.hydro.params import OTTER_USV
    from usvauv_mj.sensing.usbl import UsblConfig

    usbl = UsblConfig()
    half_wave_m = usbl.sound_speed_m_s / (2.0 * max(usbl.frequencies_hz))
    sw = ShallowWaterConfig()
    divisors = [float(d) for d in range(1, 201) if 200 % d == 0 and 200 // d >= 2]
    return {
        # spacing < half the shortest wavelength
        ("UsblConfig", "spacing_m"): st.floats(1e-6, half_wave_m * 0.999),
        ("UsblConfig", "frequencies_hz"): st.lists(
            st.floats(1.0, 0.999 * usbl.sound_speed_m_s / (2.0 * usbl.spacing_m)), min_size=1,
            max_size=6).map(tuple),
        # B T >= 1
        ("UsblConfig", "bandwidth_hz"): st.floats(1.0 / usbl.pulse_duration_s, 1e9),
        ("UsblConfig", "pulse_duration_s"): st.floats(1.0 / usbl.bandwidth_hz, 1e9),
        # dead band < half range
        ("T200Config", "pwm_half_range_us"): st.floats(30.001, 1e9),
        # section height <= column height
        ("HullHydro", "column_height_m"): st.floats(OTTER_USV.section_height_m, 1e9),
        # the domain a whole number (>= 2) of cells (200 m at 4 m by default)
        ("ShallowWaterConfig", "length_x_m"): st.integers(2, 10_000).map(lambda n: n * 4.0),
        ("ShallowWaterConfig", "length_y_m"): st.integers(2, 10_000).map(lambda n: n * 4.0),
        ("ShallowWaterConfig", "dx_m"): st.sampled_from(divisors),
        ("ShallowWaterConfig", "dy_m"): st.sampled_from(divisors),
        # a fixed step must be stable (Courant <= 1)
        ("ShallowWaterConfig", "dt_s"): st.floats(1e-6, sw.max_stable_dt_s * 0.999),
        # the control step a whole number of physics steps (1 s and 0.01 s by default)
        ("TaskConfig", "control_timestep_s"): st.integers(1, 360_000).map(lambda n: n / 100),
        ("TaskConfig", "physics_timestep_s"): st.integers(10, 100_000).map(lambda n: 1.0 / n),
    }


NARROWED = _narrowed()
FIELDS = sorted({(ref, name) for ref, name, _ in CONSTRAINTS})


@pytest.mark.parametrize(("ref", "name"), FIELDS,
                         ids=[f"{r.split(':')[1]}.{n}" for r, n in FIELDS])
@settings(max_examples=10, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.filter_too_much])
@given(data=st.data())
def test_values_inside_the_declared_ranges_are_accepted(ref, name, data):
    cls = _class(ref)
    base = _base(cls)
    checks = field_bounds(_field(cls, name))
    key = (cls.__name__, name)
    strategy = NARROWED[key] if key in NARROWED else _inside(cls, name, checks)
    value = data.draw(strategy, label=name)
    cfg = dataclasses.replace(base, **{name: value})
    got = getattr(cfg, name)
    assert got == value or (isinstance(value, tuple) and tuple(got) == value)


def test_narrowed_fields_are_declared_fields():
    """Every narrowing above names a constrained field (none outlives a rename)."""
    declared = {(r.split(":")[1], n) for r, n in FIELDS}
    assert set(NARROWED) <= declared
