"""The test building blocks (studies/characterisation.py): creep and
relaxation of one bond against the exact solutions of compare_laws, the DMA
of a chain with free masses against the exact steady state of the column,
the specimens' geometry, the closed forms, and bad input refused before any
run."""

import math

import numpy as np
import pytest

from viscobond.studies import characterisation as ch
from viscobond.studies import compare_laws as cl
from viscobond.systems.bond_laws import Burgers, KelvinVoigt, Maxwell

E, ETA = 3e8, 2e6          # [Pa], [Pa s]
TAU = ETA / E


def constants(specimen):
    """k = E A / L, C = eta A / L of a one-bond specimen [N/m, N s/m]."""
    factor = specimen.area / specimen.gauge_length
    return E * factor, ETA * factor


def test_creep_of_one_bond_is_the_exact_damped_solution():
    """The damped creep is the linear ODE m x'' = P - F - c x' with the
    Maxwell bond F, solved exactly by compare_laws.creep (the damper its
    dashpot). The scheme's errors, leapfrog's and the damper's half-step
    velocity, act on the critically damped transient only (~ P/k over the
    first 1/w0); measured 9e-5 of the largest elongation."""
    s = ch.bond(Maxwell(relaxation="exponential"), young=E, viscosity=ETA)
    ds = ch.creep(s, 1e5, 2 * TAU, samples=41)
    k, C = constants(s)
    c = ds.attrs["damping_N_s_m"]
    assert c == pytest.approx(2 * math.sqrt(k * s.particles.mass[1]), rel=1e-12)
    exact = cl.creep(cl.Model(weights=(k,), rates=(k / C,), dashpot=c), s.particles.mass[1],
                     1e5 * s.area, ds.time.values)
    elongation = ds.strain.values * s.gauge_length
    assert np.abs(elongation - exact).max() < 5e-4 * exact.max()
    assert ds.attrs["damping_bias"] == pytest.approx(c / C)
    assert ds.attrs["test"] == "creep" and ds.attrs["viscosity"] == ETA
    assert ds.attrs["law"] == "Maxwell(relaxation='exponential', relax_moments=False)"


def test_relaxation_of_one_bond_is_boltzmann_to_round_off():
    """Both spheres prescribed, the ramp at constant velocity over every
    step: the exponential update is exact (compare_laws.relaxation)."""
    s = ch.bond(Maxwell(relaxation="exponential"), young=E, viscosity=ETA)
    ds = ch.relaxation(s, 1e-3, 2 * TAU, ramp=0.05 * TAU, samples=41)
    k, C = constants(s)
    exact = cl.relaxation(cl.Model(weights=(k,), rates=(k / C,)), 1e-3 * s.gauge_length,
                          0.05 * TAU, ds.time.values)
    assert np.abs(ds.stress.values * s.area - exact).max() < 1e-12 * exact.max()
    assert ds.strain.values[-1] == pytest.approx(1e-3, rel=1e-12)


def test_dma_of_a_chain_with_free_masses_meets_the_column():
    """Three bonds, two free spheres, driven at w = w_1 / 100: the mean end
    force is the column's exact steady state (column_modulus) to the
    scheme's error (second order, (w dt)^2 / 12 ~ 1e-6 here) and what is
    left of the start's transients (the elastic modes' ring, amplitude ~
    w / w_1, and the bonds' memory, both decaying as e^{-t / (2 tau)} or
    faster, e^-6 after the discarded 12 tau); the measured inertial force
    is the predicted one to that accuracy; the law's closed form is missed
    by the inertial effect itself, larger than the tolerance."""
    law = Maxwell(relaxation="exponential")
    s = ch.chain(3, law, young=E, viscosity=ETA)
    k = E * s.material["bond_area_m2"] / s.material["length_init_m"]
    m = float(s.particles.mass[1])
    omega = 2 * math.sqrt(k / m) * math.sin(math.pi / 6) / 100
    s = ch.chain(3, law, young=E, viscosity=E / omega)    # w tau = 1
    ds = ch.dma(s, [omega / (2 * math.pi)], periods=2)
    modulus = complex(ds.storage[0] + 1j * ds.loss[0])
    law_modulus = complex(ch.closed_form(ds)[0])
    column, inertia = ch.column_modulus(law_modulus, omega, m, 3, s.material["bond_area_m2"],
                                        s.material["length_init_m"])
    assert abs(modulus - column) < 1e-5 * abs(column)
    assert float(ds.inertia_ratio[0]) == pytest.approx(inertia, rel=1e-3)
    # the quasi-static condition's prediction w^2 m N (N - 1) / (2 |k*|), first order
    assert inertia == pytest.approx(omega**2 * m * 3 / abs(law_modulus * s.material[
        "bond_area_m2"] / s.material["length_init_m"]), rel=1e-2)
    assert abs(modulus - law_modulus) > 1e-5 * abs(law_modulus)


