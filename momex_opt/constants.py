"""Physical constants used throughout momex_opt (SI units).

References
----------
WGS-84 / EGM-96 values, as fixed by the project conventions.
"""

#: Earth's gravitational parameter, m^3/s^2.
MU_EARTH = 3.986004418e14
#: Earth's equatorial radius, m.
R_EARTH = 6378137.0
#: Earth's second zonal harmonic (dimensionless).
J2_EARTH = 1.08262668e-3
