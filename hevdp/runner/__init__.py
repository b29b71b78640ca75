"""The runner: a scenario's cases listed (``expand``), run, written and resumed (``sweep``), one
case's run, files and result check (``cases``), what defines a case's result
(``fingerprints``), the process pool or Dask that runs them (``executors``) and what an output
folder holds (``status``). Below the studies, above the vehicles: a study hands the runner its
case function (docs/sweeps.md)."""
