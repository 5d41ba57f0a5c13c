"""Sea-state spectra, discretisation and the wave exosystem (cosim.waves, cosim.wave_forces).

Every number is checked against an independent computation: scipy.integrate.quad of the
continuous spectrum, closed forms, scipy.linalg.expm of G, or a direct sum of cosines written
out here from the wave kinematics.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import subprocess
import sys
from functools import partial
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import yaml
from scipy.integrate import quad
from scipy.linalg import expm

from cosim.errors import InputError
from cosim.post.sea_state_figure import plot_waves
from cosim.waves import forces as wave_forces
from cosim.waves.exosystem import GRAVITY, depth_attenuation, encounter_frequency, force_time_series
from cosim.waves.sea_state import exosystem_from_spectrum
from cosim.waves.spectra import (
    WaveComponents,
    discretise_spectrum,
    jonswap_spectrum,
    pierson_moskowitz_spectrum,
    significant_wave_height,
)

# The packaged coefficient data (test_design_models checks it against the AuvNonlinear FMU's defaults).
COEFFICIENT_FILE = Path(__file__).resolve().parents[1] / "cosim" / "plant" / "remus_prestero2001.yaml"
GAINS = [1.1, 0.8, 1.3, 1.5]  # paper section 4


def sea(**changes):
    """The docs/sea-states.md example sea state with the paper's gains, with ``changes`` applied."""
    spec = {
        "type": "jonswap",
        "Hs": 2.0,
        "Tp": 9.0,
        "gamma": 3.3,
        "components": 16,
        "omega": [0.3, 2.5],
        "bins": "equal_energy",
        "seed": 7,
        "gains": list(GAINS),
    }
    spec.update(changes)
    return {key: value for key, value in spec.items() if value is not None}


@pytest.fixture(scope="module")
def coefficients():
    with COEFFICIENT_FILE.open() as stream:
        return yaml.safe_load(stream)


def integral(spectrum, a, b, *, peak=None):
    """quad of a spectrum, split at the peak where the JONSWAP sigma switches."""
    if peak is not None and a < peak < b:
        return integral(spectrum, a, peak) + integral(spectrum, peak, b)
    return quad(lambda w: float(spectrum(w)), a, b, epsabs=0.0, epsrel=1e-12, limit=200)[0]


# --------------------------------------------------------------------------- spectra


@pytest.mark.parametrize("hs, tp", [(2.0, 9.0), (0.5, 4.0), (6.0, 14.0)])
def test_pierson_moskowitz_m0_is_hs_squared_over_16(hs, tp):
    spectrum = partial(pierson_moskowitz_spectrum, hs=hs, tp=tp)
    m0 = integral(spectrum, 0.0, np.inf, peak=2 * np.pi / tp)
    assert m0 == pytest.approx(hs**2 / 16, rel=1e-9)


def test_pierson_moskowitz_matches_the_a_b_form():
    # docs/sea-states.md: the same as A w^-5 exp(-B w^-4), A = 487 Hs^2/Tp^4, B = 1949/Tp^4 (rounded constants).
    hs, tp = 2.0, 9.0
    omega = np.linspace(0.2, 3.0, 200)
    a, b = 487 * hs**2 / tp**4, 1949 / tp**4
    reference = a * omega**-5 * np.exp(-b * omega**-4)
    ours = pierson_moskowitz_spectrum(omega, hs=hs, tp=tp)
    # The rounding of B (1948.2 -> 1949) grows as omega^-4 into the low tail; compare where
    # the spectrum holds energy (above 1 % of its peak).
    significant = ours > 0.01 * ours.max()
    assert significant.sum() > 100
    np.testing.assert_allclose(ours[significant], reference[significant], rtol=5e-3)


def test_spectra_vanish_at_non_positive_frequency_without_warnings():
    with np.errstate(divide="raise", over="raise", invalid="raise"):
        values = jonswap_spectrum(np.array([-1.0, 0.0, 1e-3]), hs=2.0, tp=9.0)
    assert values[0] == 0.0 and values[1] == 0.0 and 0.0 <= values[2] < 1e-300


