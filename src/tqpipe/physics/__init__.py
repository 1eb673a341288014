"""What the instrument and the spacecraft do: orbits, the closed pointing loops, noise, the interferometric measurements, the phasemeter, second-order TTL."""
