"""Control: LQR velocity tracking (seed §5) and, for the 6-DOF quad, the chain after it.

Interface: :class:`~fsw.control.lqr.LqrVelocityController` maps the navigation
velocity (ENU, m/s) and a velocity command (ENU, m/s) to a thrust vector about
hover trim (ENU, N), saturated per axis; :class:`~fsw.control.component.Actuate` commands it
(the point mass flies it). For ``airframe == "quad_x"`` that thrust is a force set-point:
:mod:`fsw.control.attitude` (thrust mapping, attitude and rate loops, ``ControlChain``) and
:mod:`fsw.control.mixer` (``QuadMixer``, four motor commands in [0, 1]) turn it into motor
commands in :class:`~fsw.control.quad_actuate.QuadActuate`; :mod:`fsw.control.params` declares
their parameters and the vehicle model the gains are designed from.
"""