@pytest.mark.parametrize("gamma, tolerance", [(1.0, 1e-12), (2.0, 0.01), (3.3, 0.01), (5.0, 0.01), (7.0, 0.01), (10.0, 0.04)])
def test_jonswap_normalisation_roughly_preserves_hs(gamma, tolerance):
    # (1 - 0.287 ln gamma) is an empirical fit: within 1 % of Hs up to gamma = 7, 3.6 % at 10.
    hs, tp = 2.0, 9.0
    spectrum = partial(jonswap_spectrum, hs=hs, tp=tp, gamma=gamma)
    m0 = integral(spectrum, 0.0, np.inf, peak=2 * np.pi / tp)
    assert 4 * math.sqrt(m0) == pytest.approx(hs, rel=tolerance)


def test_jonswap_peak_factor_and_asymmetric_width():
    hs, tp, gamma = 2.0, 9.0, 3.3
    w0 = 2 * np.pi / tp

    def ratio(w):
        return jonswap_spectrum(w, hs=hs, tp=tp, gamma=gamma) / pierson_moskowitz_spectrum(w, hs=hs, tp=tp)

    factor = 1 - 0.287 * math.log(gamma)
    assert ratio(w0) == pytest.approx(factor * gamma, rel=1e-12)
    # One sigma below and above the peak, r = exp(-1/2) with sigma 0.07 and 0.09 respectively.
    expected = factor * gamma ** math.exp(-0.5)
    assert ratio(w0 * (1 - 0.07)) == pytest.approx(expected, rel=1e-12)
    assert ratio(w0 * (1 + 0.09)) == pytest.approx(expected, rel=1e-12)


# --------------------------------------------------------------------------- discretisation


@pytest.mark.parametrize("kind", ["jonswap", "pierson_moskowitz"])
def test_equal_energy_hs_within_truncation_error(kind):
    spec = sea(type=kind)
    exo = exosystem_from_spectrum(spec)
    density = (
        partial(jonswap_spectrum, hs=2.0, tp=9.0, gamma=3.3) if kind == "jonswap" else partial(pierson_moskowitz_spectrum, hs=2.0, tp=9.0)
    )
    peak = 2 * np.pi / 9.0
    lo, hi = spec["omega"]
    m0_total = integral(density, 0.0, np.inf, peak=peak)
    m0_outside = integral(density, 0.0, lo) + integral(density, hi, np.inf)
    truncated = m0_outside / m0_total
    hs_continuous = 4 * math.sqrt(m0_total)
    hs_discrete = significant_wave_height(exo.components)
    # Equal-energy bins carry the energy inside the range exactly ...
    assert hs_discrete == pytest.approx(4 * math.sqrt(m0_total - m0_outside), rel=1e-9)
    # ... so the only loss against the continuous spectrum is the truncation of the range.
    assert 0 < hs_continuous - hs_discrete <= hs_continuous * (1 - math.sqrt(1 - truncated)) * (1 + 1e-8)
    assert truncated < 0.01  # the example range keeps > 99 % of m0


def test_pierson_moskowitz_range_energy_closed_form():
    # m0 of PM over [lo, hi] is Hs^2/16 (exp(-1.25 (w0/hi)^4) - exp(-1.25 (w0/lo)^4)).
    lo, hi, hs, tp = 0.5, 1.5, 3.0, 7.0
    exo = exosystem_from_spectrum(sea(type="pierson_moskowitz", Hs=hs, Tp=tp, omega=[lo, hi], gamma=None))
    w0 = 2 * np.pi / tp
    m0 = hs**2 / 16 * (math.exp(-1.25 * (w0 / hi) ** 4) - math.exp(-1.25 * (w0 / lo) ** 4))
    assert 0.5 * np.sum(exo.components.amplitude**2) == pytest.approx(m0, rel=1e-10)


def _check_equal_energy_bins(density, lo: float, hi: float, l: int, *, peak: float, bins) -> None:
    """Against quad: every bin of the given ones holds total / l, its amplitude is sqrt(2 m0) and
    its frequency the energy centroid m1 / m0 inside the bin."""
    comps = discretise_spectrum(density, omega_range=[lo, hi], components=l, bins="equal_energy", seed=1)
    edges = lo + np.concatenate(([0.0], np.cumsum(comps.d_omega)))
    assert np.all(np.diff(edges) > 0) and edges[-1] == pytest.approx(hi, abs=1e-12)
    total = integral(density, lo, hi, peak=peak)
    for j in bins:
        a, b = edges[j], edges[j + 1]
        m0 = integral(density, a, b, peak=peak)
        m1 = integral(lambda w: w * density(w), a, b, peak=peak)
        assert m0 == pytest.approx(total / l, rel=1e-9)
        assert comps.amplitude[j] == pytest.approx(math.sqrt(2 * m0), rel=1e-9)
        assert comps.omega[j] == pytest.approx(m1 / m0, rel=1e-10)
        assert a < comps.omega[j] < b


