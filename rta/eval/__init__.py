"""The evaluation, as a package:

* :mod:`rta.eval.episode` — one seeded episode and its record (:func:`run_episode`);
* :mod:`rta.eval.responsibility` — who caused a collision;
* :mod:`rta.eval.metrics` — where the speed goes, Table I's aggregates;
* :mod:`rta.eval.campaign` — :func:`run_table1` and :func:`evaluate`, stamped;
* :mod:`rta.eval.provenance` — the stamp (commit, tree state, version, configuration hash);
* :mod:`rta.eval.report` / :mod:`rta.eval.plots` — a campaign's tables and plots;
* :mod:`rta.eval.results` — ``docs/results.md`` from stamped campaigns (``simplex-drive report``).

Controllers are named and built by :mod:`rta.registry`, which imports nothing of this package.
"""
