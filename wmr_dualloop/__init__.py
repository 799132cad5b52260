"""wmr_dualloop: dual closed-loop LMPC-AISMC trajectory tracking for a differential-drive WMR.

Tang et al., "Motion/force coordinated trajectory tracking control of nonholonomic wheeled
mobile robot via LMPC-AISMC strategy", Sci. Rep. 14, 18504 (2024).
"""

__version__ = '0.1.0'
