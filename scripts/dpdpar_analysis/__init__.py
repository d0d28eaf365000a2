"""Analysis of dpd-par runs: the tables of scripts/table2.sh, fig2.sh, validate.sh and
la_stability.sh, from each run's HDF5 file read by name (h5run), with the formulas in physics
and every constant of the analysis in constants. Run as `python -m dpdpar_analysis COMMAND`
(scripts/pyenv.sh sets up the venv and the shell function `analysis`)."""
