"""quadload-drake: a quadrotor carries a cable-suspended load through a narrow window.

Pipeline (paper: Guo et al., "Controlling a Quadrotor Carrying a Cable-suspended Load to Pass
through a Window"): identify a low order equivalent system from a chirp flight (§II-C), plan a
swing-up on it with Drake DirectCollocation (§III), fly it with a cascade PD (§II-D, §IV).
"""

__version__ = "0.1.0"
