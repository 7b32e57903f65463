"""Benchmarks and the reproduction report of ``synth``: run as ``python -m benchmarks``.

``python -m benchmarks`` (from the repository root) regenerates, from the shipped
specs in ``plants/`` only, ``docs/reproduction.md`` (with ``.csv`` and ``.json``
beside it), ``docs/performance.md`` (with ``.json``) and the figures under
``docs/figures/``.  The modules:

* :mod:`benchmarks.common` -- the shipped specs, solved once per run and shared;
* :mod:`benchmarks.reproduction` -- every quantitative claim of the seeds against ``synth``;
* :mod:`benchmarks.performance` -- timing tables (ratios against baselines of the same run);
* :mod:`benchmarks.figures` -- the seeds' figures regenerated as PNGs;
* :mod:`benchmarks.bench_lm_h2` -- the Metzler-grid benchmark of issue 3 (also a script).
"""
