"""The SITL's processes: ``rmpf-sim vehicle`` (MAVLink or DUNE's IMC) and ``rmpf-sim target``, in real time."""
