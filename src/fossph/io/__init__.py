"""Files of fossph runs: results, checkpoints, VTK fields, tables and plots (case files are read in
:mod:`fossph.app`)."""
