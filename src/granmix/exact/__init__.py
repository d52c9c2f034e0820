"""Exact solutions the numerical model is checked against.

- :mod:`.steady`: the zero-flux steady state of every closure and pressure model (separable);
- :mod:`.colehopf`: the Cole–Hopf series of the constant-coefficient closure (transient);
- :mod:`.inviscid`: the no-diffusion (Pe -> infinity) limit from the unstable start.
"""
