"""Design sweeps: a spec of parameter points (``spec``), each built, certified and replayed in the
HIL (``point``), run on Dask (``run``), with Pareto and slice figures (``plots``). The only room of
offline_reach that may import the HIL; shipped specs live in ``specs/``."""
