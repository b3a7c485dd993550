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


def test_states_are_per_instance(fmus, make_slave, log):
    plant = fmus["HddPlant"]
    a = make_slave(plant, log, name="a")
    b = make_slave(plant, log, name="b")
    plant.initialize(a, x0=0.5)
    plant.initialize(b)
    state = a.getFMUstate()
    b_state = b.getFMUstate()
    b.setFMUstate(b_state)
    assert plant.get(a, "x") == [0.5]
    assert plant.get(b, "x") == [0.0]
    a.freeFMUstate(state)
    b.freeFMUstate(b_state)
