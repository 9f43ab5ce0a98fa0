"""The robot's behaviour (thesis §3.5): the Fig. 3.8 state machine, game-pad teleop and the
interfaces through which both talk to a robot, simulated or real. No ROS in here."""

from ess.control.controller import Controller, State, Target
from ess.control.interfaces import Cloud, Joy, NavProgress, NavStatus, RobotInterfaces
from ess.control.teleop import JoyError, Teleop, TeleopCommand

__all__ = ["Cloud", "Controller", "Joy", "JoyError", "NavProgress", "NavStatus",
           "RobotInterfaces", "State", "Target", "Teleop", "TeleopCommand"]
