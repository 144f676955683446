"""A ground station nobody here wrote: MAVProxy (PyPI, the test extras) against ``fsil serve``.

MAVProxy runs headless: no console or map module (neither loads on Linux without --console / --map), only the
modules this test uses (param, wp, arm, mode, cmdlong: no terrain, which would fetch elevation tiles),
``--no-state`` (no logs written), listening on loopback where the vehicle sends. It is driven through its stdin,
one command at a time, each answered by a line its modules print, which the test waits for (a wall-clock
bound only guards a hung run). The vehicle: ``fsil serve scenarios/mission_single.toml`` at x4, in process,
on this module's own ports (it sends to 19340 from 19380). A side socket of the test streams the pilot's
sticks (MANUAL_CONTROL) and offboard set-points to the vehicle, which MAVProxy's headless modules do not,
so that MAVProxy can switch to and name POSCTL, ALTCTL and OFFBOARD too.
"""
from __future__ import annotations

import queue
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fsw.params import PARAM_TABLE
from served import Served

GCS_PORT, BIND_PORT = 19340, 19380
SPEED = 4.0
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
WAIT_S = 30.0            # wall bound on any one answer (a hung run), not a timing check
PX4_MODES = {"LOITER", "TAKEOFF", "POSCTL", "ALTCTL", "OFFBOARD", "MISSION", "RTL", "LAND"}
# MAVProxy 1.8.71's ``mode NAME`` hands pymavlink 2.4.50's set_mode PX4's (base, main, sub) tuple, which it cannot
# pack ("required argument is not a float"), so the switches go as the DO_SET_MODE it means to send, through
# MAVProxy's own ``long`` command: PX4's main and sub modes (px4_custom_mode.h).
SET_MODES = {"POSCTL": (3, 0), "ALTCTL": (2, 0), "OFFBOARD": (6, 0), "MISSION": (4, 4), "RTL": (4, 5), "LAND": (4, 6)}
BASE_MODE_CUSTOM = 1 | 128     # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and the armed bit, as MAVSDK sends

# make test's served phase (four files at once, mostly waiting on the wall clock): about 9 s of wall time, most of
# it MAVProxy's own start and the served vehicle's takeoff.
pytestmark = [pytest.mark.served,
              pytest.mark.skipif(not MAVPROXY.exists() and shutil.which("mavproxy.py") is None,
                                 reason="MAVProxy is not installed (pip install -e '.[test]')")]


class MavProxy:
    """A headless MAVProxy on stdin/stdout; ``lines`` is everything it printed so far."""

    def __init__(self) -> None:
        exe = str(MAVPROXY) if MAVPROXY.exists() else shutil.which("mavproxy.py")
        self.proc = subprocess.Popen(
            [sys.executable, exe, f"--master=udpin:127.0.0.1:{GCS_PORT}", "--no-state",
             "--default-modules=param,wp,arm,mode,cmdlong", "--source-system=255"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines: list[str] = []
        self._new: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))
            self._new.put(line)

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def await_line(self, pattern: str) -> re.Match:
        """The first line from now on matching ``pattern`` (a regular expression)."""
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:
            try:
                line = self._new.get(timeout=0.1)
            except queue.Empty:
                continue
            if (match := re.search(pattern, line)) is not None:
                return match
            if any(word in line for word in ("ERROR in command", "Unknown command", "DENIED")):
                raise AssertionError(f"MAVProxy refused a command: {line}" + "\n".join(self.lines))
        raise AssertionError(f"MAVProxy printed no {pattern!r}:\n" + "\n".join(self.lines))

    def await_mode(self, mode: str) -> None:
        """Wait until MAVProxy's prompt names ``mode``. Its "Mode X" announcements come at most one per 2 wall
        seconds; the prompt follows every HEARTBEAT and is printed when MAVProxy next reads a command, so a
        harmless one (``long`` alone prints its usage) is sent until a line starts with "<mode>> "."""
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:
            self.send("long")
            end = time.monotonic() + 0.2
            while time.monotonic() < end:
                try:
                    line = self._new.get(timeout=0.05)
                except queue.Empty:
                    continue
                if re.search(rf"(^|> ){mode}> ", line):
                    return
        raise AssertionError(f"MAVProxy's prompt never named {mode}:\n" + "\n".join(self.lines))

    def stop(self) -> str:
        try:
            self.proc.stdin.close()           # end of input: MAVProxy's input loop ends the program
            self.proc.wait(timeout=5)
        except (BrokenPipeError, subprocess.TimeoutExpired):
            self.proc.kill()
            self.proc.wait()
        return "\n".join(self.lines)


