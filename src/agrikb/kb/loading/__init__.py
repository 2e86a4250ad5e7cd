"""World files into a world model: the ordinary loader (:mod:`.loader`, rdflib) and the bulk loader
(:mod:`.bulk`, Oxigraph), both applying the one set of rules in :mod:`.rules`."""
