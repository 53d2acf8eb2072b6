"""The GIL is released during a solve: another Python thread keeps running while it solves."""

import threading

import acinonyx


def test_solve_in_a_thread_while_python_runs(demo):
    entered = threading.Event()
    state = {"iterations": 0, "done": False}

    def progress(i, n, cost):
        state["iterations"] = i
        entered.set()

    def work():
        try:
            state["rec"] = acinonyx.reconstruct(demo / "trial", progress=progress)
        finally:
            state["done"] = True

    t = threading.Thread(target=work)
    t.start()
    assert entered.wait(120), "the solve never reported an iteration"
    # Pure Python work in this thread. Were the GIL held by the solve, this thread could run only
    # once the solve returned; with the GIL released it runs while the worker is still solving.
    total = 0
    for k in range(200):
        total += sum(range(1000))
    running_while_python_ran = not state["done"]
    iterations_then = state["iterations"]
    t.join()
    assert total == 200 * sum(range(1000))
    assert running_while_python_ran, "the solve finished before this thread could run: GIL held?"
    assert iterations_then < state["rec"].summary["iterations"]


def test_two_solves_in_threads_equal_one(demo):
    one = acinonyx.reconstruct(demo / "trial", method="fte")
    out = [None, None]

    def work(k):
        out[k] = acinonyx.reconstruct(demo / "trial", method="fte")

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in out:
        assert r.positions.tobytes() == one.positions.tobytes()
