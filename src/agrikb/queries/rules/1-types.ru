# cax-sco, cax-eqc: an instance of a class is an instance of each of its superclasses.
# ?delta: the graph of the statements new since the last round (the asserted graph in the first).
PREFIX rule: <https://w3id.org/agrikb/rules#>
INSERT { GRAPH <urn:agrikb:graph:fresh> { ?x a ?super } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED <urn:agrikb:graph:asserted> USING NAMED <urn:agrikb:graph:delta> USING NAMED <urn:agrikb:graph:rules>
WHERE {
  GRAPH ?delta { ?x a ?class }
  GRAPH <urn:agrikb:graph:rules> { ?class rule:super ?super }
  FILTER NOT EXISTS { ?x a ?super }
}