def test_block_geometry():
    s = ch.block(2, 3, Maxwell(), young=E, viscosity=ETA)
    assert len(s.particles) == 16 and len(s.clamped) == len(s.driven) == 4
    assert len(s.bonds) == 4 * 3 + 4 * 4                  # columns along x, then the layers'
    assert s.gauge_length == pytest.approx(3 * s.material["length_init_m"])
    assert s.area == pytest.approx(4 * s.material["bond_area_m2"])
    assert np.all(s.particles.fixed_translation[s.clamped])


def test_closed_forms():
    """Maxwell's E', E'' as written in the issue; Burgers' 1 / J* against its
    relaxation modulus (compare_laws.burgers_model, Findley et al.) through
    E* = sum g_i i w / (r_i + i w); Kelvin-Voigt E + i w eta; a user's law
    from its relaxation modulus (the standard linear solid)."""
    w = np.logspace(-2, 2, 9) / TAU
    x = w * TAU
    maxwell = ch.complex_modulus("Maxwell", w, E, ETA)
    assert np.allclose(maxwell.real, E * x**2 / (1 + x**2), rtol=1e-14)
    assert np.allclose(maxwell.imag, E * x / (1 + x**2), rtol=1e-14)
    model = cl.burgers_model(E, ETA, 0.7 * E, 3 * ETA)
    prony = sum(g * 1j * w / (r + 1j * w) for g, r in zip(model.weights, model.rates))
    assert np.allclose(ch.complex_modulus(Burgers(), w, E, ETA, 0.7 * E, 3 * ETA), prony,
                       rtol=1e-12, atol=0)
    assert np.array_equal(ch.complex_modulus(KelvinVoigt(), w, E, ETA), E + 1j * w * ETA)

    class StandardLinearSolid:   # a user's law: its relaxation modulus, as compare-laws takes it
        def relaxation_modulus(self, k, c, k_kelvin, c_kelvin):
            return {"stiffness": 0.5 * k, "weights": (k,), "rates": (k / c,)}

    sls = ch.complex_modulus(StandardLinearSolid(), w, E, ETA)
    assert np.allclose(sls.real, E * (0.5 + x**2 / (1 + x**2)), rtol=1e-14)
    assert np.allclose(sls.imag, E * x / (1 + x**2), rtol=1e-14)
    with pytest.raises(ValueError, match="no closed form for law 'Trapezoid'"):
        ch.complex_modulus("Trapezoid", w, E)


@pytest.mark.parametrize("call, message", [
    (lambda: ch.bond(Maxwell(), young=-1.0, viscosity=ETA), "young: expected a finite"),
    (lambda: ch.bond(Maxwell(), young=E, viscosity="x"), "viscosity: expected"),
    (lambda: ch.bond(KelvinVoigt(), young=E, viscosity=math.inf), "finite"),
    (lambda: ch.chain(0, Maxwell()), r"n \(bonds\) must be an integer >= 1"),
    (lambda: ch.creep(ch.bond(Maxwell(), young=E), 0.0, 1.0), "stress must be"),
    (lambda: ch.creep(ch.bond(Maxwell(), young=E), 1e5, 1.0, damping=-1.0), "damping must be"),
    (lambda: ch.relaxation(ch.bond(Maxwell(), young=E), 1e-3, 1.0, ramp=-1), "ramp must be"),
    (lambda: ch.dma(ch.bond(Maxwell(), young=E), [-1.0]), "frequencies must be"),
    (lambda: ch.dma(ch.bond(Maxwell(), young=E), [1.0], periods=0), "periods must be"),
    (lambda: ch.creep("bond", 1e5, 1.0), "expected a Specimen"),
])
def test_bad_input_refused(call, message):
    with pytest.raises(ValueError, match=message):
        call()
