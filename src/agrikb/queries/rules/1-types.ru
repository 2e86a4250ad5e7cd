# cax-sco, cax-eqc: an instance of a class is an instance of each of its superclasses.
# A template: the reasoner fills in ?delta, the graph of the statements new since the last round
# (the asserted graph in the first), and ?fresh, a new graph for what the rule concludes. What
# is known already, or about a resource the world does not describe, the reasoner drops after the round.
PREFIX rule: <https://w3id.org/agrikb/rules#>
INSERT { GRAPH ?fresh { ?x a ?super } }
USING <urn:agrikb:graph:asserted> USING <urn:agrikb:graph:inferred>
USING NAMED ?delta USING NAMED <urn:agrikb:graph:rules>
WHERE {
  GRAPH ?delta { ?x a ?class }
  GRAPH <urn:agrikb:graph:rules> { ?class rule:super ?super }
}
