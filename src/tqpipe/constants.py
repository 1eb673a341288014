"""Physical and mission constants (SI). One copy; every module imports from here."""

C = 299_792_458.0                 #: speed of light, m/s (exact)
WAVELENGTH = 1064e-9              #: laser wavelength, m
NU0 = C / WAVELENGTH              #: laser optical frequency, Hz
GM_EARTH = 3.986004418e14         #: geocentric gravitational constant, m^3/s^2 (IERS 2010)
PICO = 1e-12
NANO = 1e-9


def cycles_to_metres(x):
    """Convert phase in cycles of the 1064 nm carrier to optical path length (m)."""
    return x * WAVELENGTH


def hz_to_metres_per_s(x):
    """Convert a frequency fluctuation (Hz) into the rate of optical path length (m/s)."""
    return x * WAVELENGTH
