"""Design models: eq. 31, the coefficient linearisation, the paper's slips, coefficient files."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from fmpy import read_model_description

from cosim.control.checks import controllable_subspace
from cosim.control.synthesis import design_lqr
from cosim.errors import InputError, SynthesisError
from cosim.plant.coefficients import LINEAR_COEFFICIENTS, default_coefficients_path, load_coefficients, mass_matrix
from cosim.plant.design_models import paper_model, paper_slips_model, remus_model


@pytest.fixture(scope="module")
def raw() -> dict:
    """The packaged coefficient file read with plain PyYAML, independent of load_coefficients."""
    return yaml.safe_load(default_coefficients_path().read_text(encoding="utf-8"))


def _hand_linearisation(raw: dict, u: float) -> tuple[np.ndarray, np.ndarray]:
    # Written out with the explicit 2 x 2 inverse of the mass block, not numpy.linalg.solve.
    rb, am, lm, fins = raw["rigid_body"], raw["added_mass"], raw["lift_and_moment"], raw["fins"]
    m11, m12 = rb["m"] - am["Z_wdot"], -am["Z_qdot"]
    m21, m22 = -am["M_wdot"], rb["Iyy"] - am["M_qdot"]
    det = m11 * m22 - m12 * m21
    inv = np.array([[m22, -m12], [-m21, m11]]) / det
    c_top = np.array(
        [
            [lm["Z_uw"] * u, (rb["m"] + lm["Z_uq"]) * u, 0.0, 0.0],
            [lm["M_uw"] * u, lm["M_uq"] * u, -rb["z_G"] * rb["W"], 0.0],
        ]
    )
    d_top = np.array([[fins["Z_uu_delta"] * u**2], [fins["M_uu_delta"] * u**2]])
    A = np.vstack([inv @ c_top, [[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, -u, 0.0]]])
    B = np.vstack([inv @ d_top, [[0.0], [0.0]]])
    return A, B


def test_paper_model_is_eq31_as_printed():
    A, B = paper_model()
    np.testing.assert_array_equal(A, [[-1.040, 0.865, -0.020, 0], [6.000, -0.681, 0.708, 0], [0, 1, 0, 0], [1, 0, -2, 0]])
    np.testing.assert_array_equal(B, [[-0.072], [-0.722], [0], [0]])
    A[0, 0] = 99.0
    assert paper_model()[0][0, 0] == -1.040  # a fresh copy each call


@pytest.mark.parametrize("u", [0.5, 1.54, 2.0])
def test_remus_model_matches_hand_linearisation(raw, u):
    A, B = remus_model(u=u)
    A_hand, B_hand = _hand_linearisation(raw, u)
    np.testing.assert_allclose(A, A_hand, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(B, B_hand, rtol=1e-13)


def test_remus_model_at_two_metres_per_second_spec_numbers():
    A, B = remus_model(u=2.0)
    assert A[0, 1] == pytest.approx(0.7851, abs=5e-5)  # docs/method.md: "A12 is 0.7851 when it is"
    # docs/method.md: M^-1 [Z_uu_delta, M_uu_delta] = [-0.125, -0.709], times u^2 = 4.
    np.testing.assert_allclose(B[:2, 0] / 4.0, [-0.125, -0.709], atol=5e-4)
    assert A[1, 2] < 0.0  # hydrostatic moment restores pitch


def test_remus_model_scales_with_speed_as_the_formulas_say():
    A1, B1 = remus_model(u=1.0)
    A2, B2 = remus_model(u=2.0)
    # Hydrodynamic terms are linear in u, fin terms quadratic, hydrostatics independent of u.
    np.testing.assert_allclose(A2[:2, :2], 2.0 * A1[:2, :2], rtol=1e-14)
    np.testing.assert_allclose(B2, 4.0 * B1, rtol=1e-14)
    np.testing.assert_allclose(A2[:2, 2], A1[:2, 2], rtol=1e-14)
    assert A2[3, 2] == -2.0 and A1[3, 2] == -1.0  # z' = w - u theta


def test_hydrostatics_make_a_pendulum_and_the_paper_sign_an_inverted_one():
    # At vanishing speed only the hydrostatic moment acts: theta'' = A23 theta.
    u = 1e-6
    A, _ = remus_model(u=u)
    A_slip, _ = paper_slips_model(u=u)
    omega = np.sqrt(-A[1, 2])
    eig = np.linalg.eigvals(A[:3, :3])
    assert np.max(np.abs(eig.real)) < 1e-4
    np.testing.assert_allclose(np.sort(eig.imag), [-omega, 0.0, omega], atol=1e-4)
    # The flipped sign gives a real unstable root (an inverted pendulum; slip 1 keeps a Z_uq
    # coupling at zero speed, so it is not exactly +omega).
    unstable = np.linalg.eigvals(A_slip[:3, :3])
    unstable = unstable[unstable.real > 0.0]
    assert unstable.size == 1 and unstable[0].imag == 0.0
    assert unstable[0].real == pytest.approx(omega, rel=0.05)


def test_remus_model_is_controllable_and_designable():
    A, B = remus_model(u=1.54)
    assert controllable_subspace(A, B)[0] == 4
    design = design_lqr(A, B, np.eye(4), 1.0, alpha=0.5)
    assert np.max(design.closed_loop_eigenvalues.real) < -0.5


def test_paper_slips_reproduce_eq31_state_matrix():
    A, B = paper_slips_model(u=2.0)
    # The numbers docs/method.md gives for the slipped linearisation.
    assert A[0, 0] == pytest.approx(-1.0425, abs=5e-5)
    assert A[0, 1] == pytest.approx(0.8647, abs=5e-5)
    assert A[1, 0] == pytest.approx(6.0039, abs=5e-5)
    assert A[1, 1] == pytest.approx(-0.6805, abs=5e-5)
    np.testing.assert_allclose(B[:2, 0], [-0.125, -0.709], atol=5e-4)
    A_paper, B_paper = paper_model()
    # Every entry of eq. 31's A within 0.004 (A21: 6.0039 vs 6.000; A11: -1.0425 vs -1.040).
    assert np.max(np.abs(A - A_paper)) < 4e-3
    np.testing.assert_array_equal(np.sign(A), np.sign(A_paper))
    # The printed B is not reproduced (-0.125 vs -0.072): documented, not hidden.
    assert abs(B[0, 0] - B_paper[0, 0]) > 0.05


def test_slips_differ_from_physical_model_exactly_where_documented():
    A, B = remus_model(u=2.0)
    A_slip, B_slip = paper_slips_model(u=2.0)
    c = load_coefficients()
    M = mass_matrix(c)
    # Slip 1: C12 differs by Z_uq (u - 1); slip 2: C23 flips sign; slip 3: D divided by u^2.
    dC = np.zeros((4, 4))
    dC[0, 1] = c["Z_uq"] * (1.0 - 2.0)
    dC[1, 2] = 2.0 * c["z_G"] * c["W"]
    np.testing.assert_allclose(M @ (A_slip - A), dC, atol=1e-12)
    np.testing.assert_allclose(B_slip, B / 4.0, rtol=1e-14)


# --- coefficient files ----------------------------------------------------------------------


def test_the_nonlinear_fmu_carries_the_packaged_coefficients(auv_nonlinear_fmu, raw):
    # Two copies of the REMUS data live in the repository: the coefficient file the design
    # models read, and the start values of AuvNonlinear's parameters. They must agree.
    starts = {
        v.name: float(v.start)
        for v in read_model_description(str(auv_nonlinear_fmu)).modelVariables
        if v.causality == "parameter" and v.start is not None
    }
    groups = ("rigid_body", "added_mass", "lift_and_moment", "crossflow_drag", "fins")
    compared = {key: value for group in groups for key, value in raw[group].items() if key in starts}
    assert len(compared) >= 20  # every coefficient the FMU has, not a lucky few
    assert {key: starts[key] for key in compared} == compared


def test_load_coefficients_flattens_groups(raw):
    c = load_coefficients()
    assert set(LINEAR_COEFFICIENTS) <= set(c)
    for group in ("rigid_body", "added_mass", "lift_and_moment", "crossflow_drag", "fins"):
        for key, value in raw[group].items():
            assert c[key] == value
    assert "source" not in c and "linearisation_notes" not in c


def test_coefficient_mapping_overrides(raw):
    c = load_coefficients()
    c["M_uu_delta"] *= 2.0
    _, B_default = remus_model(u=2.0)
    _, B = remus_model(u=2.0, coefficients=c)
    M = mass_matrix(c)
    expected = [[0.0], [c["M_uu_delta"] / 2.0 * 4.0], [0.0], [0.0]]  # D changes by dM_uu u^2
    np.testing.assert_allclose(M @ (B - B_default), expected, atol=1e-12)


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "vehicle.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _dump(data: dict) -> str:
    return yaml.safe_dump(data, sort_keys=False)


def _without(raw: dict, *dotted: str) -> dict:
    data = {group: dict(v) if isinstance(v, dict) else v for group, v in raw.items()}
    for item in dotted:
        group, key = item.split(".")
        del data[group][key]
    return data


def test_missing_coefficients_are_all_named(tmp_path, raw):
    path = _write(tmp_path, _dump(_without(raw, "added_mass.Z_qdot", "fins.M_uu_delta")))
    message = f"{path}: missing coefficient(s) added_mass.Z_qdot, fins.M_uu_delta"
    with pytest.raises(InputError, match=re.escape(message)):
        load_coefficients(path)
    with pytest.raises(InputError, match=re.escape(message)):
        remus_model(u=2.0, coefficients=path)


def test_bad_coefficient_values(tmp_path, raw):
    data = _without(raw)
    data["rigid_body"]["m"] = "heavy"
    data["lift_and_moment"]["M_uw"] = float("nan")
    path = _write(tmp_path, _dump(data))
    message = "rigid_body.m: expected a number but found 'heavy'"
    with pytest.raises(InputError, match=re.escape(message)) as info:
        load_coefficients(path)
    assert "lift_and_moment.M_uw: expected a finite number but found nan" in str(info.value)
    assert "missing" not in str(info.value)


def test_duplicate_coefficient(tmp_path, raw):
    data = _without(raw)
    data["extra"] = {"Z_uw": -1.0}
    path = _write(tmp_path, _dump(data))
    message = "extra.Z_uw: duplicate coefficient (also given as lift_and_moment.Z_uw)"
    with pytest.raises(InputError, match=re.escape(message)):
        load_coefficients(path)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("rigid_body: {m: [1, 2\n", r"invalid YAML"),
        ("- 1\n- 2\n", r"expected a mapping of coefficient groups but found list"),
    ],
)
def test_unreadable_coefficient_files(tmp_path, text, pattern):
    with pytest.raises(InputError, match=pattern):
        load_coefficients(_write(tmp_path, text))


def test_missing_coefficient_file(tmp_path):
    with pytest.raises(InputError, match=r"nope\.yaml: file not found"):
        load_coefficients(tmp_path / "nope.yaml")


def test_offsets_the_linearisation_does_not_model_are_refused():
    c = load_coefficients()
    c["x_G"] = 0.01
    with pytest.raises(SynthesisError, match=r"assumes x_G = x_B = z_B = 0 but found x_G = 0\.01"):
        remus_model(u=2.0, coefficients=c)


def test_incomplete_mapping_is_refused():
    c = load_coefficients()
    del c["Iyy"]
    c["W"] = None
    with pytest.raises(InputError, match=re.escape("coefficients: W: expected a number but found None")) as info:
        remus_model(u=2.0, coefficients=c)
    assert "coefficients: missing coefficient(s) rigid_body.Iyy" in str(info.value)
    with pytest.raises(InputError, match=r"coefficients: expected a mapping of coefficient groups but found list"):
        remus_model(u=2.0, coefficients=[1, 2])


@pytest.mark.parametrize("u", [0.0, -1.0, float("nan"), "fast"])
def test_speed_must_be_positive(u):
    with pytest.raises(SynthesisError, match=r"u must be a (finite )?forward speed"):
        remus_model(u=u)
    with pytest.raises(SynthesisError, match=r"u must be a (finite )?forward speed"):
        paper_slips_model(u=u)


# --- design models in a prepared scenario ----------------------------------------------------


def _prepared(plant: dict, design_model: dict, *, u_given: bool = True):
    """A scenario prepared with this plant and design model; ``u_given=False`` leaves the speed
    of ``model: remus`` unset (None), as a scenario that gives no ``u`` is read."""
    import dataclasses

    from cosim.scenario import validate
    from cosim.sim.prepare import prepare

    document = {
        "name": "s",
        "time": {"stop": 1.0, "step": 0.01},
        "plant": plant,
        "controller": {"type": "lqr", "design_model": design_model},
    }
    scenario = validate(document, source="s.yaml", base_dir=Path.cwd())
    if not u_given:
        controller = scenario.controller
        assert controller.design_model is not None and controller.design_model.model == "remus"
        model = dataclasses.replace(controller.design_model, u=None)
        scenario = dataclasses.replace(scenario, controller=dataclasses.replace(controller, design_model=model))
    return prepare(scenario)


def test_remus_model_without_a_speed_on_a_plant_without_u_is_refused():
    with pytest.raises(InputError) as caught:
        _prepared({"fmu": "AuvLinear"}, {"model": "remus"}, u_given=False)
    message = str(caught.value)
    assert message.startswith("s.yaml: controller.design_model.u: model: remus linearises the coefficients at a forward speed")
    assert "the plant FMU AuvLinear.fmu has no variable u" in message and "expected controller.design_model.u" in message


def test_remus_model_without_a_speed_takes_the_plants_u():
    default = _prepared({"fmu": "AuvNonlinear"}, {"model": "remus"}, u_given=False)
    assert default.design_model["u"] == 2.0 and default.design_model["u_from"] == "the start value of AuvNonlinear.fmu's u"
    slower = _prepared({"fmu": "AuvNonlinear", "parameters": {"u": 1.54}}, {"model": "remus"}, u_given=False)
    assert slower.design_model["u"] == 1.54 and slower.design_model["u_from"] == "plant.parameters.u"
    assert slower.design_plant is not None
    A, B = remus_model(u=1.54)
    np.testing.assert_array_equal(slower.design_plant[0], A)
    np.testing.assert_array_equal(slower.design_plant[1], B)
    given = _prepared({"fmu": "AuvLinear"}, {"model": "remus", "u": 1.0})
    assert given.design_model["u"] == 1.0 and given.design_model["u_from"] == "controller.design_model.u"


@pytest.mark.parametrize(
    ("design_model", "expected"),
    [
        ({"model": "paper"}, paper_model),
        ({"model": "remus", "u": 1.54}, lambda: remus_model(u=1.54)),
        (
            {"A": np.diag([-1.0, -2.0, -3.0, -4.0]).tolist(), "B": [[1.0], [1.0], [1.0], [1.0]]},
            lambda: (np.diag([-1.0, -2.0, -3.0, -4.0]), np.ones((4, 1))),
        ),
        ({"model": "linearize"}, paper_model),
    ],
)
def test_the_metadata_records_a_and_b_of_every_design_model(design_model, expected):
    import json

    from cosim.sim.metadata import design_metadata

    prepared = _prepared({"fmu": "AuvLinear"}, design_model)
    record = json.loads(json.dumps(design_metadata(prepared)))["design_model"]
    A, B = expected()
    np.testing.assert_allclose(record["A"], A, rtol=0, atol=1e-6)
    np.testing.assert_allclose(record["B"], B, rtol=0, atol=1e-6)
    assert record["source"]


def test_plants_of_other_speeds_get_their_own_design_model(tmp_path):
    # model: remus without a speed takes the plant FMU's start value of u: two FMUs that differ
    # only there must not share a remembered design model.
    import zipfile

    from cosim.fmu.ref import locate_fmu
    from cosim.scenario import validate
    from cosim.sim.prepare import DesignCache, prepare

    original = locate_fmu("AuvNonlinear").path
    slower = tmp_path / "Slower.fmu"
    with zipfile.ZipFile(original) as source, zipfile.ZipFile(slower, "w") as target:
        for info in source.infolist():
            data = source.read(info.filename)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb'(name="u".*?start=")2\.0"', rb'\g<1>1.54"', data, count=1, flags=re.S)
            target.writestr(info, data)
    designs = DesignCache()

    def design_plant(fmu: Path):
        document = {
            "name": "speed",
            "time": {"start": 0.0, "stop": 1.0, "step": 0.01},
            "plant": {"fmu": str(fmu)},
            "controller": {"type": "lqr", "design_model": {"model": "remus"}},
            "output": {"csv": "unused.csv"},
        }
        return prepare(validate(document, source="s.yaml", base_dir=tmp_path), designs=designs).design_plant

    (A_fast, _), (A_slow, _) = design_plant(original), design_plant(slower)
    assert np.array_equal(A_fast, remus_model(u=2.0)[0]) and np.array_equal(A_slow, remus_model(u=1.54)[0])
