"""agrikb benchmarks: each figure is printed as a ratio against a baseline run in the same process.

``python -m bench``: the decision loop from 10 to 10,000 plants (see ``bench/__main__.py``);
``python -m bench.queries``: the packaged SPARQL queries on one world; ``python -m bench.stores``: the
stores (memory, disk, SPARQL server).
"""