class SideStream:
    """The sticks (MANUAL_CONTROL: half pitch forward, which flies north at about 3 m/s in POSCTL and ALTCTL) and
    an offboard position set-point (LOCAL_NED, 10 m north, 6 m up), sent to the vehicle every 20 ms of wall time
    (every 80 ms of its time at x4) from a socket of the test's own. Both take the vehicle away from home, so that
    the return is seen (an RTL within NAV_ACC_RAD of home lands at once)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.mav = mavlink2.MAVLink(None, srcSystem=246, srcComponent=190)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        position_only = 0b0000_1101_1111_1000     # position x, y, z; velocity, acceleration, yaw rate ignored
        while not self._stop.wait(0.02):
            for msg in (self.mav.manual_control_encode(1, 500, 0, 500, 0, 0),
                        self.mav.set_position_target_local_ned_encode(0, 1, 1, 1, position_only, 10.0, 0.0, -6.0,
                                                                      0, 0, 0, 0, 0, 0, 0, 0)):
                self.sock.sendto(msg.pack(self.mav), ("127.0.0.1", BIND_PORT))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.sock.close()


def test_mavproxy_names_every_mode_fetches_params_and_mission_arms_and_disarms(tmp_path):
    """MAVProxy, headless, against ``fsil serve scenarios/mission_single.toml``: it names the vehicle's mode on the
    ground (LOITER, PX4's); ``param fetch`` receives as many parameters as fsil's table has; ``wp list`` downloads
    the scenario's 4 waypoints near the origin; ``arm throttle`` and ``disarm`` are ACCEPTED and it reports ARMED
    then DISARMED; armed again, ``takeoff`` and ``mode`` switches take the vehicle through TAKEOFF, LOITER,
    POSCTL, ALTCTL, OFFBOARD (the test's side stream supplies sticks and set-points), MISSION, RTL and LAND, each
    named by MAVProxy; no line ever says UNKNOWN or shows a bare mode number. The server then stops cleanly."""
    mp = MavProxy()              # started first: it imports while the server starts, then waits for a heartbeat
    try:
        served = Served(tmp_path, speed=SPEED, gcs_port=GCS_PORT, bind_port=BIND_PORT)
    except BaseException:
        mp.stop()
        raise
    side = SideStream()          # streaming from the start: PX4 refuses POSCTL or OFFBOARD before it streams
    try:
        mp.await_line(r"Mode LOITER")
        mp.send("param fetch")
        count = int(mp.await_line(r"Received (\d+) parameters").group(1))
        mp.send("wp list")
        assert int(mp.await_line(r"Requesting (\d+) waypoints").group(1)) == 4
        waypoints = [mp.await_line(r"^16 6 ([0-9.]+) ([0-9.]+) ") for _ in range(4)]
        mp.send("arm throttle")
        mp.await_line(r"^ARMED")
        mp.send("disarm")
        mp.await_line(r"^DISARMED")
        mp.send("arm throttle")
        mp.await_line(r"^ARMED")
        mp.send("takeoff 5")
        mp.await_mode("TAKEOFF")
        mp.await_mode("LOITER")                  # PX4's takeoff ends in a hold
        for mode, (main, sub) in SET_MODES.items():
            mp.send(f"long DO_SET_MODE {BASE_MODE_CUSTOM} {main} {sub}")
            mp.await_line(r"DO_SET_MODE: ACCEPTED")
            mp.await_mode(mode)
    finally:
        side.close()
        output = mp.stop()
        status, served_output = served.stop()
    assert count == len(PARAM_TABLE), output
    for match in waypoints:
        assert abs(float(match.group(1)) - 47.397742) < 0.001 and abs(float(match.group(2)) - 8.545594) < 0.001
    assert {"COMPONENT_ARM_DISARM: ACCEPTED"} == {m for line in output.splitlines()
                                                   for m in re.findall(r"COMPONENT_ARM_DISARM: \w+", line)}
    named = set(re.findall(r"Mode (\w+)", output)) | set(re.findall(r"(\w+)> ", output))
    assert PX4_MODES <= named and "UNKNOWN" not in output and not re.search(r"Mode\(\d+\)", output), output
    assert status == 0, served_output
