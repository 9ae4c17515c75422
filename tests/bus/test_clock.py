"""The virtual clock: event order, priorities, cancelling, nested runs, processes; real-time mode."""

import threading

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bus.clock import MS, S, US, RealtimeSimulator, Simulator, StopRealtime, ns, seconds


def test_units():
    assert seconds(1_500_000_000) == 1.5
    assert ns(1.5) == 1_500_000_000
    assert ns(1e-9) == 1
    assert US == 1_000 and MS == 1_000_000 and S == 1_000_000_000


def test_events_run_in_time_order_and_now_follows():
    sim = Simulator()
    seen = []
    for t in (30, 10, 20):
        sim.call_at(t, lambda t=t: seen.append((t, sim.now)))
    sim.run()
    assert seen == [(10, 10), (20, 20), (30, 30)]
    assert sim.now == 30


@given(st.lists(st.tuples(st.integers(0, 50), st.integers(-3, 3)), max_size=40))
def test_order_is_time_then_priority_then_scheduling(specs):
    sim = Simulator()
    seen = []
    for i, (t, prio) in enumerate(specs):
        sim.call_at(t, seen.append, i, priority=prio)
    sim.run()
    expected = sorted(range(len(specs)), key=lambda i: (specs[i][0], specs[i][1], i))
    assert seen == expected


def test_call_later_is_relative_and_past_is_refused():
    sim = Simulator()
    sim.run(until=100)
    ev = sim.call_later(5, lambda: None)
    assert ev.time == 105
    with pytest.raises(ValueError):
        sim.call_at(99, lambda: None)
    with pytest.raises(ValueError):
        sim.run(until=50)


def test_cancelled_events_do_not_run_and_peek_skips_them():
    sim = Simulator()
    seen = []
    a = sim.call_at(10, seen.append, "a")
    sim.call_at(20, seen.append, "b")
    a.cancel()
    assert sim.peek() == 20
    sim.run()
    assert seen == ["b"]
    assert sim.peek() is None


def test_run_until_sets_now_even_without_an_event_there():
    sim = Simulator()
    seen = []
    sim.call_at(10, seen.append, 10)
    sim.call_at(200, seen.append, 200)
    assert sim.run(until=100) is False
    assert seen == [10] and sim.now == 100
    sim.run(until=200)                      # an event exactly at `until` runs
    assert seen == [10, 200] and sim.now == 200


def test_stop_predicate_ends_the_run_between_events():
    sim = Simulator()
    seen = []
    for t in range(1, 6):
        sim.call_at(t, seen.append, t)
    assert sim.run(stop=lambda: len(seen) >= 3) is True
    assert seen == [1, 2, 3] and sim.now == 3
    sim.run()
    assert seen == [1, 2, 3, 4, 5]


def test_stop_every_asks_the_predicate_before_the_first_and_every_nth_event():
    sim = Simulator()
    seen, asked = [], []
    for t in range(1, 11):
        sim.call_at(t, seen.append, t)

    def stop():
        asked.append(len(seen))
        return len(seen) >= 5

    assert sim.run(stop=stop, stop_every=4) is True
    assert asked == [0, 4, 8] and seen == list(range(1, 9))   # true since 5, seen at the 8th


def test_a_request_ends_only_the_run_that_waits_for_it():
    sim = Simulator()
    seen = []

    def nested():
        # a run inside an event (the Uno catching up) neither sees nor clears the request
        sim.request_stop()
        assert sim.run(until=sim.now + 5) is False
        seen.append("nested")

    sim.call_at(10, nested)
    sim.call_at(20, seen.append, 20)
    assert sim.run(until=100, until_request=True) is True
    assert seen == ["nested"] and sim.now == 15        # where the nested run left the clock
    assert sim.run(until=100, until_request=True) is False    # the request was cleared
    assert seen == ["nested", 20] and sim.now == 100
    sim.request_stop()                                         # one made before a run ends it at once
    sim.call_at(150, seen.append, 150)
    assert sim.run(until=200) is False and seen[-1] == 150     # ... but only a run that asks for it
    assert sim.run(until=300, until_request=True) is True and sim.now == 200


def test_exceptions_propagate_out_of_run():
    sim = Simulator()

    def boom():
        raise RuntimeError("sketch crashed")

    sim.call_at(5, boom)
    with pytest.raises(RuntimeError, match="sketch crashed"):
        sim.run()


