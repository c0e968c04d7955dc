"""What the models predict: the certified pointing worst case (Eq. 1-4) and its Monte Carlo
check, the exact linearization of the Diagram, the closed-form and simulated rate stability
(Eq. 5-9), and task maps over a process pool or a Dask cluster. Imports the models and the
design, never optimization or report."""
