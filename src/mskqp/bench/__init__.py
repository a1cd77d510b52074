"""The QP-backend comparison: run every case × solver × path × profile × form, judge
every frame from the returned vectors, store the results as data, report from the data.

:mod:`.runner` solves and judges (results first, in ``results.csv`` and one frame
file per run), :mod:`.store` reads and writes those files, :mod:`.machine` records
where they were measured, :mod:`.report` and :mod:`.plots` are generated from them;
:mod:`.defaults` names the peers and the default grid, which the command line reads
without importing the runners.
"""
