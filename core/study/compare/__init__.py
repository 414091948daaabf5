"""`primer compare`: the method beside the paper's baselines on the same feedback, over seeds.

Every method runs in a workspace of its own per seed (`spec` names them, `methods` runs
them), its result is stored as soon as it is finished (so a stopped comparison resumes
without redoing anything), and `report` turns the rows into results.json, results.md
and the plots.
"""
