"""The verifier's search: breadth-first over (program state, held inputs, last fresh camera letter),
one input group changing per scan or time jumping, states hashed and deduplicated, every
transition checked against the invariants, up to a depth and a state budget.

Pure: the expansion of a level goes through a ``map`` function the caller gives (the command line
passes a process pool's; the default is the built-in serial one).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from plc_runtime.config.cell import CellConfig
from plc_runtime.image import OutputImage
from plc_runtime.logic.program import CellProgram
from plc_runtime.logic.verify.alphabet import Alphabet
from plc_runtime.logic.verify.invariants import INVARIANTS, Invariants, Violation
from plc_runtime.logic.verify.snapshot import Key, Snapshotter

ProgramFactory = Callable[[CellConfig], CellProgram]
Letter = tuple[int, ...]
Step = tuple[Letter, int]  # (the scan's letter, index of its dt in Alphabet.steps_s)
State = tuple[Key, Letter, int]  # (program snapshot, held letter, index of the last fresh camera value)
RECOVERY_SCANS = 8  # healthy scans after the Reset in which no_deadlock wants full speed back


class Explorer:
    """One program instance, stepped from any snapshot: what a worker process holds."""

    def __init__(
        self, cfg: CellConfig, factory: ProgramFactory | None = None, vary: frozenset[str] | None = None
    ):
        if cfg.camera.enabled and cfg.camera.measured_human_speed and cfg.cell.mode != "traditional":
            raise ValueError(
                "camera.measured_human_speed: true: the measured approach speed is a continuous state "
                "between frames that the verifier does not abstract; verify with false"
            )
        self.cfg = cfg
        self.program = (factory or CellProgram)(cfg)  # looked up at the call: a test may replace it
        self.snap = Snapshotter(self.program)
        self.alphabet = Alphabet(cfg, self.program.instances, vary)
        self.invariants = Invariants(cfg, self.alphabet)
        self._camera_group = self.alphabet.index["camera"]
        self._camera_values = self.alphabet.groups[self._camera_group].values
        self._recovers: set[State] = set()  # states whose recovery reached full speed
        self._fresh = frozenset(i for i, v in enumerate(self._camera_values) if v not in ("stale", "invalid"))

    def initial(self) -> tuple[State, list[Violation], OutputImage]:
        """The power-up scan with healthy inputs."""
        letter = self.alphabet.healthy()
        out = self.program.scan(self.alphabet.image(letter, self.alphabet.period_s, self.snap.last_pulses()))
        self.snap.check_unchanged_layout()
        found = self.invariants.check(letter, letter, "nobody", (), out)
        return (self.snap.take(), letter, 0), found, out

    def step(self, state: State, step: Step, scan: int = 0) -> tuple[State, OutputImage, list[Violation]]:
        key, before, fresh = state
        letter, dt_index = step
        self.snap.restore(key)
        last_faults = self.program._active
        if scan:
            image = self.alphabet.image(
                letter, self.alphabet.steps_s[dt_index], self.snap.last_pulses(), scan
            )
        else:
            image = self.alphabet.cached_image(letter, dt_index, self.snap.last_pulses())
        out = self.program.scan(image)
        found = self.invariants.check(before, letter, self._camera_values[fresh], last_faults, out)
        camera = letter[self._camera_group]
        child = (self.snap.take(), letter, camera if camera in self._fresh else fresh)
        return child, out, found

    def steps(self, letter: Letter) -> list[Step]:
        """Every successor step: one group changed (one scan), or all held with each time step."""
        out: list[Step] = [(changed, 0) for changed in self.alphabet.changes(letter)]
        out += [(letter, i) for i in range(len(self.alphabet.steps_s))]
        return out

    def recovery(self, state: State) -> list[Step]:
        """Healthy inputs (the robot stays as connected as it was, at standstill while stopped),
        time past every preset, one Reset press, then healthy scans."""
        a = self.alphabet
        _, held, _ = state
        healthy = list(a.healthy())
        for name in ("robot_tcp", "robot_target"):
            healthy[a.index[name]] = held[a.index[name]]
        link = a.groups[a.index["robot_link"]].values
        if a.value(held, "robot_link") != "disconnected" and "heartbeat_changing" in link:
            healthy[a.index["robot_link"]] = link.index("heartbeat_changing")
        calm = tuple(healthy)
        demand = list(calm)  # every channel pair inactive once: what clears an SF_Equivalent
        for s in range(a.scanner_count):
            demand[s] = a.groups[s].values.index("protective") if "protective" in a.groups[s].values else 0
        estop_values = a.groups[a.index["estop"]].values
        if "both_open" in estop_values:
            demand[a.index["estop"]] = estop_values.index("both_open")
        pressed = list(calm)
        reset_values = a.groups[a.index["reset"]].values
        pressed[a.index["reset"]] = reset_values.index("high") if "high" in reset_values else 0
        longest = len(a.steps_s) - 1
        return [
            (tuple(demand), 0),
            (tuple(demand), longest),
            (calm, 0),
            (calm, longest),
            (calm, longest),
            (tuple(pressed), 0),
        ] + [(calm, 0)] * RECOVERY_SCANS

    def deadlocked(self, state: State) -> bool:
        """no_deadlock for one state: the recovery sequence reaches full speed (after its Reset), or
        reaches a state already known to recover."""
        a = self.alphabet
        full = self.cfg.speeds.normal_fraction
        standstill = a.index["standstill"]
        can_stand = "high" in a.groups[standstill].values
        current = state
        stopped = self.program._last_stop
        path = [state]
        for number, (letter, dt_index) in enumerate(self.recovery(state)):
            if can_stand:
                letter = (*letter[:standstill], 1 if stopped else 0, *letter[standstill + 1 :])
            current, out, _ = self.step(current, (letter, dt_index))
            stopped = out.stop
            if current in self._recovers or (number >= 6 and out.safe_fraction >= full):
                self._recovers.update(path)
                return False
            path.append(current)
        return True

    def expand(
        self, state: State, successors: bool
    ) -> tuple[list[tuple[Step, State]], list[tuple[str, str, Step | None]]]:
        """(children, violations) of one state: every successor step checked, and no_deadlock."""
        problems: list[tuple[str, str, Step | None]] = []
        self.snap.restore(state[0])
        if self.deadlocked(state):
            problems.append(("no_deadlock", "healthy inputs and a Reset do not bring full speed back", None))
        children: list[tuple[Step, State]] = []
        if successors:
            for step in self.steps(state[1]):
                child, _, found = self.step(state, step)
                children.append((step, child))
                problems += [(v.invariant, v.detail, step) for v in found]
        return children, problems


@dataclass
class Counterexample:
    invariant: str
    detail: str
    steps: list[Step]  # from the power-up scan (not included) to the violating scan


@dataclass
class Result:
    verdicts: dict[str, str]
    states: int
    transitions: int
    depth: int
    fixpoint: bool
    budget_hit: bool
    counterexamples: list[Counterexample] = field(default_factory=list)
    block_states: dict[str, set[int]] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        return "FAIL" if self.counterexamples else "PASS"


Expansion = tuple[list[tuple[Step, State]], list[tuple[str, str, Step | None]]]
MapFunction = Callable[[Sequence[tuple[State, bool]]], Iterable[Expansion]]


def search(
    explorer: Explorer,
    depth: int,
    max_states: int = 2_000_000,
    expand_map: MapFunction | None = None,
    progress: Callable[[int, int, int, int], None] | None = None,
) -> Result:
    """Breadth-first to ``depth`` scans after power-up; stops at the first level with a violation
    (each invariant's counterexample is then a shortest one), at a fixpoint, or at ``max_states``
    (the states found up to the budget are still checked, no_deadlock included)."""
    mapper: MapFunction = expand_map or (lambda items: [explorer.expand(s, more) for s, more in items])
    root, found, _ = explorer.initial()
    parents: dict[State, tuple[State, Step] | None] = {root: None}
    counterexamples: dict[str, Counterexample] = {}
    for v in found:
        counterexamples.setdefault(v.invariant, Counterexample(v.invariant, v.detail, []))
    frontier = [root]
    transitions = 0
    level = 0
    fixpoint = False
    budget_hit = False
    while frontier and not counterexamples:
        more = level < depth and not budget_hit
        next_frontier: list[State] = []
        for state, (children, problems) in zip(frontier, mapper([(s, more) for s in frontier]), strict=True):
            transitions += len(children)
            for invariant, detail, step in problems:
                if invariant not in counterexamples:
                    path = _path(parents, state) + ([step] if step is not None else [])
                    counterexamples[invariant] = Counterexample(invariant, detail, path)
            for step, child in children:
                if child not in parents:
                    if len(parents) >= max_states:
                        budget_hit = True  # the budget: no new state from here on
                        break
                    parents[child] = (state, step)
                    next_frontier.append(child)
        if not more:
            break
        level += 1
        if progress is not None:
            progress(level, depth, len(parents), transitions)
        if not next_frontier:
            fixpoint = not budget_hit
            level -= 1  # the last level added nothing: the reachable set is complete at the one before
            break
        frontier = next_frontier
    blocks: dict[str, set[int]] = {}
    names = [name for name, _ in explorer.program._safety_blocks]
    safety_index = [i for i, (name, block) in enumerate(explorer.program.instances.items()) if name in names]
    for state in parents:
        parts = state[0][0]
        for name, i in zip(names, safety_index, strict=True):
            blocks.setdefault(name, set()).add(parts[i][0])
    verdicts = {name: ("FAIL" if name in counterexamples else "PASS") for name in INVARIANTS}
    return Result(
        verdicts,
        len(parents),
        transitions,
        level,
        fixpoint,
        budget_hit,
        sorted(counterexamples.values(), key=lambda c: (len(c.steps), INVARIANTS.index(c.invariant))),
        blocks,
    )


def _path(parents: dict[State, tuple[State, Step] | None], state: State) -> list[Step]:
    steps: list[Step] = []
    link = parents[state]
    while link is not None:
        state, step = link
        steps.append(step)
        link = parents[state]
    return steps[::-1]


def replay(explorer: Explorer, steps: Sequence[Step]) -> list[tuple[Step, OutputImage, list[Violation]]]:
    """The counterexample run again from power-up: each step with its outputs and violations."""
    state, _, first = explorer.initial()
    rows: list[tuple[Step, OutputImage, list[Violation]]] = []
    for scan, step in enumerate(steps, start=1):
        state, out, found = explorer.step(state, step, scan)
        rows.append((step, out, found))
    del first
    return rows
