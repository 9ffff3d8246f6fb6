"""critical_timestep and Scene.run's dt="auto" / refusal (SPEC.md "Time step").

The reference ("observed") critical step of each elastic case is 2 / w_max of
the scene linearised about its initial state, from the exact eigenvalues of
M^-1/2 K M^-1/2 assembled here from SPEC.md (fixed degrees of freedom
removed), and confirmed by runs just below (stable) and just above (blown
up). The explicit-relaxation boundary is observed by bisection on dt over
short runs.
"""

import numpy as np

import linearised as exact
import pytest

from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, critical_timestep, default_pipeline
from viscobond.studies.analysis import bond_stiffness
from viscobond.studies.stability import light_spheres
from viscobond.systems.bond_laws import Maxwell
from viscobond import testing
from viscobond.testing import block, chain, lattice


# -- the exact linearised reference -------------------------------------------------
def linearised(p, b):
    """(w^2 ascending, eigenvectors, rotational mask) over the free dofs."""
    return exact.modes(p, b)


def exact_step(p, b):
    return 2.0 / np.sqrt(linearised(p, b)[0][-1])


def scene_of(p, b, law=None):
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=law, breakage=False)
    return scene


def blows_up(make, dt, steps, law=None, seed=0):
    """viscobond.testing.blows_up (True when the excited copy's velocities
    grew 100-fold or went non-finite), in this file's argument order."""
    return testing.blows_up(make, law, dt, steps, seed)


# -- cases -------------------------------------------------------------------------
CASES = {"chain": chain, "lattice": lattice, "rotation": light_spheres}


@pytest.mark.parametrize("case", CASES)
def test_estimate_is_within_ten_percent_below_the_blow_up_step(case):
    make = CASES[case]
    p, b = make()
    observed = exact_step(p, b)
    estimate = critical_timestep(scene_of(p, b))
    # the reference is the blow-up step: stable just below, blown up just above
    steps = 1500
    assert not blows_up(make, 0.98 * observed, steps)
    assert blows_up(make, 1.02 * observed, steps)
    ratio = float(estimate) / observed
    assert 0.9 <= ratio <= 1.0, (case, ratio)
    # the certainly-unstable bound is above the true limit, and it is unstable there
    assert estimate.unstable_above >= observed * (1 - 1e-12)
    assert blows_up(make, 1.02 * estimate.unstable_above, steps)
    print(f"{case}: estimate / observed = {ratio:.4f} ({estimate.branch}), "
          f"unstable_above / observed = {estimate.unstable_above / observed:.4f}")


def test_rotation_case_is_rotation_dominated_and_needs_the_rotational_part():
    """The top mode of light_spheres lives in the rotations, and an estimate
    from the translational stiffness alone (the per-particle summed
    |entries| of the translational rows, with the rotations clamped) is above
    the observed step: the rotational part is needed."""
    p, b = light_spheres()
    w2, vec, rotational = linearised(p, b)
    assert np.sum(vec[rotational, -1] ** 2) > 0.5
    assert critical_timestep(scene_of(p, b)).branch == "rotational"
    p.fixed_rotation[:] = True
    translational_only = exact_step(p, b)  # even its exact value is too large
    p.fixed_rotation[:] = False
    assert translational_only > 1.2 * exact_step(p, b)
    assert blows_up(light_spheres, 0.9 * translational_only, 1500)


# -- explicit relaxation ---------------------------------------------------------------
def anchored(tau_w0):
    """A particle on an axial bond to a clamped one, its rotation held, with
    tau_n = tau_w0 / w0 (w0 = sqrt(k_a / m))."""
    def make():
        p = Particles()
        n = np.array([0.6, 0.0, 0.8])
        p.add(position=[[0, 0, 0], 2.1e-3 * n], radius=[1e-3, 1.1e-3], density=2500.0)
        p.fixed_translation[0] = p.fixed_rotation[0] = p.fixed_rotation[1] = True
        b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.6, young=1e8, poisson=0.3)
        w0 = np.sqrt(bond_stiffness(b)["k_a"][0] / p.mass[1])
        b.viscosity = b.young * tau_w0 / w0
        return p, b
    return make


