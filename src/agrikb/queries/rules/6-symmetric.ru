# prp-symp: a symmetric property holds both ways.
# ?delta: the graph of the statements new since the last round (the asserted graph in the first).
PREFIX rule: <https://w3id.org/agrikb/rules#>
INSERT { GRAPH <urn:agrikb:graph:fresh> { ?y ?p ?x } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED <urn:agrikb:graph:asserted> USING NAMED <urn:agrikb:graph:delta> USING NAMED <urn:agrikb:graph:rules>
WHERE {
  GRAPH <urn:agrikb:graph:rules> { ?p a rule:Symmetric }
  GRAPH ?delta { ?x ?p ?y }
  FILTER (isIRI(?y))
  FILTER NOT EXISTS { ?y ?p ?x }
  FILTER EXISTS { GRAPH <urn:agrikb:graph:asserted> { ?y ?anyProperty ?anyValue } }
}
