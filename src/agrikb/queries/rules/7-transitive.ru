# prp-trp: a transitive property chains with itself (the new statement on either side).
# ?delta: the graph of the statements new since the last round (the asserted graph in the first).
PREFIX rule: <https://w3id.org/agrikb/rules#>
INSERT { GRAPH <urn:agrikb:graph:fresh> { ?x ?p ?z } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED <urn:agrikb:graph:asserted> USING NAMED <urn:agrikb:graph:delta> USING NAMED <urn:agrikb:graph:rules>
WHERE {
  GRAPH <urn:agrikb:graph:rules> { ?p a rule:Transitive }
  { GRAPH ?delta { ?x ?p ?y } ?y ?p ?z }
  UNION
  { GRAPH ?delta { ?y ?p ?z } ?x ?p ?y }
  FILTER NOT EXISTS { ?x ?p ?z }
}