def formula_step(w0, tau):
    """The dt solving (dt w0)^2 + 2 dt / tau = 4."""
    return (-1 / tau + np.sqrt(1 / tau**2 + 4 * w0**2)) / w0**2


def observed_blow_up(make, law, low, high, steps=3000, iterations=12):
    assert not blows_up(make, low, steps, law) and blows_up(make, high, steps, law)
    for _ in range(iterations):
        mid = 0.5 * (low + high)
        if blows_up(make, mid, steps, law):
            high = mid
        else:
            low = mid
    return 0.5 * (low + high)


@pytest.mark.parametrize("tau_w0", [0.3, 1.0, 4.0])
def test_explicit_relaxation_boundary(tau_w0):
    """The observed blow-up step of the explicit update follows
    (dt w0)^2 + 2 dt / tau = 4 within 5 % (dt / tau from 1.6 to 0.3 here),
    the estimate is that boundary and not above what is observed, and the
    exponential update is stable there (and 10 % beyond)."""
    make = anchored(tau_w0)
    p, b = make()
    w0 = np.sqrt(bond_stiffness(b)["k_a"][0] / p.mass[1])
    tau = tau_w0 / w0
    formula = formula_step(w0, tau)
    observed = observed_blow_up(make, Maxwell("explicit"), 0.8 * formula, 1.25 * formula)
    assert abs(observed / formula - 1) <= 0.05, (observed, formula)
    estimate = critical_timestep(scene_of(p, b, Maxwell("explicit")))
    assert estimate.branch == "viscous" and estimate.bond == 0
    assert 0.9 * observed <= estimate <= observed, (float(estimate), observed)
    assert estimate.unstable_above == pytest.approx(formula, rel=1e-9)
    for dt in (observed, 1.1 * observed):
        assert dt < 2 / w0
        assert not blows_up(make, dt, 3000, Maxwell("exponential"))
    exponential = critical_timestep(scene_of(p, b, Maxwell("exponential")))
    assert exponential.branch != "viscous"
    assert float(exponential) == pytest.approx(2 / w0, rel=1e-9)
    print(f"tau w0 = {tau_w0}: dt/tau = {formula / tau:.3f}, observed / formula = "
          f"{observed / formula:.4f}, estimate / observed = {estimate / observed:.4f}")


# -- Scene.run --------------------------------------------------------------------------
def test_auto_runs_at_safety_times_the_estimate():
    p, b = lattice()
    rng = np.random.default_rng(1)
    p.velocity = rng.normal(0, 1e-3, (len(p), 3))
    scene = scene_of(p, b)
    estimate = critical_timestep(scene)
    scene.run(steps=500, dt="auto", safety=0.8, progress=False)
    assert scene.clock.dt == pytest.approx(0.8 * float(estimate), rel=1e-12)
    assert scene.time == pytest.approx(500 * 0.8 * float(estimate), rel=1e-12)
    assert np.abs(p.velocity).max() < 0.1
    scene.run(steps=10, dt="auto", progress=False)  # default safety 0.5
    assert scene.clock.dt == pytest.approx(0.5 * float(estimate), rel=1e-3)
    with pytest.raises(ValueError, match="safety"):
        scene.run(steps=1, dt="auto", safety=1.5)
    with pytest.raises(ValueError, match="'auto'"):
        scene.run(steps=1, dt="fast")


def test_unstable_dt_is_refused_naming_bond_and_bound_unless_insisted():
    p, b = chain()
    scene = scene_of(p, b)
    estimate = critical_timestep(scene)
    bound = estimate.unstable_above
    k = estimate.unstable_bond
    with pytest.raises(ValueError, match=rf"bond {k} \(particles {b.i[k]}-{b.j[k]}\) limits "
                                         rf"the step to {bound:.6g} s \((translational|"
                                         rf"rotational) branch\).*insist=True"):
        scene.run(steps=10, dt=1.05 * bound)
    assert scene.step == 0
    # a dt between the estimate and the known-unstable bound is the user's call
    scene.run(steps=2, dt=0.5 * (float(estimate) + bound), progress=False)
    assert scene.step == 2
    scene.run(steps=3, dt=1.05 * bound, insist=True, progress=False)
    assert scene.step == 5


