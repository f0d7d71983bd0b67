"""Deployment dynamics of flexible space structures, as a ROS 2 Jazzy package.

The model follows Choi, Christensen and Lee (1986, AFOSR-85-0352): a rigid hub in orbit that
deploys flexible bars. Frames and variable names follow the README (N inertial, O orbit/LVLH,
B hub body, S_k,i cross-section frames; ``omega_BN_B``, ``dcm_BN``, ``r_BN_N``); units are SI.
"""

__version__ = '0.1.0'
