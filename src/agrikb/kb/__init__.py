"""The knowledge base: RDF terms, stores, SPARQL, reasoning, SHACL validation and integrity,
provenance, relations, topology and the world model built on them; :mod:`agrikb.kb.loading` reads
world files into it. Nothing here knows of skills, decisions or the simulator."""
