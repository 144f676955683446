"""``fsil serve`` stops on SIGINT/SIGTERM whatever its main thread is doing (simhost.serve.StopOnSignal).

The defect (seen in CI): a paced serve deaf to SIGTERM for ever. Its signal handler called
``Event.set()``, and a Python signal handler runs in the main thread between two bytecodes, which may be
inside ``Event.wait()`` (the pacing's sleep) while it holds the event's lock: the handler then waits for
a lock its own thread holds. The test holds that lock in the main thread while the signal arrives.
"""
import signal
import subprocess
import sys
from pathlib import Path

from simhost.serve import StopOnSignal

ROOT = Path(__file__).resolve().parents[1]

HELD_LOCK = """
import os, signal, time
from simhost.serve import StopOnSignal
flag = StopOnSignal()
flag.install()
with flag.event._cond:            # where the main thread is inside Event.wait (the pacing's sleep)
    os.kill(os.getpid(), signal.SIGTERM)
    for _ in range(10000):        # the Python-level handler runs between these bytecodes
        pass
    time.sleep(0.05)
print("stopped" if flag.event.wait(2.0) else "not stopped", flush=True)
flag.restore()
"""


def test_a_signal_while_the_main_thread_holds_the_events_lock_still_stops():
    """SIGTERM arriving while the main thread holds the stop event's lock sets the event once the lock is
    released (the old handler deadlocked here: the child then never prints and is killed at the timeout)."""
    try:
        out = subprocess.run([sys.executable, "-c", HELD_LOCK], cwd=ROOT, capture_output=True, text=True,
                             timeout=20).stdout
    except subprocess.TimeoutExpired:
        raise AssertionError("the signal handler deadlocked on the stop event's lock") from None
    assert out.strip() == "stopped"


def test_restore_gives_back_the_handlers_and_the_wakeup_fd():
    """After restore() the previous SIGINT/SIGTERM handlers and wakeup fd are back, and a signal no longer
    sets the event."""
    before = {sig: signal.getsignal(sig) for sig in StopOnSignal.SIGNALS}
    flag = StopOnSignal()
    flag.install()
    assert all(signal.getsignal(sig) is not before[sig] for sig in StopOnSignal.SIGNALS)
    flag.restore()
    assert {sig: signal.getsignal(sig) for sig in StopOnSignal.SIGNALS} == before
    assert signal.set_wakeup_fd(-1) == -1          # nothing left installed (and nothing changed by asking)
    assert not flag.event.is_set()
