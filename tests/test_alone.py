"""The lock that lets a test marked `alone` run with nothing beside it on xdist workers (tests/alone.py): two
Rooms over one folder stand for two workers (flock(2) locks belong to the open file, so two Rooms in one process
exclude each other as two processes would)."""
import threading
import time

from tests.alone import Room


def entered(room: Room, alone: bool) -> threading.Event:
    done = threading.Event()

    def go():
        room.enter(alone)
        done.set()
    threading.Thread(target=go, daemon=True).start()
    return done


def test_ordinary_tests_share_the_room(tmp_path):
    a, b = Room(tmp_path), Room(tmp_path)
    a.enter(alone=False)
    assert entered(b, alone=False).wait(5)
    a.leave(), b.leave()


def test_an_alone_test_waits_for_the_one_running_and_keeps_the_next_out(tmp_path):
    a, b = Room(tmp_path), Room(tmp_path)
    a.enter(alone=False)
    alone = entered(b, alone=True)
    assert not alone.wait(0.3)  # an ordinary test is running: the alone one waits
    a.leave()
    assert alone.wait(5)  # and enters once it ends
    nxt = entered(a, alone=False)
    assert not nxt.wait(0.3)  # the next ordinary test waits for the alone one
    b.leave()
    assert nxt.wait(5)
    a.leave()


def test_a_waiting_alone_test_stops_new_tests_entering(tmp_path):
    # The turnstile: without it, ordinary tests of two workers could take turns holding the shared lock and the
    # alone test would wait for ever.
    a, b, c = Room(tmp_path), Room(tmp_path), Room(tmp_path)
    a.enter(alone=False)
    alone = entered(b, alone=True)
    time.sleep(0.2)
    late = entered(c, alone=False)
    assert not late.wait(0.3)  # arrived after the alone test: it does not slip in beside the running one
    a.leave()
    assert alone.wait(5) and not late.is_set()
    b.leave()
    assert late.wait(5)
    c.leave()