def test_explicit_relaxation_refusal_names_the_viscous_branch():
    make = anchored(0.3)
    p, b = make()
    scene = scene_of(p, b, Maxwell("explicit"))
    bound = critical_timestep(scene).unstable_above
    with pytest.raises(ValueError, match=r"bond 0 \(particles 0-1\).*viscous branch"):
        scene.run(steps=1, dt=1.01 * bound)
    scene = scene_of(*make(), Maxwell("exponential"))
    scene.run(steps=1, dt=1.01 * bound, progress=False)  # no viscous limit there


def test_nothing_to_estimate_from():
    p = Particles()
    p.add(position=[[0, 0, 0], [3e-3, 0, 0]], radius=1e-3, density=2500.0)
    scene = Scene(p)
    scene.pipeline = default_pipeline(scene)
    with pytest.raises(ValueError, match="nothing to estimate from"):
        critical_timestep(scene)
    with pytest.raises(ValueError, match="nothing to estimate from"):
        scene.run(steps=1, dt="auto")
    scene.run(steps=1, dt=1e-3, progress=False)  # a number is not checked


# -- other laws ---------------------------------------------------------------------------
@pytest.mark.parametrize("gamma_w0", [0.3, 3.0])
def test_kelvin_voigt_dashpot_boundary(gamma_w0):
    """Leapfrog with the dashpot on the half-step velocity: a mass on a spring
    and dashpot is stable while (dt w0)^2 + 2 dt gamma < 4, gamma = c / m,
    c = eta A / L_init; observed within 5 %, the estimate not above it."""
    from viscobond.systems.bond_laws import KelvinVoigt

    def make():
        p, b = anchored(1.0)()
        w0 = np.sqrt(bond_stiffness(b)["k_a"][0] / p.mass[1])
        b.viscosity = gamma_w0 * w0 * p.mass[1] * b.length_init[0] / (np.pi * b.radius[0] ** 2)
        return p, b

    p, b = make()
    w0 = np.sqrt(bond_stiffness(b)["k_a"][0] / p.mass[1])
    g = gamma_w0 * w0
    formula = 4 / (g + np.sqrt(g**2 + 4 * w0**2))
    observed = observed_blow_up(make, KelvinVoigt(), 0.8 * formula, 1.25 * formula)
    assert abs(observed / formula - 1) <= 0.05, (observed, formula)
    estimate = critical_timestep(scene_of(p, b, KelvinVoigt()))
    assert estimate.branch == "viscous"
    assert 0.9 * observed <= estimate <= observed, (float(estimate), observed)


@pytest.mark.parametrize("tau_w0, kelvin, tau_k_w0", [(1.0, 1.0, 1.0), (0.5, 2.0, 3.0)])
def test_burgers_explicit_estimate_is_below_the_blow_up_step(tau_w0, kelvin, tau_k_w0):
    """Burgers, explicit: the estimate (Maxwell's boundary with the fast rate
    r2 for 1 / tau) is within 10 % below the observed blow-up step, and a dt
    between the two is not refused."""
    from viscobond.systems.bond_laws import Burgers

    def make():
        p, b = anchored(tau_w0)()
        w0 = np.sqrt(bond_stiffness(b)["k_a"][0] / p.mass[1])
        b.kelvin_young = kelvin * b.young
        b.kelvin_viscosity = b.kelvin_young * tau_k_w0 / w0
        return p, b

    p, b = make()
    estimate = critical_timestep(scene_of(p, b, Burgers("explicit")))
    observed = observed_blow_up(make, Burgers("explicit"), 0.5 * estimate, 2 * estimate,
                                iterations=10)
    assert 0.9 * observed <= estimate <= observed, (float(estimate), observed)
    assert estimate.unstable_above >= observed


# -- the law protocol: the estimate asks the law --------------------------------------------
class ScaledMaxwell(Maxwell):
    """A user's law (outside the package): Maxwell whose instantaneous moduli
    it declares as ``factor`` times the table's. It only declares; the
    kernel stays Maxwell's, so only the estimate is under test."""

    def __init__(self, factor, relaxation="explicit"):
        super().__init__(relaxation)
        self.factor = factor

    def moduli(self, bonds):
        E, G = super().moduli(bonds)
        return self.factor * E, self.factor * G


