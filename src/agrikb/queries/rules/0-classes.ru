# scm-sco: a class a world file defines is a subclass of every class above it (the ontology's own
# classes are compiled into the tables).
# ?delta: the graph of the statements new since the last round (the asserted graph in the first).
PREFIX rule: <https://w3id.org/agrikb/rules#>
PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>
INSERT { GRAPH <urn:agrikb:graph:fresh> { ?class rdfs:subClassOf ?super } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED <urn:agrikb:graph:asserted> USING NAMED <urn:agrikb:graph:delta> USING NAMED <urn:agrikb:graph:rules>
WHERE {
  { SELECT DISTINCT ?class WHERE { GRAPH ?delta { ?class rdfs:subClassOf ?anyClass } } }
  GRAPH <urn:agrikb:graph:rules> { ?class rule:super ?super }
  FILTER NOT EXISTS { ?class rdfs:subClassOf ?super }
}
