# prp-dom: the subject of a property is an instance of its domain.
# ?delta: the graph of the statements new since the last round (the asserted graph in the first).
PREFIX rule: <https://w3id.org/agrikb/rules#>
INSERT { GRAPH <urn:agrikb:graph:fresh> { ?x a ?class } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED <urn:agrikb:graph:asserted> USING NAMED <urn:agrikb:graph:delta> USING NAMED <urn:agrikb:graph:rules>
WHERE {
  GRAPH <urn:agrikb:graph:rules> { ?p rule:domain ?class }
  GRAPH ?delta { ?x ?p ?y }
  FILTER NOT EXISTS { ?x a ?class }
}
