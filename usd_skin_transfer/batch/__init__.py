"""Many stages at once, on Dask distributed: ``usdskintransfer batch``.

In dependency order: ``limits`` (per-stage time and memory limits in a
worker), ``stages`` (which files are stages, where their outputs go, what each
is run with), ``outcomes`` (each stage's result and the batch's JSON report),
``worker`` (a worker's set-up and the one task, a stage), ``engine`` (the
embedded LocalCluster or an existing scheduler), ``progress`` (the live line),
``review`` (the review page), ``runner`` (``run_batch``) and ``command`` (the
command line's side).

Nothing is imported here: Dask loads only when a batch runs.
"""
