"""The physics of a run: the enabled terms, compiled into two neighbour sweeps (and gravity's own).

    terms.py             what a term declares (table, compile key, fields, parameters)
    eos.py               ideal gas in the entropy formulation: the [eos] table
    smoothing_length.py  adaptive h with grad-h terms (the [smoothing] table's h_mode = "adaptive")
    viscosity.py         artificial viscosity and its switches: [physics.viscosity]
    conductivity.py      artificial conductivity: [physics.conductivity]
    gravity/             external fields and self-gravity (direct sum, tree): [physics.gravity]
    spec.py              the one translation: config + particles -> PhysicsSpec, layout, parameters
    density.py           sweep 1: density by summation (and h), the equation of state, velocity gradients
    forces.py            sweep 2: pressure force, viscosity, conductivity, entropy rate, signal velocity
    solver.py            HydroSolver: the neighbour grid and the launches

Each sweep is generated from a `PhysicsSpec` (all compile-time choices), so a term that a scene does
not enable is not in the generated code.
"""
