"""Instances are independent: stepped from two threads at once they give the sequential traces."""

import threading

import numpy as np

STEP = 1e-4
STEPS = 3000

# Two loops that differ in every instance-held value the other could disturb.
LOOPS = [
    ("HddAdaptiveController", {}),
    ("HddAdaptiveController", {"lambda": 5.0, "k": 4.0}),
    ("HddPidController", {"kp": 30.0}),
]


def build(fmus, make_slave, log, controller_id, values, name):
    plant = fmus["HddPlant"]
    controller = fmus[controller_id]
    plant_slave = make_slave(plant, log, name=f"plant_{name}")
    controller_slave = make_slave(controller, log, name=f"controller_{name}")
    plant.initialize(plant_slave)
    controller.initialize(controller_slave, **values)
    return plant, plant_slave, controller, controller_slave


def test_concurrent_loops_equal_sequential_ones(fmus, make_slave, master, log):
    sequential = []
    for i, (controller_id, values) in enumerate(LOOPS):
        parts = build(fmus, make_slave, log, controller_id, values, f"seq{i}")
        sequential.append(master(*parts, STEP, STEPS, 1))

    loops = [
        build(fmus, make_slave, log, controller_id, values, f"par{i}")
        for i, (controller_id, values) in enumerate(LOOPS)
    ]
    results = [None] * len(loops)
    failures = []
    barrier = threading.Barrier(len(loops))

    def work(i):
        try:
            barrier.wait()
            results[i] = master(*loops[i], STEP, STEPS, 1)
        except Exception as e:  # reported below, in the main thread
            failures.append((i, e))

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(loops))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=600)
    assert not any(t.is_alive() for t in threads), "a loop hung"
    assert failures == []
    for i, (expected, got) in enumerate(zip(sequential, results, strict=True)):
        for name, values in expected.items():
            assert np.array_equal(values, got[name]), f"loop {i}: {name} differs"
    # The loops really differ, so a mix-up between instances would have shown.
    assert not np.array_equal(sequential[0]["u"], sequential[1]["u"])
    assert log.problems() == [], log.dump()


def _step(plant, slave, u, t, steps):
    """Steps the plant `steps` times from `t` with `u` held, returning the x after each."""
    xs = []
    for _ in range(steps):
        plant.set(slave, u=u)
        slave.doStep(t, STEP)  # fmpy raises on a status worse than warning
        t += STEP
        xs.append(plant.get(slave, "x")[0])
    return t, xs


def test_states_are_per_instance(fmus, make_slave, log):
    """Restoring one instance's state rewinds it alone: its sibling keeps its own trajectory."""
    plant = fmus["HddPlant"]
    a = make_slave(plant, log, name="a")
    b = make_slave(plant, log, name="b")
    plant.initialize(a, x0=0.5)
    plant.initialize(b)
    a_start = a.getFMUstate()
    _, a_first = _step(plant, a, 3.0, 0.0, 200)
    t_b, b_first = _step(plant, b, -3.0, 0.0, 200)
    a.setFMUstate(a_start)
    assert plant.get(a, "x") == [0.5]
    # b was not touched by a's restore ...
    assert plant.get(b, "x") == [b_first[-1]]
    # ... and both continue: a replays its first run bit for bit, b goes on from where it was.
    _, a_again = _step(plant, a, 3.0, 0.0, 200)
    assert a_again == a_first
    _, b_more = _step(plant, b, -3.0, t_b, 50)
    assert b_more[0] != b_first[-1]
    assert a_first[-1] > 0.5 and b_first[-1] < 0.0, (a_first[-1], b_first[-1])
    a.freeFMUstate(a_start)
    assert log.problems() == [], log.dump()
