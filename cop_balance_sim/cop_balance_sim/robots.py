"""The shipped robots: one URDF per model, the defaults of the sim's robot_description_file
(written by ``cop-balance robot urdf`` from config/robots/cop_biped.yaml and cop_upright.yaml).
No pybullet or rclpy import here."""

import os

from cop_balance_msgs_py.contract import PLANT_DOUBLE_SUPPORT, PLANT_UPRIGHT
from cop_balance_msgs_py.description import load_file

URDF_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'urdf')
DEFAULT_ROBOTS = {PLANT_DOUBLE_SUPPORT: os.path.join(URDF_DIR, 'cop_biped.urdf'),
                  PLANT_UPRIGHT: os.path.join(URDF_DIR, 'upright_biped.urdf')}


def default_robot(plant: str = PLANT_DOUBLE_SUPPORT):
    """The description of the shipped robot of the plant model ``plant``."""
    return load_file(DEFAULT_ROBOTS[plant])
