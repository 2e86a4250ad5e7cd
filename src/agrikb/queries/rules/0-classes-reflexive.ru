# scm-cls, scm-eqc1: a class a world file defines is its own subclass and its own equivalent.
# ?delta: the graph of the statements new since the last round (the asserted graph in the first).
PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>
PREFIX owl:  <http://www.w3.org/2002/07/owl#>
INSERT { GRAPH <urn:agrikb:graph:fresh> { ?class rdfs:subClassOf ?class ; owl:equivalentClass ?class } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED <urn:agrikb:graph:asserted> USING NAMED <urn:agrikb:graph:delta> USING NAMED <urn:agrikb:graph:rules>
WHERE {
  { SELECT DISTINCT ?class WHERE { GRAPH ?delta { ?class rdfs:subClassOf ?anyClass } FILTER (isIRI(?class)) } }
  FILTER NOT EXISTS { ?class owl:equivalentClass ?class }
}
