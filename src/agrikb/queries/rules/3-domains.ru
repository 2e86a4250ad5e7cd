# prp-dom: the subject of a property is an instance of its domain.
# A template: the reasoner fills in ?delta, the graph of the statements new since the last round
# (the asserted graph in the first), and ?fresh, a new graph for what the rule concludes. What
# is known already, or about a resource the world does not describe, the reasoner drops after the round.
PREFIX rule: <https://w3id.org/agrikb/rules#>
INSERT { GRAPH ?fresh { ?x a ?class } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED ?delta USING NAMED <urn:agrikb:graph:rules>
WHERE {
  GRAPH <urn:agrikb:graph:rules> { ?p rule:domain ?class }
  GRAPH ?delta { ?x ?p ?y }
}