def test_engine_names_no_bond_law_class():
    """engine/ imports nothing from systems.bond_laws (the laws declare their
    moduli and viscous limits; critical_timestep only asks)."""
    import ast
    import pathlib

    import viscobond.engine as engine

    for path in pathlib.Path(engine.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert "bond_laws" not in (node.module or ""), (path.name, node.module)
            elif isinstance(node, ast.Import):
                assert not any("bond_laws" in a.name for a in node.names), path.name


def test_the_estimate_follows_the_moduli_a_law_declares():
    """Four times the stiffness halves the elastic step, exactly."""
    p, b = chain()
    plain = critical_timestep(scene_of(p, b, Maxwell("exponential")))
    stiff = critical_timestep(scene_of(p, b, ScaledMaxwell(4.0, "exponential")))
    assert float(stiff) == pytest.approx(0.5 * float(plain), rel=1e-12)
    assert stiff.unstable_above == pytest.approx(0.5 * plain.unstable_above, rel=1e-12)


def test_a_law_with_no_viscous_limit_gets_the_elastic_estimate():
    """A BondLaw subclass declaring nothing (its update exact or stable) is
    estimated from the default moduli: the elastic limit, no viscous branch."""
    from viscobond.systems.bond_laws.base import BondLaw

    class Declares(BondLaw):
        reads = Maxwell.reads

    make = anchored(0.3)
    p, b = make()
    w0 = np.sqrt(bond_stiffness(b)["k_a"][0] / p.mass[1])
    estimate = critical_timestep(scene_of(p, b), law=Declares())
    assert estimate.branch == "translational"
    assert float(estimate) == pytest.approx(2 / w0, rel=1e-9)


def test_a_limit_that_is_neither_relaxing_nor_dashpot_is_a_type_error():
    class Odd(Maxwell):
        def timestep_limits(self, bonds):
            return ("fast",)

    p, b = anchored(1.0)()
    with pytest.raises(TypeError, match="Relaxing or a Dashpot"):
        critical_timestep(scene_of(p, b), law=Odd())


@pytest.mark.parametrize("make", [chain, lattice], ids=["chain", "lattice"])
def test_closed_form_pair_modes_equal_the_12_by_12_eigenproblem(make):
    """The refusal check's per-bond w^2 (systems.kernels.timestep.pair_modes,
    closed form) against LAPACK's eigh of each bond's 12 x 12 block, with
    random fixed ends and perturbed geometry: 1e-13 of the largest (the
    blocks' round-off is some 1e-15), and the same branch wherever the top
    eigenvalue is separated from the next but one (the shear-bending mode
    is double: its two copies, across e2 and e3, have the same rotation
    share, so any vector of their plane gives the same branch)."""
    from viscobond.systems.kernels.timestep import pair_modes

    p, b = make()
    rng = np.random.default_rng(3)
    for trial in range(4):
        if trial:
            p.fixed_translation[:] = rng.random(len(p)) < 0.25
            p.fixed_rotation[:] = rng.random(len(p)) < 0.25
            p.position = p.position + rng.normal(0, 2e-5, p.position.shape)
        ns = dense_blocks(scene_of(p, b, Maxwell("exponential")))
        w2_ref, modes = np.linalg.eigh(ns.blocks)
        st = np.where(p.fixed_translation, 0.0, 1 / np.sqrt(p.mass))
        sr = np.where(p.fixed_rotation, 0.0, 1 / np.sqrt(p.inertia))
        w2, rotational = pair_modes(p.position, ns.image, ns.cell, ns.i, ns.j, ns.k_a, ns.k_s,
                                    ns.k_b, ns.k_tor, st, sr)
        assert np.abs(w2 - w2_ref[:, -1]).max() <= 1e-13 * w2_ref[:, -1].max()
        separated = w2_ref[:, -1] - w2_ref[:, -3] > 1e-6 * w2_ref[:, -1]
        want = np.sum(modes[:, [3, 4, 5, 9, 10, 11], -1] ** 2, axis=1) > 0.5
        assert separated.any()
        np.testing.assert_array_equal(rotational[separated], want[separated])


# -- the streamed bound against the dense one it replaced -------------------------------------
def dense_blocks(scene, law=None):
    """The live bonds' columns and their mass-normalised 12 x 12 blocks, all
    held at once (the dense implementation engine.timestep streamed)."""
    from viscobond.engine import timestep

    laws, bonds, p, live, st, sr = timestep._setup(scene, law)
    ns = timestep._chunk(laws, bonds, p, live, st, sr)
    per_particle = np.concatenate([np.repeat(st[:, None], 3, 1), np.repeat(sr[:, None], 3, 1)], 1)
    dof = np.concatenate([6 * ns.i[:, None] + np.arange(6), 6 * ns.j[:, None] + np.arange(6)], 1)
    ns.scale = per_particle.reshape(-1)[dof]
    ns.rc = p.position[ns.j] - p.position[ns.i]
    ns.blocks = timestep.bond_blocks(ns.rc, ns.k_a, ns.k_s, ns.k_b, ns.k_tor, ns.scale)
    return ns


def dense_block_bound(blocks, i, j, n_particles, iterations):
    """The dense block bound: (bound, particle, top eigenvector, bond index)."""
    U, sv, Vt = np.linalg.svd(blocks[:, :6, 6:])
    QL = np.einsum("bik,bk,bjk->bij", U, sv, U)
    QR = np.einsum("bki,bk,bkj->bij", Vt, sv, Vt)
    w = np.ones(n_particles)
    best = (np.inf, -1, None, None)
    for _ in range(iterations + 1):
        t = np.clip(w[j] / w[i], 1e-8, 1e8)[:, None, None]
        left, right = blocks[:, :6, :6] + t * QL, blocks[:, 6:, 6:] + QR / t
        M = np.zeros((n_particles, 6, 6))
        np.add.at(M, i, left)
        np.add.at(M, j, right)
        lam = np.linalg.eigvalsh(M)[:, -1]
        top = int(np.argmax(lam))
        if lam[top] < best[0]:
            best = (float(lam[top]), top, left, right)
        if not lam[top] > 0:
            break
        w = np.maximum(w * lam / lam[top], 1e-8)
    bound, top, left, right = best
    if not bound > 0:
        return 0.0, -1, None, -1
    Mtop = left[i == top].sum(axis=0) + right[j == top].sum(axis=0)
    vec = np.linalg.eigh(Mtop)[1][:, -1]
    share = np.where(i == top, np.einsum("k,bkl,l->b", vec, left, vec), 0.0) + \
        np.where(j == top, np.einsum("k,bkl,l->b", vec, right, vec), 0.0)
    return bound, top, vec, int(np.argmax(share))


def dense_estimate(scene, law=None, iterations=40):
    """(elastic bound, particle, vector, bond row, viscous step, its bond row)."""
    from viscobond.engine import timestep

    ns = dense_blocks(scene, law)
    bound, top, vec, k = dense_block_bound(ns.blocks, ns.i, ns.j, ns.n_particles, iterations)
    rates = []
    for law_ in ns.laws:
        for limit in law_.timestep_limits(ns):
            if isinstance(limit, timestep.Relaxing):
                rates.append(limit.rate)
            else:
                c, zero = limit.coefficient, np.zeros_like(limit.coefficient)
                dashpot = timestep.bond_blocks(ns.rc, c, c, zero, zero, ns.scale)
                rates.append(np.full(len(c), dense_block_bound(dashpot, ns.i, ns.j,
                                                               ns.n_particles, iterations)[0]))
    viscous, viscous_bond = np.inf, -1
    if rates:
        rate = np.max(rates, axis=0)
        steps = timestep._viscous_step(bound, rate)
        b = int(np.argmin(steps))
        if rate[b] > 0 and steps[b] < 2.0 / np.sqrt(bound):
            viscous, viscous_bond = float(steps[b]), int(ns.live[b])
    return bound, top, vec, int(ns.live[k]), viscous, viscous_bond


def random_cluster(seed=5, n=40):
    """A random loose cluster: spheres of mixed sizes in a box, bonded where
    their surfaces are within 0.6 of the smaller radius, some ends fixed,
    mixed moduli (a heterogeneous scene with no symmetry)."""
    rng = np.random.default_rng(seed)
    p = Particles()
    radius = rng.uniform(0.7e-3, 1.3e-3, n)
    p.add(position=rng.uniform(0, 7e-3, (n, 3)), radius=radius, density=2500.0)
    p.fixed_translation[:] = rng.random(n) < 0.1
    p.fixed_rotation[:] = rng.random(n) < 0.15
    pairs = [(a, c) for a in range(n) for c in range(a + 1, n)
             if np.linalg.norm(p.position[a] - p.position[c]) - radius[a] - radius[c]
             < 0.6 * min(radius[a], radius[c])]
    b = Bonds.from_pairs(p, pairs, radius_ratio=0.5, young=1e8, poisson=0.3, length="centre")
    b.young = b.young * rng.uniform(0.5, 2.0, len(b))
    b.viscosity = b.young * rng.uniform(1e-6, 1e-5, len(b))
    b.intact[rng.random(len(b)) < 0.1] = False
    return p, b


def jittered_block():
    """viscobond.testing.block(3): a cubic block whose jitter breaks the
    lattice's symmetry (its top modes and limiting bond are unique)."""
    p, b, _ = block(3)
    return p, b


@pytest.mark.parametrize("make", [chain, random_cluster, jittered_block],
                         ids=["chain", "random cluster", "jittered block"])
def test_streamed_bound_equals_the_dense_one(make):
    """critical_timestep (closed-form bond-end blocks, particle by particle,
    certified warm-started eigenvalues) against the dense 12 x 12 blocks,
    SVDs and eigvalsh it replaced, with the full reweighting: the elastic
    bound (exponential Maxwell) and the viscous steps (explicit Maxwell,
    Kelvin-Voigt's dashpot bound) to 1e-13 (the streamed lambda_max(M_p)
    are certified to 1e-13 relative, the dense ones are LAPACK's, good to
    some 1e-15; measured 2e-16 to 2.4e-14), and the same limiting
    particle, bond, branch and viscous bond."""
    from viscobond.systems.bond_laws import KelvinVoigt

    p, b = make()
    if make is not random_cluster:
        b.viscosity = b.young * 3e-6
    for law in (Maxwell("exponential"), Maxwell("explicit"), KelvinVoigt()):
        scene = scene_of(p, b, law)
        bound, top, vec, bond, viscous, viscous_bond = dense_estimate(scene)
        estimate = critical_timestep(scene)
        assert estimate.w_max_bound ** 2 == pytest.approx(bound, rel=1e-13)
        assert estimate.elastic == pytest.approx(2 / np.sqrt(bound), rel=1e-13)
        if np.isfinite(viscous):
            assert estimate.branch == "viscous"
            assert estimate.viscous == pytest.approx(viscous, rel=1e-13)
            assert estimate.bond == viscous_bond
        else:
            assert estimate.viscous == np.inf
            assert (estimate.particle, estimate.bond) == (top, bond)
            assert estimate.branch == ("rotational" if np.sum(vec[3:] ** 2) > 0.5
                                       else "translational")
        print(f"{make.__name__}, {law!r}: bound {estimate.w_max_bound ** 2 / bound - 1:.1e}, "
              f"viscous {estimate.viscous / viscous - 1 if np.isfinite(viscous) else 0:.1e}, "
              f"{estimate.branch}, particle {estimate.particle}, bond {estimate.bond}")


def test_the_default_refinement_is_cut_by_the_sweep_budget(monkeypatch):
    """Live bonds x sweeps stop at SWEEP_BONDS by default (here 4 sweeps:
    3 reweightings, where the random cluster's bound is still well above
    the fully refined one); an explicit ``iterations`` is followed."""
    from viscobond.engine import timestep

    p, b = random_cluster()
    scene = scene_of(p, b, Maxwell("exponential"))
    monkeypatch.setattr(timestep, "SWEEP_BONDS", 4 * int(b.intact.sum()))
    cut, full = dense_estimate(scene, iterations=3)[0], dense_estimate(scene)[0]
    assert cut > 1.01 * full
    assert critical_timestep(scene).w_max_bound ** 2 == pytest.approx(cut, rel=1e-13)
    assert critical_timestep(scene, iterations=40).w_max_bound ** 2 == pytest.approx(
        full, rel=1e-13)


def test_certified_top_eigenvalue_against_lapack():
    """systems.kernels.timestep.top_eigenvalue on 6 x 6 positive
    semi-definite matrices with a separated top, a cluster of three within
    1e-3 and an exactly double top, warm-started from nothing or from an
    eigenvector of a lower eigenvalue (a mode crossing): never more than
    its certified 1e-13 (CERTIFY) from LAPACK's eigvalsh, every path taken."""
    from viscobond.systems.kernels import timestep as kernels

    rng = np.random.default_rng(0)
    L, work = np.empty((6, 6)), np.empty((12, 6))
    worst, paths = 0.0, set()
    for trial in range(600):
        Q = np.linalg.qr(rng.normal(size=(6, 6)))[0]
        ev = np.sort(rng.uniform(0, 1, 6))
        if trial % 3 == 1:
            ev[-3:] = ev[-1] * np.array([1 - 1e-3, 1 - 1e-4, 1])
        elif trial % 3 == 2:
            ev[-2] = ev[-1]
        M = (Q * ev) @ Q.T
        M = 0.5 * (M + M.T)
        v = Q[:, rng.integers(0, 5)].copy() if trial % 2 else np.zeros(6)
        lam, how = kernels.top_eigenvalue(M, v, L, work)
        ref = np.linalg.eigvalsh(M)[-1]
        worst = max(worst, abs(lam / ref - 1))
        paths.add(int(how))
    assert worst <= kernels.CERTIFY, worst
    assert {0, 2, 3} <= paths, paths


def test_streamed_bound_on_a_near_symmetric_lattice():
    """A lattice moved by 1e-9 m: the top eigenvalues of M_p come in
    clusters some 1e-6 wide (the warm starts' hard case); the bound as the
    dense one's to 1e-13."""
    p, b = lattice(4)
    p.position = p.position + np.random.default_rng(2).normal(0, 1e-9, p.position.shape)
    scene = scene_of(p, b, Maxwell("exponential"))
    bound = dense_estimate(scene)[0]
    assert critical_timestep(scene).w_max_bound ** 2 == pytest.approx(bound, rel=1e-13)


def test_a_periodic_lattice_is_estimated_with_its_bonds_images():
    """A bond across the boundary of a periodic cell enters the estimate
    with its image's branch vector x_j + H k - x_i: the lattice with five
    of its spheres moved by a cell length (its bonds' images made again) has
    the same bonds, and the same estimate and refusal bound to round-off;
    without the images the bonds of the moved spheres would be about a cell
    length long."""
    import viscobond as vb
    from viscobond.engine.timestep import unstable_step
    from viscobond.studies.packings import periodic_cubic

    def estimate(move):
        x, r, cell = periodic_cubic(1e-3, 2e-3, (4, 3, 3))
        length = cell.matrix[0, 0, 0]
        x[:5, 0] += length if move else 0.0
        p = vb.Particles()
        p.add(position=x, radius=r, density=2500.0)
        b = vb.Bonds.from_gap(p, 1e-7, cell=cell, radius_ratio=0.5, young=1e8, poisson=0.3)
        scene = vb.Scene(p, b, cell=cell)
        scene.pipeline = vb.default_pipeline(scene, law=Maxwell("exponential"))
        crossing = {(int(i), int(j)) for i, j, k in zip(b.i, b.j, b.image) if k.any()}
        return crossing, float(critical_timestep(scene)), unstable_step(scene)[0]

    (crossing, dt, bound), (crossing_moved, dt_moved, bound_moved) = estimate(False), estimate(True)
    assert crossing and crossing_moved and crossing != crossing_moved
    assert dt == pytest.approx(dt_moved, rel=1e-12)
    assert bound == pytest.approx(bound_moved, rel=1e-12)
    assert dt <= bound
