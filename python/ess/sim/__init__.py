"""The offline simulator (DESIGN.md sim/): a built world folder is the ground truth.

ground_truth.GroundTruth is the world as the models see it; lidar and tls cast its rays, robot
drives its 2D grid, clouds writes what they measure, mission runs it all (point_mission:
§4.2's point robot, no driving).
"""

from ess.pointcloud import downsample
from ess.sim.clouds import NO_OBJECT, CloudWriter
from ess.sim.density import estimate_density
from ess.sim.ground_truth import GroundTruth
from ess.sim.lidar import LidarModel, LidarScan
from ess.sim.robot import Drive, Robot
from ess.sim.tls import TlsModel, TlsScan

__all__ = ["GroundTruth", "NO_OBJECT", "LidarModel", "LidarScan", "TlsModel", "TlsScan", "Robot",
           "Drive", "CloudWriter", "downsample", "estimate_density"]
