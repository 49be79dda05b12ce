"""``mpiexec -n P python -m fossph.parallel ARGS``: ``fossph run ARGS`` on the ranks of mpiexec (even one;
see :mod:`fossph.parallel.run`)."""

import sys

from ..cli import main

sys.exit(main(["run", *sys.argv[1:]], mpi=True))
