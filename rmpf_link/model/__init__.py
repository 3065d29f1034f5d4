"""model: the mathematics of the paper, as pure functions and small frozen types.

Geometry (rotations, skew matrices, the one ``wrap_angle_rad`` and the one ``Array`` alias),
geodesy (WGS84 <-> local NED), the desired paths p_d^t(gamma), the laws (3)-(20) with FOSM (9),
(14) and the compensation (17), the disturbance observers (15)-(16) discretised by pole
matching, and the poses the law sees (Sec. II). Equation numbers are the paper's
(docs/paper.md). This is the bottom of the package: it imports numpy and the standard library
only, reads no clock, touches no I/O, and every other room may import it.
"""