def test_equal_energy_bins_hold_equal_energy_at_their_centroid():
    _check_equal_energy_bins(partial(jonswap_spectrum, hs=2.0, tp=9.0, gamma=3.3), 0.3, 2.5, 12, peak=2 * np.pi / 9.0, bins=range(12))


@pytest.mark.parametrize("l", [64, 512])
def test_equal_energy_bins_of_a_large_sea(l):
    # The edges of every bin are found all at once; a sample of the bins, both tails included.
    density = partial(jonswap_spectrum, hs=2.0, tp=8.0, gamma=3.3)
    _check_equal_energy_bins(density, 0.3, 2.5, l, peak=2 * np.pi / 8.0, bins=sorted({0, 1, l // 3, l // 2, l - 2, l - 1}))


def test_discretisation_needs_no_root_finder_from_scipy():
    # scipy.optimize alone took a quarter of a second to import, a third of a short sea run.
    code = (
        "import sys; from cosim.waves.sea_state import exosystem_from_spectrum; "
        "exosystem_from_spectrum({'type': 'jonswap', 'Hs': 2.0, 'Tp': 8.0, 'components': 16, 'omega': [0.3, 2.5], "
        "'force_model': 'long_wave'}, depth=10.0); print(sorted(m for m in sys.modules if m.startswith('scipy')))"
    )
    found = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert found.strip() == "[]"


def test_equal_width_bins_use_centres_and_paper_amplitudes():
    density = partial(pierson_moskowitz_spectrum, hs=2.0, tp=9.0)
    lo, hi, l = 0.3, 2.5, 16
    comps = discretise_spectrum(density, omega_range=[lo, hi], components=l, bins="equal_width", seed=3)
    width = (hi - lo) / l
    np.testing.assert_allclose(comps.d_omega, width, rtol=1e-12)
    np.testing.assert_allclose(comps.omega, lo + width * (np.arange(l) + 0.5), rtol=1e-12)
    np.testing.assert_allclose(comps.amplitude, np.sqrt(2 * density(comps.omega) * width), rtol=1e-12)
    # The midpoint rule converges to the energy in the range (0.16 % short at l = 16 for PM).
    m0_range = integral(density, lo, hi)
    assert 0.5 * np.sum(comps.amplitude**2) == pytest.approx(m0_range, rel=0.005)
    fine = discretise_spectrum(density, omega_range=[lo, hi], components=64, bins="equal_width")
    assert 0.5 * np.sum(fine.amplitude**2) == pytest.approx(m0_range, rel=1e-5)


def test_significant_wave_height_is_four_root_m0_and_the_signal_variance():
    comps = WaveComponents(omega=[0.5, 0.9], d_omega=[0.1, 0.1], amplitude=[0.3, 0.4], phase=[0.0, 1.0])
    assert significant_wave_height(comps) == pytest.approx(4 * math.sqrt((0.3**2 + 0.4**2) / 2), rel=1e-15)
    # The time variance of sum_j v_j is m0 (distinct frequencies), the definition behind Hs.
    exo = exosystem_from_spectrum(sea(gains=[1.0, 0.0, 0.0, 0.0]))
    t = np.linspace(0.0, 8000.0, 40001)
    f_w = force_time_series(exo, t)[:, 0]
    m0 = 0.5 * np.sum(exo.components.amplitude**2)
    assert np.mean(f_w**2) == pytest.approx(m0, rel=0.01)


def test_same_seed_identical_other_seed_other_phases():
    first, again, other = (exosystem_from_spectrum(sea(seed=s)) for s in (7, 7, 8))
    for name in ("omega", "d_omega", "amplitude", "phase"):
        assert np.array_equal(getattr(first.components, name), getattr(again.components, name))
    assert np.array_equal(first.G, again.G) and np.array_equal(first.H, again.H)
    assert np.array_equal(first.xi0, again.xi0)
    # Another seed moves every phase and nothing else.
    assert np.all(first.components.phase != other.components.phase)
    assert np.array_equal(first.components.amplitude, other.components.amplitude)
    # The phases are default_rng(seed) uniforms on [0, 2 pi).
    expected = np.random.default_rng(7).uniform(0.0, 2 * np.pi, size=16)
    np.testing.assert_array_equal(first.components.phase, expected)
    assert np.all((first.components.phase >= 0) & (first.components.phase < 2 * np.pi))


def test_components_are_immutable():
    comps = exosystem_from_spectrum(sea()).components
    with pytest.raises(dataclasses.FrozenInstanceError):
        comps.omega = np.zeros(16)
    with pytest.raises(ValueError):
        comps.amplitude[0] = 1.0


# --------------------------------------------------------------------------- exosystem


def test_gravity_is_scipys_standard_gravity():
    from scipy.constants import g

    assert g == GRAVITY


def direct_sum(comps, gains, t, *, depth=0.0, speed=0.0, heading=0.0):
    """F_c(t) = T_c sum_j L_j e^{-k d} cos(k U cos(beta) t - omega t + eps): the wave met by a
    vehicle whose position along the waves' direction is U cos(beta) t, written from scratch."""
    k = comps.omega**2 / GRAVITY
    angle = np.outer(t, k * speed * math.cos(heading) - comps.omega) + comps.phase
    v = comps.amplitude * np.exp(-k * depth) * np.cos(angle)
    return np.outer(v.sum(axis=1), gains)


@pytest.mark.parametrize(
    "changes, keywords",
    [
        ({}, {}),
        ({"bins": "equal_width", "type": "pierson_moskowitz"}, {"depth": 3.0}),
        # Following seas at 2 m/s over [3, 6] rad/s: components above g/U = 4.9 rad/s overtake
        # the vehicle, so their signed encounter frequency is negative.
        ({"omega": [3.0, 6.0], "Tp": 1.5, "components": 10}, {"speed": 2.0, "heading": 0.0, "depth": 0.5}),
        ({}, {"speed": 1.54, "heading": math.pi, "depth": 10.0}),
    ],
)
def test_exosystem_matches_direct_sum_of_cosines(changes, keywords):
    exo = exosystem_from_spectrum(sea(**changes), **keywords)
    l = len(exo.components)
    assert exo.G.shape == (2 * l, 2 * l) and exo.H.shape == (4, 2 * l) and exo.xi0.shape == (2 * l,)
    t = np.linspace(0.0, 40.0, 17)
    by_expm = np.array([exo.H @ expm(exo.G * tk) @ exo.xi0 for tk in t])
    expected = direct_sum(exo.components, GAINS, t, **keywords)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(by_expm, expected, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(force_time_series(exo, t), expected, rtol=0, atol=1e-9 * scale)
    if keywords.get("heading") == 0.0:
        # Following seas: some components must overtake the vehicle (negative signed
        # encounter frequency), so the phase flip is really exercised.
        signed = exo.components.omega * (1 - exo.components.omega * keywords["speed"] / GRAVITY)
        assert (signed < 0).any() and (signed > 0).any()


def test_long_wave_exosystem_matches_expm(coefficients):
    exo = exosystem_from_spectrum(sea(gains=None, force_model="long_wave"), depth=5.0, speed=1.5, heading=2.0, coefficients=coefficients)
    t = np.linspace(0.0, 30.0, 13)
    by_expm = np.array([exo.H @ expm(exo.G * tk) @ exo.xi0 for tk in t])
    direct = force_time_series(exo, t)
    np.testing.assert_allclose(by_expm, direct, rtol=0, atol=1e-9 * np.abs(direct).max())


def test_g_block_structure_and_initial_state():
    exo = exosystem_from_spectrum(sea(components=3))
    G, xi0, c = exo.G, exo.xi0, exo.components
    for j in range(3):
        block = G[2 * j : 2 * j + 2, 2 * j : 2 * j + 2]
        np.testing.assert_array_equal(block, [[0.0, 1.0], [-(c.omega[j] ** 2), 0.0]])
        # v_j(0) = L cos(eps), v_j'(0) = L omega sin(eps) for v = L cos(-omega t + eps).
        assert xi0[2 * j] == pytest.approx(c.amplitude[j] * math.cos(c.phase[j]), rel=1e-14)
        assert xi0[2 * j + 1] == pytest.approx(c.amplitude[j] * c.omega[j] * math.sin(c.phase[j]), rel=1e-14)
    off_blocks = G.copy()
    for j in range(3):
        off_blocks[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] = 0
    assert not off_blocks.any()
    np.testing.assert_array_equal(exo.H[:, 1::2], 0.0)


def test_encounter_frequency_closed_form():
    omega, speed = np.array([0.5, 1.0, 2.0]), 2.0
    head = encounter_frequency(omega, speed=speed, heading=math.pi)
    np.testing.assert_allclose(head, omega + omega**2 * speed / 9.80665, rtol=1e-14)
    following = encounter_frequency(omega, speed=speed, heading=0.0)
    np.testing.assert_allclose(following, np.abs(omega - omega**2 * speed / 9.80665), rtol=1e-14)
    np.testing.assert_allclose(encounter_frequency(omega, speed=speed, heading=math.pi / 2), omega, rtol=1e-14)
    # A wave whose phase speed g / omega equals U cos(beta) is met at frequency zero.
    assert encounter_frequency(9.80665 / 3.0, speed=3.0, heading=0.0) == pytest.approx(0.0, abs=1e-14)
    # The exosystem's oscillators run at omega_e: eig(G) = +- i omega_e.
    exo = exosystem_from_spectrum(sea(components=4), speed=speed, heading=math.pi)
    expected = encounter_frequency(exo.components.omega, speed=speed, heading=math.pi)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(exo.G).imag[::2] ** 2), np.sort(expected**2), rtol=1e-12)


@pytest.mark.parametrize("model", ["gains", "long_wave"])
def test_depth_attenuation_halves_force_at_g_ln2_over_omega_squared(model, coefficients):
    changes = {"components": 1} if model == "gains" else {"components": 1, "gains": None, "force_model": "long_wave"}
    surface = exosystem_from_spectrum(sea(**changes), depth=0.0, coefficients=coefficients)
    omega = surface.components.omega[0]
    half_depth = GRAVITY * math.log(2) / omega**2
    deep = exosystem_from_spectrum(sea(**changes), depth=half_depth, coefficients=coefficients)
    nonzero = surface.H[:, 0] != 0
    assert nonzero.sum() == (4 if model == "gains" else 2)
    np.testing.assert_allclose(deep.H[nonzero, 0] / surface.H[nonzero, 0], 0.5, rtol=1e-13)
    t = np.linspace(0.0, 20.0, 101)
    np.testing.assert_allclose(force_time_series(deep, t), 0.5 * force_time_series(surface, t), atol=1e-15)
    assert depth_attenuation(omega, depth=half_depth) == pytest.approx(0.5, rel=1e-14)


def test_constant_gains_without_depth_are_the_paper_model():
    exo = exosystem_from_spectrum(sea(components=5))
    np.testing.assert_array_equal(exo.H[:, 0::2], np.outer(GAINS, np.ones(5)))


def test_long_wave_force_through_the_mass_matrix(coefficients):
    depth = 4.0
    exo = exosystem_from_spectrum(sea(gains=None, force_model="long_wave"), depth=depth, coefficients=coefficients)
    rb, am = coefficients["rigid_body"], coefficients["added_mass"]
    rho_v = 1025.0 * rb["B"] / (1025.0 * 9.80665)
    mass = np.array([[rb["m"] - am["Z_wdot"], -am["Z_qdot"]], [-am["M_wdot"], rb["Iyy"] - am["M_qdot"]]])
    omega = exo.components.omega
    a_z = -(omega**2) * np.exp(-(omega**2) / 9.80665 * depth)  # vertical acceleration per unit v_j
    z_wave = (rho_v - am["Z_wdot"]) * a_z
    f_wq = np.linalg.inv(mass) @ np.vstack([z_wave, np.zeros_like(z_wave)])
    np.testing.assert_allclose(exo.H[0:2, 0::2], f_wq, rtol=1e-12)
    np.testing.assert_array_equal(exo.H[2:4, :], 0.0)
    # A path and a flat mapping give the same model as the nested mapping.
    from_path = exosystem_from_spectrum(sea(gains=None, force_model="long_wave"), depth=depth, coefficients=COEFFICIENT_FILE)
    flat = {**coefficients["rigid_body"], **coefficients["added_mass"]}
    from_flat = exosystem_from_spectrum(sea(gains=None, force_model="long_wave"), depth=depth, coefficients=flat)
    np.testing.assert_array_equal(from_path.H, exo.H)
    np.testing.assert_array_equal(from_flat.H, exo.H)


def test_added_mass_moment_makes_a_neutral_vehicle_follow_the_water(coefficients):
    # With M_wave = -M_wdot a_z kept, the load is close to M's first column times a_z.
    gain = wave_forces.long_wave_gain_matrix([1.0], [1.0], coefficients=coefficients, added_mass_moment=True)
    assert gain[0, 0] == pytest.approx(-1.0, rel=0.02)  # F_w ~ a_z = -omega^2 v
    assert abs(gain[1, 0]) < 0.02 * abs(gain[0, 0])


def test_default_coefficients_are_read_lazily(monkeypatch, tmp_path):
    from cosim.plant import coefficients

    missing = tmp_path / "nowhere.yaml"
    monkeypatch.setattr(coefficients, "default_coefficients_path", lambda: missing)
    exosystem_from_spectrum(sea())  # constant gains never open the file
    with pytest.raises(InputError, match=re.escape(str(missing))):
        exosystem_from_spectrum(sea(gains=None, force_model="long_wave"))


def test_bad_coefficients_name_the_field():
    with pytest.raises(InputError, match=r"coefficients: missing coefficient\(s\) added_mass\.Z_wdot") as info:
        exosystem_from_spectrum(sea(gains=None, force_model="long_wave"), coefficients={"rigid_body": {"m": 30.0, "B": 306.0, "Iyy": 3.45}})
    # all four added-mass terms reported at once
    assert all(f"added_mass.{k}" in str(info.value) for k in ("Z_wdot", "Z_qdot", "M_wdot", "M_qdot"))


def test_to_dict_is_plain_json():
    exo = exosystem_from_spectrum(sea(components=4), speed=1.0, heading=0.5)
    data = json.loads(json.dumps(exo.to_dict()))
    assert data["n"] == 8
    np.testing.assert_array_equal(np.array(data["G"]), exo.G)
    np.testing.assert_array_equal(np.array(data["H"]), exo.H)
    np.testing.assert_array_equal(np.array(data["xi0"]), exo.xi0)
    np.testing.assert_array_equal(np.array(data["components"]["omega_e"]), exo.omega_e)


def test_to_dict_of_a_large_sea_gives_g_by_its_blocks():
    exo = exosystem_from_spectrum(sea(components=64))
    data = json.loads(json.dumps(exo.to_dict()))
    assert "G" not in data and np.array(data["G_blocks"]).shape == (64, 2, 2)
    np.testing.assert_array_equal(scipy.linalg.block_diag(*data["G_blocks"]), exo.G)
    np.testing.assert_array_equal(np.array(data["H"]), exo.H)


def test_max_states_limits_the_components():
    with pytest.raises(InputError, match=r"spectrum\.components: expected an integer from 1 to 512"):
        exosystem_from_spectrum(sea(components=513))
    assert exosystem_from_spectrum(sea(components=512)).n == 1024
    assert exosystem_from_spectrum(sea(components=20), max_states=40).n == 40
    with pytest.raises(InputError, match=r"spectrum\.components: .* to 4 "):
        exosystem_from_spectrum(sea(components=5), max_states=8)


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"Hs": 0.0}, "spectrum.Hs: expected a number > 0, found 0.0"),
        ({"Hs": -1}, "spectrum.Hs: expected a number > 0, found -1"),
        ({"Hs": "2 m"}, "spectrum.Hs: expected a number > 0, found '2 m'"),
        ({"Tp": 0}, "spectrum.Tp: expected a number > 0, found 0"),
        ({"Tp": -9.0}, "spectrum.Tp:"),
        ({"gamma": 0.5}, "spectrum.gamma: expected a number in [1, 10], found 0.5"),
        ({"gamma": 10.5}, "spectrum.gamma: expected a number in [1, 10], found 10.5"),
        ({"components": 513}, "spectrum.components: expected an integer from 1 to 512"),
        ({"components": 0}, "spectrum.components:"),
        ({"components": True}, "spectrum.components:"),
        ({"components": 4.5}, "spectrum.components:"),
        ({"type": "bretschneider"}, "spectrum.type: expected one of jonswap, pierson_moskowitz, found 'bretschneider'"),
        ({"omega": [2.5, 0.3]}, "spectrum.omega: expected [lo, hi] in rad/s with 0 < lo < hi, found [2.5, 0.3]"),
        ({"omega": [0.0, 2.5]}, "spectrum.omega:"),
        ({"omega": [0.3]}, "spectrum.omega:"),
        ({"bins": "log"}, "spectrum.bins: expected one of equal_energy, equal_width"),
        ({"seed": -3}, "spectrum.seed: expected an integer >= 0"),
        ({"Hs": None}, "spectrum.Hs: required"),
        ({"force_model": "long_wave"}, "spectrum: expected exactly one of gains"),
        ({"gains": None}, "spectrum: expected exactly one of gains"),
        ({"gains": [1, 2, 3]}, "spectrum.gains: expected 4 numbers"),
        ({"force_model": "strip_theory", "gains": None}, "spectrum.force_model: expected one of long_wave"),
        ({"height": 2.0}, "spectrum.height: unknown key"),
    ],
)
def test_bad_spectrum_names_the_field(changes, field):
    with pytest.raises(InputError, match=re.escape(field)):
        exosystem_from_spectrum(sea(**changes))


