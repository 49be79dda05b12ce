"""Moving heat sources (laser and electron-beam welding, additive manufacturing): the paths of
:mod:`~fossph.sources.paths` and the sources of :mod:`~fossph.sources.heat`; Rosenthal's
quasi-steady solutions to judge them by are :mod:`fossph.reference.rosenthal`.

Typical use (a 2D plate seen from above; ``power`` per metre of thickness)::

    import fossph as fs
    p = fs.rectangle((81, 41), upper=(0.02, 0.01))
    path = fs.polyline([[0.003, 0.005], [0.017, 0.005]], speed=0.01)
    laser = fs.GaussianSource(path, radius=7.5e-4, power=1e5, eta=0.4)
    model = fs.HeatModel(p, fs.Material(k=30.0, rho=7800.0, cp=500.0),
                         {w: fs.Convection(20.0, 20.0) for w in p.walls}, source=laser)
    result = fs.Simulation(model, initial=20.0).run([0.5, 1.0])

A flux into a wall: ``walls["zmax"] = fs.GaussianFlux(path, r0, P, wall="zmax").condition(p)``.
On MPI ranks (:class:`fossph.parallel.DistributedModel`) a volume source is given as ``source=`` as
here and a flux as ``walls["zmax"] = fs.sources.MovingFluxWall(flux)``: each rank binds them to its
own particles, the power normalised over every rank's (:mod:`fossph.parallel.sources`).
"""

from .heat import MIN_SIGMA, STEP_FRACTION, BoundSource, GaussianFlux, GaussianSource, GoldakSource, MovingFluxWall, step_limit
from .paths import ExpressionPath, ScanPath, polyline

__all__ = ["GaussianSource", "GoldakSource", "GaussianFlux", "BoundSource", "MovingFluxWall", "ScanPath", "ExpressionPath",
           "polyline", "step_limit", "MIN_SIGMA", "STEP_FRACTION"]
