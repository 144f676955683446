"""Ingest: the ``ingest`` member of rg_100hz, the first thing each tick runs.

Interface: :class:`Ingest` ``(params, inputs, fdir, battery, neighbors, phase, land, commands, gps_fixes,
radio_period_s)``.

- ``run(t_s)``: from the :class:`~fsw.ports.InputPort` (the host's :class:`~fsw.interface.FswInputs`):
  every sensor frame is a heartbeat to FDIR (by instance, ``"gps1"``, the 6-DOF quad's ``"mag1"`` and ``"esc1"``;
  a repeated counter is not one), a fresh battery frame updates the battery monitor, each GPS fix is kept per receiver
  (:class:`~fsw.ports.GpsFixPort`, for telemetry); every radio message is a heartbeat of its
  link (``"radio:v3"``, registered when first heard: period ``radio_period_s``, jitter allowance
  FORM_NBR_TOUT s) and enters
  the neighbour table; a follower's leader heard at all beats its ``formation`` link (FORM_LDR_TOUT, watched while
  it flies the formation: lost, the policy returns it home); GCS heartbeats beat the GCS link, which is registered on the first one and
  watched only while the motors are armed (PX4: not on the ground, disarmed); the operator's
  commands are queued for the commander (:class:`~fsw.ports.CommandQueue`); the frames the bus node
  dropped go to FDIR's bus-error monitor.
- ``reconfigure(params)``: BAT1_* (the battery monitor), FORM_NBR_TOUT (the neighbour table's
  timeout, and the jitter allowance of every radio link already heard) and FORM_LDR_TOUT (the formation
  link's) take effect at once.
- ``battery`` (:class:`~fsw.power.battery.BatteryMonitor`), ``neighbors``
  (:class:`~fsw.formation.neighbors.NeighborTable`): what it feeds, read by the others.
"""
from __future__ import annotations

from fsw.fdir.manager import FdirManager
from fsw.formation.neighbors import NeighborTable
from fsw.fsm import State, motors_armed
from fsw.interface import SensorFrames
from fsw.params import ParamStore
from fsw.power.battery import BatteryMonitor, BatteryMonitorConfig
from fsw.ports import CommandQueue, GpsFixPort, InputPort, LandPort, PhasePort

# The phases a follower flies its formation in (fsw.guidance.mission_flight.FORMATION_STATES; not imported from
# guidance, which sits above ingest): its link to the formation is watched only then.
FORMATION_STATES = frozenset({State.TAKEOFF, State.CRUISE, State.WAYPOINT_TRACK})


class Ingest:
    """Sensor, radio, GCS and command intake of one vehicle; see the module docstring."""

    def __init__(self, params: ParamStore, inputs: InputPort, fdir: FdirManager, battery: BatteryMonitor,
                 neighbors: NeighborTable, phase: PhasePort, land: LandPort, commands: CommandQueue,
                 gps_fixes: GpsFixPort, radio_period_s: float, leader_id: int | None = None) -> None:
        self.params = params
        self.inputs = inputs
        self.fdir = fdir
        self.battery = battery
        self.neighbors = neighbors
        self.phase = phase
        self.land = land
        self.commands = commands
        self.gps_fixes = gps_fixes
        self.radio_period_s = radio_period_s      # neighbours transmit once per control cycle (s)
        self.radio_links: set[str] = set()
        self.gcs_registered = False
        self.leader_id = leader_id                # a formation follower's leader (None: flies its own mission)
        self.formation_registered = False

    def reconfigure(self, p: ParamStore) -> None:
        self.battery.config = BatteryMonitorConfig.from_params(p)
        self.neighbors.timeout_s = p["FORM_NBR_TOUT"]
        for source in sorted(self.radio_links):
            self.fdir.retime_link(source, p["FORM_NBR_TOUT"])
        if self.formation_registered:
            self.fdir.retime_link("formation", p["FORM_LDR_TOUT"])

    def run(self, t_s: float) -> None:
        inputs = self.inputs.latest
        self._sensors(t_s, inputs.sensors)
        self.fdir.bus.add(t_s, inputs.bus_frames_bad)
        for msg in inputs.radio_rx:
            source = f"radio:v{msg.sender_id}"
            if source not in self.radio_links:
                self.fdir.register_link(source, self.radio_period_s, self.params["FORM_NBR_TOUT"], t_s)
                self.radio_links.add(source)
            self.fdir.beat(source, t_s)
        self._formation_link(t_s, inputs.radio_rx)
        self.neighbors.ingest(inputs.radio_rx)
        if inputs.gcs_heartbeats > 0:
            if not self.gcs_registered:
                self.fdir.register_gcs(t_s)
                self.gcs_registered = True
            self.fdir.beat("gcs", t_s)
        if self.gcs_registered:   # link loss matters only while armed (PX4): not on the ground, disarmed
            self.fdir.heartbeat.set_active("gcs", motors_armed(self.phase.state, self.land.landed), t_s)
        self.commands.pending.extend(inputs.commands)

    def _formation_link(self, t_s: float, radio_rx) -> None:
        """A follower's link to its formation: its leader heard at all (in formation or not), watched while it
        flies the formation; silent for FORM_LDR_TOUT it is lost (HB_TIMEOUT ``formation``; the policy
        returns home). Without it a follower whose radio died held where it was for the rest of the flight
        (it flies its slot only from a leader heard); a single neighbour's silence (FORM_NBR_TOUT, 0.5 s,
        ``radio:vN``) stays logged only, and bursts of silence shorter than FORM_LDR_TOUT are flown through."""
        if self.leader_id is None:
            return
        if any(msg.sender_id == self.leader_id for msg in radio_rx):
            if not self.formation_registered:
                self.fdir.register_link("formation", self.radio_period_s, self.params["FORM_LDR_TOUT"], t_s)
                self.formation_registered = True
            self.fdir.beat("formation", t_s)
        if self.formation_registered:
            self.fdir.heartbeat.set_active("formation", self.phase.state in FORMATION_STATES, t_s)

    def _sensors(self, t_s: float, frames: SensorFrames) -> None:
        # Every sample but a GPS fix is sent at its time of validity, so its age on arrival is its path's
        # latency (HB_LATENCY past FD_SNS_LAT); a fix arrives its receiver's latency late by design.
        for f in frames.imu:
            self.fdir.beat(f"imu{f.instance}", t_s, f.counter, f.t_s)
        for f in frames.gps:
            self.fdir.beat(f"gps{f.instance}", t_s, f.counter)
            self.gps_fixes.latest[f.instance] = f
        for f in frames.baro:
            self.fdir.beat(f"baro{f.instance}", t_s, f.counter, f.t_s)
        for f in frames.battery:
            if self.fdir.beat(f"battery{f.instance}", t_s, f.counter, f.t_s):
                self.battery.update(f)
        for f in frames.mag:      # the 6-DOF quad's magnetometer (registered only on it)
            self.fdir.beat(f"mag{f.instance}", t_s, f.counter, f.t_s)
        for f in frames.esc:      # the 6-DOF quad's ESC telemetry (registered only on it)
            self.fdir.beat(f"esc{f.instance}", t_s, f.counter, f.t_s)
