# prp-spo2: a chain of two properties implies a third (the new statement on either side).
# ?delta: the graph of the statements new since the last round (the asserted graph in the first).
PREFIX rule: <https://w3id.org/agrikb/rules#>
INSERT { GRAPH <urn:agrikb:graph:fresh> { ?x ?q ?z } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED <urn:agrikb:graph:asserted> USING NAMED <urn:agrikb:graph:delta> USING NAMED <urn:agrikb:graph:rules>
WHERE {
  GRAPH <urn:agrikb:graph:rules> { ?chain rule:first ?p1 ; rule:second ?p2 ; rule:implies ?q }
  { GRAPH ?delta { ?x ?p1 ?y } ?y ?p2 ?z }
  UNION
  { GRAPH ?delta { ?y ?p2 ?z } ?x ?p1 ?y }
  FILTER NOT EXISTS { ?x ?q ?z }
}