def test_nested_run_brings_the_world_up_to_a_later_instant():
    """A callback may run the scheduler forward (the Uno does in `sync()`)."""
    sim = Simulator()
    seen = []

    def blocking_cpu():
        seen.append(("cpu starts", sim.now))
        sim.run(until=sim.now + 50)          # e.g. a TWI transaction of 50 ns
        seen.append(("cpu resumes", sim.now))

    sim.call_at(10, blocking_cpu)
    sim.call_at(30, lambda: seen.append(("peripheral", sim.now)))
    sim.call_at(100, lambda: seen.append(("later", sim.now)))
    sim.run()
    assert seen == [("cpu starts", 10), ("peripheral", 30), ("cpu resumes", 60), ("later", 100)]


def test_processes_sleep_the_nanoseconds_they_yield():
    sim = Simulator()
    seen = []

    def blink():
        for _ in range(3):
            seen.append(sim.now)
            yield 250
        seen.append(("done", sim.now))

    proc = sim.process(blink())
    sim.run()
    assert seen == [0, 250, 500, ("done", 750)]
    assert proc.finished


def test_cancelled_process_stops_and_negative_sleep_is_an_error():
    sim = Simulator()
    seen = []

    def ticker():
        while True:
            seen.append(sim.now)
            yield 10

    proc = sim.process(ticker())
    sim.run(until=25)
    proc.cancel()
    sim.run(until=100)
    assert seen == [0, 10, 20] and proc.finished

    def bad():
        yield -1

    sim.process(bad())
    with pytest.raises(ValueError, match="negative"):
        sim.run()


# --- real time --------------------------------------------------------------------------------
def _run_in_thread(sim, until):
    result = {}

    def target():
        try:
            result["stopped"] = sim.run(until=until)
        except StopRealtime:
            result["stopped"] = "StopRealtime"
        except BaseException as e:  # pragma: no cover - reported by the test
            result["error"] = e

    th = threading.Thread(target=target, daemon=True)
    th.start()
    return th, result


def test_post_wakes_an_idle_loop_and_runs_at_the_current_virtual_time():
    sim = RealtimeSimulator(speed=1.0)
    seen = []
    th, result = _run_in_thread(sim, until=60 * S)     # nothing pending: it waits for `until`

    def from_host():
        seen.append(sim.now)
        sim.call_later(1 * MS, lambda: (seen.append(sim.now), sim.stop_soon()))

    sim.post(from_host)
    th.join(timeout=30)
    assert not th.is_alive()
    assert result == {"stopped": "StopRealtime"}
    assert len(seen) == 2
    assert seen[0] < 60 * S                  # ran long before the deadline it was waiting for
    assert seen[1] == seen[0] + 1 * MS       # work it scheduled ran at its virtual time


def test_many_posts_to_an_idle_loop_do_not_grow_the_stack():
    """Regression: each wake-up with nothing scheduled used to re-enter run() recursively."""
    sim = RealtimeSimulator(speed=1.0)
    done = threading.Event()
    count = [0]
    th, result = _run_in_thread(sim, until=3600 * S)

    def tick(i):
        count[0] += 1
        if i == 2999:
            sim.stop_soon()

    for i in range(3000):
        sim.post(tick, i)
        if i % 3 == 0:
            # give the loop a chance to wake for (nearly) every batch
            done.wait(0.0002)
    th.join(timeout=60)
    assert result == {"stopped": "StopRealtime"}, result
    assert count[0] == 3000


def test_run_until_returns_at_the_deadline_in_real_time():
    sim = RealtimeSimulator(speed=100.0)
    seen = []
    sim.call_at(1 * MS, seen.append, "a")
    assert sim.run(until=20 * MS) is False
    assert seen == ["a"] and sim.now == 20 * MS


def test_stop_soon_from_another_thread_raises_stop_realtime():
    sim = RealtimeSimulator(speed=1.0)
    th, result = _run_in_thread(sim, until=3600 * S)
    sim.stop_soon()
    th.join(timeout=30)
    assert result == {"stopped": "StopRealtime"}
    assert sim.stopping


def test_lateness_is_recorded_when_an_event_overruns():
    sim = RealtimeSimulator(speed=1.0)
    gate = threading.Event()

    def slow():
        gate.wait(0.03)                     # a callback that takes 30 ms of wall time
    sim.call_at(0, slow)
    sim.call_at(1 * MS, lambda: None)       # due 1 ms after start: runs >= 29 ms late
    sim.run(until=2 * MS)
    summary = sim.lateness.summary()
    assert summary["late_events"] >= 1
    assert summary["max_late_ms"] >= 20
    assert summary["events"] >= 2


def test_speed_must_be_positive():
    with pytest.raises(ValueError):
        RealtimeSimulator(speed=0)
