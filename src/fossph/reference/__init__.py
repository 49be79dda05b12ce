"""Reference solutions: exact solutions (:mod:`~fossph.reference.exact`), the finite-element
reference (:mod:`~fossph.reference.fem`, scikit-fem) and error norms / observed orders
(:mod:`~fossph.reference.norms`)."""
