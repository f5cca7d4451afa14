"""Tunings that hold over the whole uncertainty box: the search behind ``heli-mj tune``.

- :mod:`heli_mj.tune.score`: a candidate's worst case over a damping box (linear screen, then
  batched nonlinear runs);
- :mod:`heli_mj.tune.search`: differential evolution on the log-weights, logged and resumable;
- :mod:`heli_mj.tune.validate`: unseen-points checks and pass-count heat maps;
- :mod:`heli_mj.tune.command`: the ``heli-mj tune`` subcommand;
- :mod:`heli_mj.tune.defaults`: the defaults (a light module the parser reads).

Nothing is imported here, so that ``import heli_mj.tune`` stays cheap.
"""