def test_bad_keywords_name_the_argument():
    with pytest.raises(InputError, match=r"^depth: expected a number >= 0, found -1$"):
        exosystem_from_spectrum(sea(), depth=-1)
    with pytest.raises(InputError, match=r"heading: expected a number with speed"):
        exosystem_from_spectrum(sea(), speed=2.0)
    with pytest.raises(InputError, match=r"speed: expected a number >= 0"):
        encounter_frequency(1.0, speed=-1.0, heading=0.0)
    with pytest.raises(InputError, match=r"spectrum\.Hs: expected a number > 0"):
        jonswap_spectrum(1.0, hs=-1.0, tp=9.0)


def test_all_problems_reported_at_once():
    spec = sea(type="nope", Hs=-1, Tp=0, components=600, omega=[3, 1], seed=-1)
    with pytest.raises(InputError) as info:
        exosystem_from_spectrum(spec, where="disturbance.spectrum", depth=-2)
    fields = [line.split(":")[0] for line in info.value.problems]
    assert fields == [
        "disturbance.spectrum.type",
        "disturbance.spectrum.Hs",
        "disturbance.spectrum.Tp",
        "disturbance.spectrum.components",
        "disturbance.spectrum.omega",
        "disturbance.spectrum.seed",
        "depth",
    ]
    assert isinstance(info.value, ValueError)


def test_no_energy_in_range_is_reported():
    with pytest.raises(InputError, match=r"spectrum\.omega: the spectrum has no energy"):
        exosystem_from_spectrum(sea(omega=[0.01, 0.02]))


# --------------------------------------------------------------------------- plot


def test_plot_waves_writes_a_png_with_three_panels(tmp_path):
    path = tmp_path / "waves.png"
    fig = plot_waves(sea(gains=None, force_model="long_wave"), path=path, depth=5.0, coefficients=COEFFICIENT_FILE)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(fig.axes) == 3
    spectrum_ax, amplitude_ax, force_ax = fig.axes
    exo = exosystem_from_spectrum(sea(gains=None, force_model="long_wave"), depth=5.0, coefficients=COEFFICIENT_FILE)
    # The marked components are the exosystem's, and the force panel shows F_w and F_q only.
    markers = spectrum_ax.lines[1]
    np.testing.assert_allclose(markers.get_xdata(), exo.components.omega)
    assert [line.get_label() for line in force_ax.lines] == ["F_w", "F_q"]
    np.testing.assert_allclose(force_ax.lines[0].get_ydata(), force_time_series(exo, force_ax.lines[0].get_xdata())[:, 0])
    assert amplitude_ax.containers  # the stem plot of L_j
