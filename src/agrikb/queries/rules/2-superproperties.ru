# prp-spo1, prp-eqp: a statement with a property holds with each of its superproperties.
# ?delta: the graph of the statements new since the last round (the asserted graph in the first).
PREFIX rule: <https://w3id.org/agrikb/rules#>
INSERT { GRAPH <urn:agrikb:graph:fresh> { ?x ?super ?y } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED <urn:agrikb:graph:asserted> USING NAMED <urn:agrikb:graph:delta> USING NAMED <urn:agrikb:graph:rules>
WHERE {
  GRAPH <urn:agrikb:graph:rules> { ?p rule:superProperty ?super }
  GRAPH ?delta { ?x ?p ?y }
  FILTER NOT EXISTS { ?x ?super ?y }
}
