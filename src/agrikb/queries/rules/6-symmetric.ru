# prp-symp: a symmetric property holds both ways.
# A template: the reasoner fills in ?delta, the graph of the statements new since the last round
# (the asserted graph in the first), and ?fresh, a new graph for what the rule concludes. What
# is known already, or about a resource the world does not describe, the reasoner drops after the round.
PREFIX rule: <https://w3id.org/agrikb/rules#>
INSERT { GRAPH ?fresh { ?y ?p ?x } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED ?delta USING NAMED <urn:agrikb:graph:rules>
WHERE {
  GRAPH <urn:agrikb:graph:rules> { ?p a rule:Symmetric }
  GRAPH ?delta { ?x ?p ?y }
  FILTER (isIRI(?y))
}
