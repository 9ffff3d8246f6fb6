"""BondStep: BondKinematics, BondForce(law) and BondBreakage fused into one pass."""

from __future__ import annotations

import numba
import numpy as np

from viscobond.engine.system import System
from viscobond.systems.bond_laws.base import coefficient_count
from viscobond.systems.kernels.bond_kinematics import NO_CELL, bond_lengths
from viscobond.systems.kernels.bond_step import CHUNK, STRIDE, colour_blocks, law_pass, morton_codes

#: bonds per block of the parallel pass
BLOCK = 256
#: fewer bonds than this run serially in one block (no thread start-up)
PARALLEL_MIN = 1024
#: fewer blocks per colour than this on average run serially in one block:
#: the colours' barriers cost more than the second thread gains
BLOCKS_PER_COLOUR = 3
#: the table's own bond order is kept when its blocks need at most this many colours
LOCAL_COLOURS = 12
#: workers (each with its chunk scratch) per thread of the parallel pass: numba's
#: scheduler spreads a prange of a few times the threads evenly, not one of 2
WORKERS_PER_THREAD = 2


class BondStep(System):
    """The plan's fusion of ``BondKinematics()``, ``BondForce(law)`` (any law
    with a per-bond kernel, :class:`systems.bond_laws.BondKernel`: every
    built-in law, and a user's that declares one) and, when it follows,
    ``BondBreakage()``: users never build it, the plan
    puts it in their place when nothing else running reads the kinematics'
    work columns (length, frame_rotation, increment_*), which it then never
    writes. Same formulas through the same per-bond kernel functions, one
    pass over the bonds instead of four, no work columns in memory traffic.
    After a run ``bonds.length`` is refreshed from the positions;
    ``frame_rotation`` and the increments keep whatever they held (record
    or read one of them in the pipeline and the plan does not fuse).

    Parallel and deterministic: the bonds are cut into blocks of
    :data:`BLOCK` consecutive bonds, coloured so that no two blocks of a
    colour share a particle; colours run one after the other, the blocks of a
    colour in parallel, so every particle receives its loads in the same order
    whatever the number of threads (results identical with 1 and 2 threads).
    Blocks follow the table's bond order when it is local (at most
    :data:`LOCAL_COLOURS` colours: bonds built from a packing by
    ``Bonds.from_gap``); otherwise the bonds are visited in Z-order (Morton)
    of their midpoints, so that a block touches neighbouring particles. The
    table itself, and every record, stay in the user's order. Scenes of fewer
    than :data:`PARALLEL_MIN` bonds, and those whose colouring leaves fewer
    than :data:`BLOCKS_PER_COLOUR` blocks per colour (a compact agglomerate
    of a few thousand bonds), run serially as one block, in table order.

    Vectorised (systems.kernels.bond_step.law_pass: the pass generated for
    the law's kernel): each block is cut into chunks of CHUNK (128) intact
    bonds whose inputs are gathered into per-thread scratch rows; three loops
    without branches or calls then update the whole chunk, each of which
    LLVM compiles to SIMD instructions (exact IEEE operations, no fast-math:
    the same bits as the scalar formulas): the kinematics, the law's apply,
    the breakage check and the loads. The first and the last are
    law-independent (chunk_kinematics, chunk_loads: compiled once for every
    law), so a new law compiles only its own loop and the pass around it.
    The state and the loads are then written back bond by bond in the
    visiting order. Bonds turning by more than 0.02 rad in one step (where
    the series for tan(a / 2) / (a / 2) stops being exact to round-off) or
    by a half turn get their kinematics again from the general formulas
    (tan, and the half-turn branch) before the law's loop. The scratch of a
    chunk is one flat array addressed at compile-time offsets, and the
    gather indexes the flattened columns with unsigned indices: no run-time
    overlap or negative-index checks in the loops.

    The law's per-bond coefficients (for Maxwell the relaxation factors and
    stiffnesses over dt: the kernel's ``coefficients``, the same arithmetic
    as the unfused law) are computed once per run() call and again whenever
    the step size changes, or every step if another running system writes
    one of the bond columns they come from (the kernel's ``material``).
    """

    requires = ("particles", "bonds")
    accumulates = ("particles.force", "particles.torque")

    def __init__(self, kinematics, force, breakage=None):
        super().__init__()
        self.members = tuple(s for s in (kinematics, force, breakage) if s is not None)
        self.law = force.law
        self.breakage = breakage
        dropped = set(kinematics.writes) - {"bonds.normal"}
        self.reads = tuple(r for r in dict.fromkeys(
            (*kinematics.reads, *force.reads, *(breakage.reads if breakage else ())))
            if r not in dropped)
        self.writes = ("bonds.normal", *force.writes, *(breakage.writes if breakage else ()))
        self._blocks = None
        self._coefficients = None

    @staticmethod
    def fusable(kinematics, force) -> bool:
        """Whether the pair BondKinematics, BondForce(law) has a fused pass:
        whether the law has a per-bond kernel."""
        return force.law.kernel is not None

    def fuse(self, following):
        from viscobond.systems.bond_breakage import BondBreakage

        if self.breakage is None and isinstance(following, BondBreakage):
            return BondStep(*self.members, following)
        return None

    def start(self, scene, plan):
        p, b = scene.tables["particles"], scene.tables["bonds"]
        n = len(b)
        visit = np.arange(n)
        one_block = n < PARALLEL_MIN
        if not one_block:
            block = BLOCK
            colour, count = colour_blocks(b.i, b.j, len(p), block)
            if not 0 < count <= LOCAL_COLOURS:  # the table's order is not local: visit
                mid = 0.5 * (p.position[b.i] + p.position[b.j])  # bonds in Z-order
                codes = morton_codes(mid, mid.min(axis=0), float(np.median(b.distance_init)))
                visit = np.argsort(codes, kind="stable")
                colour, count = colour_blocks(b.i[visit], b.j[visit], len(p), block)
            while count < 0:  # too many colours for these blocks: smaller ones
                block = max(1, block // 4)
                colour, count = colour_blocks(b.i[visit], b.j[visit], len(p), block)
            one_block = len(colour) < BLOCKS_PER_COLOUR * count  # too little to share
        if one_block:  # in table order (the colour of colour_blocks for one block)
            visit, block = np.arange(n), max(n, 1)
            colour, count = np.zeros(min(n, 1), dtype=np.int64), min(n, 1)
        order = np.argsort(colour, kind="stable")
        start = np.searchsorted(colour[order], np.arange(count + 1))
        self._blocks = (visit, block, order, start, np.empty((len(colour), 2), dtype=np.int64),
                        np.zeros(n, dtype=np.bool_))
        others = [s for s in plan.active if s is not self] if plan is not None else []
        kernel = self.law.kernel
        material = {f"bonds.{c}" for c in kernel.material}
        varying = any(w in material for s in others for w in s.writes)
        count = coefficient_count(self.law)
        self._periodic = "cell" in scene.tables
        self._pass = law_pass(kernel, len(self.law.kernel_options()), count, self._periodic)
        uniform = not varying and all(_uniform(getattr(b, c)) for c in kernel.material)
        # the coefficients (one row for all when the material is uniform), the
        # span they were made for (NaN: none yet), whether another system
        # changes their columns
        self._coefficients = [np.empty((1 if uniform else n) * count),
                              0 if uniform else count, np.full(1, np.nan), varying]
        self._scratch = _scratch(_workers(self._threads(n)), self._pass.ROWS)

    def _threads(self, n_bonds):
        """Threads of the pass: numba's, unless the bonds make one block."""
        return numba.get_num_threads() if self._blocks[1] < n_bonds else 1

    @property
    def nbytes(self) -> int:
        """Bytes of the pass's scratch arrays that grow with the bonds (after start)."""
        arrays = [*self._blocks, self._coefficients[0]] if self._blocks else []
        return sum(a.nbytes for a in arrays if isinstance(a, np.ndarray))

    @property
    def fixed_nbytes(self) -> int:
        """Bytes of its per-thread chunk scratch, whatever the number of bonds."""
        return sum(a.nbytes for a in self._scratch) if self._blocks else 0

    def stop(self, scene):
        """Refresh ``bonds.length`` (a function of the positions) for whoever
        reads it after the run; the other work columns are not kept."""
        p, b = scene.tables["particles"], scene.tables["bonds"]
        cell = (scene.tables["cell"].matrix[0], b.image) if self._periodic else NO_CELL
        bond_lengths(p.position, p.radius, b.i, b.j, b.radius, b.intact, b.length, *cell)

    def step_kernel(self, view):
        p, b = view.particles, view.bonds
        visit, block, order, start, status, broke = self._blocks
        law = self.law
        breakage = self.breakage is not None
        coefficients, stride, at, varying = self._coefficients
        threads = self._threads(len(b.i))
        workers = _workers(threads)
        if len(self._scratch[1]) != workers:  # numba.set_num_threads changed since start
            self._scratch = _scratch(workers, self._pass.ROWS)
        kernel = self._pass.law_pass_parallel if threads > 1 else self._pass.law_pass
        flat = lambda a: a.reshape(-1)  # noqa: E731  (the kernel indexes (n, 3) columns flat)
        return kernel, (
            flat(p.position), flat(p.velocity), flat(p.angular_velocity), flat(p.force),
            flat(p.torque), b.i, b.j, b.radius, *(getattr(b, c) for c in law.kernel.material),
            *law.kernel_options(), coefficients, stride, at, varying,
            b.sigma_max if breakage else b.radius, b.tau_max if breakage else b.radius, b.intact,
            b.intact if breakage else broke, broke, b.broken_time if breakage else coefficients,
            flat(b.normal), *(flat(getattr(b, c.split(".")[1])) for c in law.state),
            *((flat(b.image), flat(view.cell.matrix[0]), flat(view.cell.velocity[0]))
              if self._periodic else ()),
            breakage, visit, block, order, start, status, *self._scratch)

    def kernel_failed(self, view, status):
        b = view.bonds
        raise view.non_finite("bonds", int(status), f"particles {b.i[status]}-{b.j[status]}, "
                              f"{self.law!r}")

    def __repr__(self):
        return " + ".join(repr(s) for s in self.members)


def _uniform(column):
    """Whether every bond has the same value (NaN never does)."""
    return len(column) == 0 or bool(np.all(column == column[0]))


def _workers(threads):
    """Workers (chunk scratch sets) of the pass on ``threads`` threads."""
    return WORKERS_PER_THREAD * threads if threads > 1 else 1


def _scratch(workers, rows):
    """The chunks' scratch of the fused kernel (``rows`` rows), one set per worker (thread)."""
    return np.zeros((workers, rows * STRIDE)), np.zeros((workers, CHUNK), dtype=np.int64)
