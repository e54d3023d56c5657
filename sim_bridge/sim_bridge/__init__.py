"""sim_bridge: the pybullet stand-in for the camera and the arm of a bayesgrasp cell.

This package is scaffolding of the colcon workspace so far: it holds no simulation and no node yet (the simulated
cell is the next issue). It builds and installs, and it says so rather than pretending to work.
"""
