"""The paper's experiments and the learning study, one machine at several budgets.

    workspace.py   the folder: data, splits, caches, runs, scores (Workspace, prepare)
    budgets.py     the budgets as data: demo, study, paper (world, seeds, tables' rows, schedules)
    variants.py    the one table of variants (Row, row, VARIANTS) and the N of AR@N each scheme scores
    config.py      one table's config (TableConfig: rows x seeds at a budget, on a scheme)
    rows.py        train and score one (row, seed); the floor; a row at its initialisation
    scores.py      scores reused only while current (split content hash, weights hash, N, settings)
    table.py       one table: every run side by side (pool.py), then its report (table_report.py)
    generalisation.py, protocol.py, runtime.py   Table III, the paper-protocol rescoring, Table IV
    verdict.py     the paper's claims against what was measured
    run.py         `einet experiments --budget NAME`: every table of a budget, one report
    demo.py        `einet demo`: the demo budget
    learning/      the studies that read these runs (attribution, per-log scores, probes)
"""
