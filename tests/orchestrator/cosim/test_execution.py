"""The execution's public steps (initialisation, the exchange layout), its one end of a run,
and the manipulators, with fake slaves."""

from __future__ import annotations

import pytest

from quadsim.orchestrator.cosim.algorithms import Algorithm, GaussSeidel, Jacobi
from quadsim.orchestrator.cosim.execution import Execution
from quadsim.orchestrator.cosim.manipulators import ScheduledActions
from quadsim.orchestrator.cosim.master import Master
from quadsim.orchestrator.cosim.observers import ProgressReporter
from quadsim.orchestrator.cosim.protocol import SlaveBase
from quadsim.orchestrator.base.errors import ResultsWriteError, SimulationError


class Counter(SlaveBase):
    """y = the number of steps made plus ``u`` (feedthrough); logs its lifecycle calls."""

    output_names = ("y",)

    def __init__(self, name: str, log: list) -> None:
        self.instance_name = name
        self.log = log
        self.n = 0
        self.u = 0.0
        self.gain = 1.0

    def setup_experiment(self, t0: float) -> None:
        self.log.append((self.instance_name, "setup"))

    def enter_initialization_mode(self) -> None:
        self.log.append((self.instance_name, "enter"))

    def set_values(self, values) -> None:
        self.log.append((self.instance_name, "values"))
        self.gain = values.get("gain", self.gain)

    def exit_initialization_mode(self) -> None:
        self.log.append((self.instance_name, "exit"))

    def set_inputs(self, names, values) -> None:
        self.u = values[0]

    def get_outputs(self, names):
        return [self.gain * self.n + self.u for _ in names]

    def do_step(self, t: float, h: float) -> None:
        self.n += 1

    def terminate(self) -> None:
        self.log.append((self.instance_name, "terminate"))

    def free(self) -> None:
        self.log.append((self.instance_name, "free"))


def _master(log: list, **kw) -> Master:
    a, b = Counter("a", log), Counter("b", log)
    return Master([a, b], [("a", "y", "b", "u")], 0.5, algorithm="jacobi",
                  start_values={"a.gain": 2.0, "b.gain": 1.0}, **kw)


def test_initialize_sets_up_every_slave_then_lets_every_slave_leave_initialisation() -> None:
    log: list = []
    execution = _master(log).execution(2.0)
    execution.initialize()
    assert log == [("a", "setup"), ("a", "enter"), ("a", "values"),
                   ("b", "setup"), ("b", "enter"), ("b", "values"), ("a", "exit"), ("b", "exit")]
    layout = execution.layout()
    assert layout is execution.layout()  # made once
    assert layout.record_names == ("a.y", "b.y")
    assert layout.record_index.tolist() == [0, 1] and len(layout.buffer) == 2
    assert [p.name for p in layout.order] == ["a", "b"] and layout.order_index == [0, 1]
    assert layout.all_real and execution.n_steps == 4


def test_the_python_algorithms_make_one_step_a_call() -> None:
    log: list = []
    execution = _master(log).execution(1.0)
    execution.initialize()
    for cls in (Jacobi, GaussSeidel):
        algorithm: Algorithm = cls(execution.layout())
        algorithm.initialize(0.0, 0.5, 2, 1, lambda rows: None)
        assert algorithm.step(0, 2) == 1 and algorithm.time == 0.0
        assert algorithm.step(1, 2) == 2 and algorithm.time == 0.5  # steps done


def test_every_observer_is_told_once_when_a_results_file_fails_at_the_end() -> None:
    """The second observer's finish fails on a completed run: the run fails (named on no
    component), the first observer heard finish(None), the third finish(error): each once."""
    heard: dict[str, list] = {"first": [], "second": [], "third": []}

    class Watch:
        def __init__(self, name: str, fail: bool = False) -> None:
            self.name, self.fail = name, fail

        def start(self, info) -> None:
            pass

        def sample(self, t, row, strings) -> None:
            pass

        def stopped(self, t: float) -> None:
            heard[self.name].append(("stopped", t))

        def finish(self, error) -> None:
            heard[self.name].append(("finish", type(error).__name__ if error else None))
            if self.fail:
                raise ResultsWriteError(28, "results file x.csv: cannot write: disk full")

    log: list = []
    with pytest.raises(SimulationError) as info:
        _master(log).run(2.0, observers=[Watch("first"), Watch("second", True),
                                         Watch("third")])
    assert info.value.component is None and "disk full" in str(info.value)
    assert heard["first"] == [("finish", None)]
    assert heard["second"] == [("finish", None)]
    assert heard["third"] == [("stopped", 1.5), ("finish", "ResultsWriteError")]
    assert log[-4:] == [("a", "terminate"), ("a", "free"), ("b", "terminate"), ("b", "free")]


def test_actions_are_one_manipulator_applied_before_their_step() -> None:
    log: list = []
    master = _master(log, actions=[(1.0, "a", "gain", 10.0), (0.2, "b", "gain", 0.0)])
    execution = master.execution(2.0)
    (actions,) = execution.manipulators
    assert isinstance(actions, ScheduledActions)
    res = execution.run()
    # a.y = gain*n: n = 0, 1, 2, 3, 4 with gain 2 then 10 from t = 1 (step 2)
    assert list(res["a.y"]) == [0.0, 2.0, 4.0, 30.0, 40.0]
    # b.y = gain*n + u, gain 0 from t = 0.5 (step 1): Jacobi, u = a.y of the step before
    assert list(res["b.y"]) == [0.0, 1.0, 2.0, 4.0, 30.0]


def test_the_progress_is_a_step_observer() -> None:
    seen: list[float] = []
    # a clock that never moves: the calls are the start, each hundredth's step and the end
    reporter = ProgressReporter(seen.append, clock=lambda: 0.0)
    log: list = []
    Master([Counter("a", log)], [], 0.001, algorithm="jacobi").run(
        0.25, observers=[reporter])
    # 250 steps: 0.0 at the start, step 1 (the first speed probe), then the steps
    # ceil(j*250/100) for j = 1..99 (3, 5, 8, 10, ...: each once), then 1.0 at the end
    steps = sorted({1, *(-(-j * 250 // 100) for j in range(1, 100))})
    assert seen == [0.0, *(k / 250 for k in steps), 1.0]


def test_an_execution_can_be_built_without_the_master() -> None:
    log: list = []
    a = Counter("a", log)
    execution = Execution([a], [], 0.5, t0=0.0, n_steps=3, order=["a"], decimation={"a": 1},
                          start_values={}, record=["a.y"], record_every=1,
                          algorithm=GaussSeidel)
    assert list(execution.run()["a.y"]) == [0.0, 1.0, 2.0, 3.0]
    assert log == [("a", "setup"), ("a", "enter"), ("a", "exit"), ("a", "terminate"),
                   ("a", "free")]
