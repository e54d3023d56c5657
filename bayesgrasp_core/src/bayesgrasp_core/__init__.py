"""bayesgrasp_core: Bayesian robotic grasping on R^3 x S^1 (Marlier et al., "Implicit representation priors meet
Riemannian geometry for Bayesian robotic grasping").

Plain Python + PyTorch. Nothing here imports ROS or does work at import time; no function picks a device itself.
Modules: ``manifolds`` (R^n, S^1, S^3, products), ``samplers`` (Algorithm 1, box HMC), ``optim`` (Riemannian MAP),
``grasp`` (the hand-configuration convention), ``toy`` (the Appendix toy problem).
"""

__version__ = "0.1.0"
